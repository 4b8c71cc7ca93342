"""The settling time chosen by the ``windows`` check (``run_sweep(settle_s="auto")``,
``apsam sweep --settle auto``; :mod:`sweep.settling`).

Independent reference: paper-sim's linearisation (``models.device_admittance``), which the
sweep never reads. The case: paper-sim's settling time cut to 0.5 s, so that its slow loops'
injection transient is left in every window (2.5e-3 to 3.3e-3 of ||Y|| near f1 measured,
4e-4 at 150 and 300 Hz); the automatic settling must bring every point below a few times its
target (1e-4 per entry; measured 6e-5 at worst, so 3e-4 is the bound: the target bounds
the windows check's estimate, which extrapolates one decaying mode).
"""

import warnings

import numpy as np
import pytest

from apsam.app import models
from sweep import run_sweep, scenario_rig
from sweep.errors import InputError

SHORT = ("solver.settle_s=0.5",)
PLAN = "46,47,48,49,51,52,53,54,150,300"


def _err(r, rig):
    y = models.device_admittance(rig.device, r.freq_hz).matrix
    return np.linalg.norm(r.matrix - y, axis=(1, 2), ord=2) / np.linalg.norm(y, axis=(1, 2),
                                                                            ord=2)


def test_auto_settling_removes_the_transient_a_short_settling_leaves():
    rig = scenario_rig("paper-sim", SHORT)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fixed = run_sweep(rig, PLAN, workers=1, checks="cheap")
        auto = run_sweep(rig, PLAN, workers=1, checks="cheap", settle_s="auto")
    e_fixed, e_auto = _err(fixed, rig), _err(auto, rig)
    assert e_fixed.size == 10 and e_fixed.max() > 1e-3  # the case has the error to remove
    assert e_auto.max() <= 3e-4, e_auto
    d = auto.meta["settle_design"]
    assert auto.meta["settle_s"] == "auto" and d["initial_s"] == pytest.approx(0.5, abs=1e-3)
    assert d["rounds"] and not d["above_target"] and d["target"] == 1e-4
    longest = max(s for h in d["rounds"] for s in h["settle_s"].values())
    assert 0.5 < longest <= 8 * 0.5 + 1e-9  # grown, within the cap
    # the bars are the final runs': the windows check then sees what is left, not more
    assert auto.meta["uncertainty"]["median"]["windows"] < \
        fixed.meta["uncertainty"]["median"]["windows"] / 10


def test_auto_settling_leaves_settled_runs_as_they_are():
    """Where every run's transient is already below the target, nothing is measured again
    and the matrix is the fixed settling's (same process, same records: equal)."""
    rig = scenario_rig("paper-sim")
    fixed = run_sweep(rig, "150,300", workers=1, checks="cheap")
    auto = run_sweep(rig, "150,300", workers=1, checks="cheap", settle_s="auto",
                     settle_target=1e-2)
    assert auto.meta["settle_design"]["rounds"] == []
    assert np.array_equal(auto.matrix, fixed.matrix)


def test_auto_settling_refuses_what_it_cannot_do():
    rig = scenario_rig("paper-sim")
    with pytest.raises(InputError, match="--settle must be a number of seconds or 'auto'"):
        run_sweep(rig, "150", workers=1, settle_s="soon")
    with pytest.raises(InputError, match="no background and no baseline"):
        run_sweep(rig, "150", workers=1, settle_s="auto", baseline=True)
    with pytest.raises(InputError, match="settle target must be > 0"):
        run_sweep(rig, "150", workers=1, settle_s="auto", settle_target=0.0)


def test_cli_settle_auto_and_a_bad_value(tmp_path, capsys):
    from apsam.app.cli import main

    out = tmp_path / "y.csv"
    assert main(["sweep", "--scenario", "paper-sim", "--set", "solver.settle_s=0.5",
                 "--freqs", "48,52", "--settle", "auto", "--checks", "cheap", "--quiet",
                 "--workers", "1", "--out", str(out)]) == 0
    assert out.exists()
    capsys.readouterr()
    with pytest.raises(SystemExit) as exc:  # argparse's own exit, status 2
        main(["sweep", "--scenario", "paper-sim", "--freqs", "48", "--settle", "soon",
              "--out", str(tmp_path / "z.csv")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'soon' is neither a number (s) nor 'auto'" in err[-1], err
