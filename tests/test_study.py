"""Parameter studies (apsam.app.study, ``apsam study``): grid parsing, local vs Dask, resume,
failed points, the stability-map figures, and one EMT study against the eigenvalues.

Toy studies use the toy device (its own parameters as grid axes) on a fixed series R-L-C
grid; the EMT study is checked against ``emt.closed_loop_eigen`` computed here.
"""

from __future__ import annotations

import csv
import json
import math
import warnings

import numpy as np
import pytest

import apsam.errors
import emt.errors
from apsam.app import study
from apsam.app.cli.study import write_figures
from apsam.app.study import grid_points, parse_grid_param, run_study, without_timing

#: what the application passes on from the user: its own errors and the models'
InputError = (apsam.errors.InputError, emt.errors.InputError)

#: The toy on a grid with a lightly damped critical zero (see tests/test_sweep_adaptive.py).
TOY_SETTINGS = {"grid": [0.05, 5e-3, 2e-3]}
AXES_2X2 = [("toy.kp_d", ("0.8", "0.6")), ("toy.kp_q", ("0.3", "0.4"))]


def test_parse_grid_param_ranges_and_lists_are_exact():
    key, vals = parse_grid_param("rsc.kp=0.08:0.2:0.02")
    assert key == "rsc.kp"
    assert vals == ("0.08", "0.1", "0.12", "0.14", "0.16", "0.18", "0.2")
    assert parse_grid_param("grid.cs=600e-6,800e-6,600e-6") == ("grid.cs", ("0.0006", "0.0008"))
    for bad in ("rsc.kp", "=1,2", "rsc.kp=a,b", "rsc.kp=1:0:0.1", "kp=1"):
        with pytest.raises(InputError):
            parse_grid_param(bad)
    pts = grid_points([("a.x", ("1", "2")), ("b.y", ("3", "4", "5"))])
    assert len(pts) == 6 and pts[1] == {"a.x": "1", "b.y": "4"}
    with pytest.raises(InputError):
        grid_points([("a.x", ("1",)), ("a.x", ("2",))])


def _toy_study(tmp_path, name, axes, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_study("toy", axes, tmp_path / name, tol_sigma=0.05, tol_omega=0.5,
                         sweep_settings=TOY_SETTINGS, **kw)


def test_toy_study_local_and_dask_identical(tmp_path):
    distributed = pytest.importorskip("distributed")
    local = _toy_study(tmp_path, "local", AXES_2X2, workers=2)
    assert [r["status"] for r in local] == ["ok"] * 4
    assert [r["params"] for r in local] == grid_points(AXES_2X2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        dask = _toy_study(tmp_path, "dask", AXES_2X2, executor="dask",
                          scheduler=cluster.scheduler_address)
    assert without_timing(dask) == without_timing(local)
    # the files: one CSV row per point, the JSON summary, the maps (drawn from the records
    # by the command line's layer); no checkpoint left
    out = tmp_path / "local"
    assert write_figures(out, AXES_2X2, local) == [out / "map_sigma.png",
                                                   out / "map_frequency.png"]
    rows = list(csv.DictReader((out / "study.csv").open()))
    assert [int(r["index"]) for r in rows] == [0, 1, 2, 3]
    doc = json.loads((out / "study.json").read_text())
    assert doc["summary"]["points"] == 4 and doc["summary"]["failed"] == 0
    assert (out / "map_sigma.png").stat().st_size > 0
    assert not (out / study.CHECKPOINT_NAME).exists()


def test_failed_point_reported_and_resume_recomputes_nothing_finished(tmp_path):
    # ki_d = 0 makes the toy's equilibrium undefined (integrator state = drop / ki_d): the
    # task raises inside; the point must be reported, not dropped
    axes = [("toy.ki_d", ("60", "0", "40"))]
    first = _toy_study(tmp_path, "s", axes, workers=1)
    assert [r["status"] for r in first] == ["ok", "failed", "ok"]
    assert "ZeroDivisionError" in first[1]["error"]
    part = tmp_path / "s" / study.CHECKPOINT_NAME
    assert part.exists()  # kept: a point failed, resume retries it
    rows = list(csv.DictReader((tmp_path / "s" / "study.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "failed", "ok"]
    # simulate an interrupt after the first finished point: keep the header and one record
    lines = part.read_text().splitlines()
    part.write_text("\n".join(lines[:2]) + "\n")
    kept = json.loads(lines[1])
    again = _toy_study(tmp_path, "s", axes, workers=1, resume=True)
    assert without_timing(again) == without_timing(first)
    # the kept point was not recomputed: its record (wall time included) came from the file
    assert again[kept["index"]]["wall_s"] == kept["wall_s"]
    with pytest.raises(InputError, match="checkpoint exists"):
        _toy_study(tmp_path, "s", axes, workers=1)


def test_stability_maps_take_an_axis():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from apsam.plots.study import map_data, plot_frequency_map, plot_sigma_map

    axes = [("a.x", ("1", "2", "3")), ("b.y", ("1", "2", "3"))]
    recs = []
    for i, p in enumerate(grid_points(axes)):
        s = float(p["b.y"]) - 2.0 + 0.1 * float(p["a.x"])
        recs.append({"index": i, "status": "failed" if i == 4 else "ok", "sigma": s,
                     "freq_hz": 60.0, "stable": s < 0, "resolved": True,
                     "truth_stable": s < 0.15, "truth_rightmost_sigma": s - 0.15,
                     "agree": (s < 0) == (s < 0.15)})
    d = map_data(axes, recs)
    assert d.sigma.shape == (3, 3) and d.failed[1, 1] and np.isnan(d.sigma[1, 1])
    assert d.disagree.sum() == sum(not r["agree"] for r in recs if r["status"] == "ok")
    fig, ax = plt.subplots()
    assert plot_sigma_map(d, ax=ax) is fig
    assert plot_frequency_map(d) is not fig
    plt.close("all")


def test_emt_study_cli_with_truth(tmp_path, capsys):
    import emt
    from apsam.app.cli.dispatch import main

    out = tmp_path / "st"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rc = main(["study", "--scenario", "paper-sim", "--grid-param", "rsc.kp=0.15,0.1",
                   "--tol-sigma", "0.02", "--tol-omega", "0.5", "--truth", "--workers", "2",
                   "--quiet", "--json", "--out", str(out)])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["points"] == 2 and summary["failed"] == 0
    doc = json.loads((out / "study.json").read_text())
    w1 = 2 * math.pi * 50.0
    for rec in doc["points"]:
        eig = emt.closed_loop_eigen(emt.load_scenario("paper-sim", tuple(rec["overrides"])))
        cands = [complex(lam.real, w1 + s * abs(lam.imag)) for lam in eig.eigenvalues
                 if lam.imag > 1e-6 for s in (1, -1)]
        ref = min(cands, key=lambda c: abs(c - complex(rec["sigma"], rec["omega"])))
        # the tolerances asked of the sweep, doubled: a round's change below tol_sigma does
        # not bound the error by tol_sigma, but the convergence here is geometric
        assert abs(rec["sigma"] - ref.real) <= 0.04
        assert abs(rec["omega"] - ref.imag) <= 1.0
        assert rec["truth_stable"] == eig.stable
        assert rec["agree"] == (rec["stable"] == eig.stable)
    # a finished study is not overwritten
    assert main(["study", "--scenario", "paper-sim", "--grid-param", "rsc.kp=0.15",
                 "--out", str(out), "--quiet"]) == 2


@pytest.mark.parametrize("axis, says", [
    ("rsc.kpp=0.1,0.2", "--grid-param rsc.kpp=0.1: unknown parameter 'rsc.kpp'"),
    ("rsc.kp_d=0.1,-0.2", "--grid-param rsc.kp_d=-0.2: rsc.kp_d must be >= 0"),
])
def test_a_grid_value_the_scenario_refuses_is_refused_before_any_point(tmp_path, capsys, axis,
                                                                        says):
    """A grid key the scenario has not, or a value out of its range: exit 2 with one line
    naming the option and the value, before any point runs (each point would fail alike
    after its own start-up) and before the output directory is made."""
    from apsam.app.cli import main

    out = tmp_path / "study"
    assert main(["study", "--scenario", "paper-sim", "--grid-param", axis, "--out", str(out),
                 "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"apsam study: error: {says}"), err
    assert not out.exists()
