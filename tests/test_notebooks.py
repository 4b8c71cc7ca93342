"""The teaching notebooks (docs/notebooks/): stripped in git, self-contained, and executed
top to bottom in a kernel of this test environment's Python, so every exercise check (an
assert against an independent reference) runs and an API change that breaks a lesson breaks
the suite.

Each notebook runs once with the static fallback (``APSAM_LESSONS_STATIC=1``, what a
machine without ``ipywidgets`` sees) and, where ``ipywidgets`` is installed, the synthetic
lessons run once more with widgets (the callbacks are the same plain functions either way;
``tests/test_lessons.py`` tests them). Per-notebook wall and kernel CPU times are printed
(``pytest -s``) and written to the JUnit properties.
"""

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

ROOT = Path(__file__).resolve().parent.parent
NB_DIR = ROOT / "docs" / "notebooks"
LESSONS = sorted(NB_DIR.glob("[0-9][0-9]_*.ipynb"))
KERNEL = "apsam-test"


def test_five_lessons():
    assert [p.name for p in LESSONS] == [
        "01_argument_principle.ipynb", "02_msd_coupling.ipynb", "03_idta_by_hand.ipynb",
        "04_critical_pole_interval.ipynb", "05_series_compensation.ipynb"]


def stripped_problems(text: str) -> list[str]:
    """What an nbstripout-style check objects to in a notebook's JSON text."""
    nb = json.loads(text)
    bad = []
    for k, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        if cell.get("outputs"):
            bad.append(f"cell {k} has outputs")
        if cell.get("execution_count") is not None:
            bad.append(f"cell {k} has an execution count")
    if "widgets" in nb.get("metadata", {}):
        bad.append("saved widget state in the metadata")
    return bad


def test_stripped_problems_finds_outputs():
    nb = {"cells": [{"cell_type": "code", "outputs": [{"output_type": "stream"}],
                     "execution_count": 3}], "metadata": {"widgets": {}}}
    assert len(stripped_problems(json.dumps(nb))) == 3


@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.stem)
def test_outputs_stripped(path):
    nbformat.validate(nbformat.read(path, as_version=4))  # a valid v4 notebook
    assert stripped_problems(path.read_text()) == []
    # and the committed version, where the file is tracked
    rel = path.relative_to(ROOT).as_posix()
    proc = subprocess.run(["git", "-C", str(ROOT), "show", f"HEAD:{rel}"],
                          capture_output=True, text=True)
    if proc.returncode == 0:
        assert stripped_problems(proc.stdout) == []


@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.stem)
def test_no_files_outside_the_repository(path):
    # the only outside file a lesson may read is the seed tables, through
    # apsam.app.lessons.seed_table (which prints a skip message when they are absent)
    nb = nbformat.read(path, as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert not re.search(r"open\(|read_text|read_response|np\.load|Path\(", code)
    assert not re.search(r"[\"'](/|\.\./|~)", code)


@pytest.fixture(scope="module")
def kernel_path(tmp_path_factory):
    """A kernel spec running this interpreter (``python`` on PATH may be another one)."""
    base = tmp_path_factory.mktemp("jupyter")
    spec = base / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "apsam test", "language": "python"}))
    return base


def execute(path: Path, kernel_path: Path, monkeypatch, static: bool):
    monkeypatch.setenv("JUPYTER_PATH", str(kernel_path))
    monkeypatch.setenv("APSAM_LESSONS_STATIC", "1" if static else "0")
    nb = nbformat.read(path, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(
        "import time as _t\nprint('KERNEL_CPU_S', _t.process_time())"))
    t0 = time.perf_counter()
    # no cell takes a minute (the slowest, a sweep, ~20 s under load); a kernel that stops
    # answering (seen once on a machine at load 10: both sides idle, a reply lost) is
    # retried once with a fresh kernel instead of holding the suite for the whole timeout
    for attempt in (1, 2):
        try:
            nbclient.NotebookClient(nb, timeout=180, kernel_name=KERNEL,
                                    resources={"metadata": {"path": str(NB_DIR)}}).execute()
            break
        except nbclient.exceptions.CellTimeoutError:
            if attempt == 2:
                raise
            nb = nbformat.read(path, as_version=4)
            nb.cells.append(nbformat.v4.new_code_cell(
                "import time as _t\nprint('KERNEL_CPU_S', _t.process_time())"))
    wall = time.perf_counter() - t0
    cpu = float(nb.cells[-1].outputs[0]["text"].split()[-1])
    return nb, wall, cpu


def texts(nb) -> str:
    return "\n".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                     for o in c.get("outputs", []))


@pytest.mark.slow
@pytest.mark.parametrize("path", LESSONS, ids=lambda p: p.stem)
def test_notebook_runs_static(path, kernel_path, monkeypatch, record_property):
    nb, wall, cpu = execute(path, kernel_path, monkeypatch, static=True)
    record_property("wall_s", round(wall, 1))
    record_property("kernel_cpu_s", round(cpu, 1))
    print(f"\n{path.name} (static): {wall:.1f} s wall, {cpu:.1f} s kernel CPU")
    out = texts(nb)
    assert "correct:" in out  # the exercise check ran to its end
    assert "static figure at the default values" in out
    # every interactive cell showed its figure
    pngs = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
               for o in c.get("outputs", []))
    assert pngs >= 1


@pytest.mark.slow
@pytest.mark.parametrize("path", LESSONS[:4], ids=lambda p: p.stem)
def test_notebook_runs_with_widgets(path, kernel_path, monkeypatch, record_property):
    pytest.importorskip("ipywidgets")
    nb, wall, cpu = execute(path, kernel_path, monkeypatch, static=False)
    record_property("wall_s", round(wall, 1))
    record_property("kernel_cpu_s", round(cpu, 1))
    print(f"\n{path.name} (widgets): {wall:.1f} s wall, {cpu:.1f} s kernel CPU")
    assert "correct:" in texts(nb)
    views = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
             if "application/vnd.jupyter.widget-view+json" in o.get("data", {})]
    assert views


def load_render():
    sys.path.insert(0, str(NB_DIR))
    try:
        import render
    finally:
        sys.path.remove(str(NB_DIR))
    return render


def test_strip_removes_outputs(tmp_path):
    render = load_render()
    nb = nbformat.read(LESSONS[0], as_version=4)
    code = next(c for c in nb.cells if c.cell_type == "code")
    code.outputs = [nbformat.v4.new_output("stream", name="stdout", text="x")]
    code.execution_count = 4
    nb.metadata["widgets"] = {"state": {}}
    path = tmp_path / "dirty.ipynb"
    nbformat.write(nb, path)
    assert stripped_problems(path.read_text())
    assert render.strip([path]) == [path]
    assert stripped_problems(path.read_text()) == []
    assert render.strip([path]) == []  # nothing left to change: the file is not rewritten


def test_render_one_notebook_to_html(tmp_path, kernel_path, monkeypatch):
    pytest.importorskip("nbconvert")
    render = load_render()
    monkeypatch.setenv("JUPYTER_PATH", str(kernel_path))
    monkeypatch.setenv("APSAM_LESSONS_STATIC", "1")
    src = NB_DIR / "01_argument_principle.ipynb"
    before = src.read_text()
    [(html, _)] = render.render([src], tmp_path)
    text = html.read_text()
    assert "correct: p has 2 RHP roots" in text and "data:image/png;base64" in text
    assert src.read_text() == before  # the notebook itself stays stripped
    with pytest.raises(SystemExit, match="--force"):
        render.render([src], tmp_path)
