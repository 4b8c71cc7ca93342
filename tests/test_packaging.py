"""The README's test command installs everything CI installs (so a new user's run skips no
test that CI runs for want of a package)."""

import re
from pathlib import Path

import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

REPO = Path(__file__).resolve().parents[1]


def _extras(text: str, where: str) -> set[str]:
    """Extras of the first `pip install ".[a,b]"` (or '.[a,b]') in ``text``."""
    found = re.search(r"""pip install[^\n]*?["']\.\[([a-z0-9_,-]+)\]["']""", text)
    if found is None:
        pytest.fail(f"{where}: no pip install \".[extras]\" line")
    return set(found.group(1).split(","))


def _requirements(extras: set[str]) -> set[str]:
    table = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    opt = table["optional-dependencies"]
    reqs = set(table["dependencies"])
    for e in extras:
        assert e in opt, f"extra [{e}] is not defined in pyproject.toml"
        reqs |= set(opt[e])
    return reqs


def test_readme_test_command_installs_what_ci_installs():
    ci = REPO / ".ci" / "run"
    if not ci.is_file():
        pytest.skip("no .ci/run in this checkout")
    readme = (REPO / "README.md").read_text()
    # the README's test command: the pip install on the line that runs pytest
    line = next((ln for ln in readme.splitlines() if "pytest" in ln and "pip install" in ln),
                None)
    assert line is not None, "README.md: no `pip install ... && python3 -m pytest` line"
    missing = _requirements(_extras(ci.read_text(), str(ci))) \
        - _requirements(_extras(line, "README.md"))
    assert not missing, f"CI installs {sorted(missing)}, the README's test command does not"
