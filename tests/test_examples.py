"""Every script in examples/ runs (the README's tour uses them) and prints what it claims.

Each script runs in a subprocess with the repository on PYTHONPATH, writing only into a
temporary directory. The printed numbers are checked against independent references where
the script prints one beside the other (exact zeros, eigenvalues).
"""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "examples"


def run(script: str, *args: str, cwd: Path) -> str:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    proc = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def poles(text: str, label: str) -> complex:
    m = re.search(rf"{label}\s*:\s*([-+0-9.]+)\s*([-+][0-9.]+)j", text)
    assert m, f"no {label!r} in {text!r}"
    return complex(float(m.group(1)), float(m.group(2)))


def test_every_example_is_tested():
    tested = {"assess_csv.py", "simulate.py", "sweep_and_assess.py", "validate_pole.py",
              "tutorial_figures.py", "make_example_data.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


def test_assess_csv(tmp_path):
    out = run("assess_csv.py", cwd=tmp_path)
    assert "verdict: stable, 0 RHP zero(s)" in out
    # the bundled example's exact critical zero is -0.5 + j340.304 (make_example_data.py
    # derives it from an eigenvalue problem; tests/test_cli_assess.py re-derives it)
    z = poles(out, "critical pole")
    assert z == pytest.approx(complex(-0.5, 340.304), abs=2e-3)


def test_make_example_data_reproduces_the_bundled_csv(tmp_path):
    out_csv = tmp_path / "example.csv"
    run("make_example_data.py", "--out", str(out_csv), cwd=tmp_path)
    assert out_csv.read_text() == (ROOT / "apsam" / "data" / "example_admittance.csv").read_text()


def test_simulate(tmp_path):
    out = run("simulate.py", "--t-end", "0.6", cwd=tmp_path)
    assert "diverged: False" in out and "eigenvalue after the step" in out


def test_sweep_and_assess(tmp_path):
    out = run("sweep_and_assess.py", "--out", str(tmp_path / "y.csv"), cwd=tmp_path)
    assert (tmp_path / "y.csv").is_file()
    # sweep-based estimate vs the linearised model's eigenvalue (independent): 0.02 1/s,
    # the sweep's accuracy near f1 (see tests/test_reproduce.py)
    est, ref = poles(out, "APSAM critical pole"), poles(out, r"eigenvalue \(same branch\)")
    assert abs(est.real - ref.real) < 0.02 and abs(est.imag - ref.imag) < 0.05
    assert ("unstable" in out) == (ref.real > 0)


def test_validate_pole(tmp_path):
    fig = tmp_path / "td.png"
    out = run("validate_pole.py", "--plot", str(fig), cwd=tmp_path)
    assert fig.is_file()
    # ringdown fit vs eigenvalue: 0.05 1/s (a 2.7 s window; see apsam.app.validation)
    assert abs(poles(out, "ringdown").real - poles(out, "eigenvalue").real) < 0.05


def test_tutorial_figures(tmp_path):
    out = run("tutorial_figures.py", "--out", str(tmp_path), cwd=tmp_path)
    for name in ("tut_argument_principle", "tut_msd", "tut_idta", "tut_critical_pole"):
        assert (tmp_path / f"{name}.png").is_file()
    # the verdicts match the exact zeros' signs (exact: eigenvalue problem)
    assert "sigma target -0.5: exact zero -0.5000" in out
    assert re.search(r"sigma target -0.5: .*APSAM: stable, 0 RHP", out)
    assert re.search(r"sigma target \+2: exact zero 2.0000.*APSAM: unstable, 2 RHP", out)
    # the argument-principle demo: 2 RHP zeros, no RHP pole -> 2 clockwise turns
    m = re.search(r"argument principle: ([-0-9.]+) clockwise turns", out)
    assert m and float(m.group(1)) == pytest.approx(2.0, abs=0.01)
