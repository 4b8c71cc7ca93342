"""Tests of ``apsam reproduce`` (apsam.app.reproduce, apsam.app.report, apsam.app.cli_reproduce).

One ``--quick --workers 2`` run (about a minute) is shared by the end-to-end tests. The
references are independent of the code under test: the eigenvalues of the linearised EMT
model (the sweep never reads them), the seed's own published error columns of tab_com_do
(recomputed from its published poles), and exact mirror/subset relations.
"""

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

import emt
from apsam.app.cli import main
from apsam.app.report import render
from apsam.app.reproduce import (
    branch_of,
    find_seed_tables,
    load_seed_tables,
    mean_abs_errors,
    on_branch,
    subsample_dense,
)
from apsam.response import FrequencyResponse

W1 = 2 * math.pi * 50.0


# --------------------------------------------------------------------------------------------
# Plain helpers
# --------------------------------------------------------------------------------------------


def test_on_branch_maps_a_zero_to_its_mirror():
    z = complex(-0.3, W1 + 40.0)
    assert on_branch(z, 50.0, "f1+fd") == z
    # the mirror of sigma + j(w1 + wd) is sigma + j(w1 - wd) (seed eq. 7)
    assert on_branch(z, 50.0, "f1-fd") == pytest.approx(complex(-0.3, W1 - 40.0))
    assert on_branch(on_branch(z, 50.0, "f1-fd"), 50.0, "f1+fd") == pytest.approx(z)
    assert branch_of(W1 + 1.0, 50.0) == "f1+fd"
    assert branch_of(W1 - 1.0, 50.0) == "f1-fd"


def test_subsample_dense_keeps_exactly_the_coarser_plan():
    f = np.concatenate([np.arange(-20.0, 0.0, 5.0), np.arange(0.0, 100.5, 0.5),
                        np.arange(105.0, 130.0, 5.0)])
    f = f[f != 50.0]
    resp = FrequencyResponse(f, np.tile(np.eye(2, dtype=complex), (f.size, 1, 1)), 50.0,
                             "admittance")
    for step in (1.0, 2.0):
        got = subsample_dense(resp, step).freq_hz
        inside = np.arange(step, 100.0, step)
        want = np.sort(np.concatenate([f[(f <= 0) | (f >= 100)], inside[inside != 50.0]]))
        np.testing.assert_array_equal(got, want)


def test_mean_abs_errors_reproduce_the_seed_error_columns():
    tables, _ = load_seed_tables()
    if tables is None:
        pytest.skip("the seed's tables are not available here")
    t = tables["tab_com_do"]
    ref = t["rows"][0]
    for row in t["rows"][1:]:
        pairs = [(complex(*row[k]), complex(*ref[k])) for k in (1, 2)]
        er, ei = mean_abs_errors(pairs)
        # the seed prints 3 decimals: half a unit of the last digit plus the rounding of the
        # inputs (3 decimals each)
        assert er == pytest.approx(row[3], abs=2e-3)
        assert ei == pytest.approx(row[4], abs=2e-3)
    assert mean_abs_errors([(None, 1j)]) is None


def test_missing_seed_tables_path_is_an_input_error(tmp_path):
    from apsam.errors import InputError

    with pytest.raises(InputError, match="no such file"):
        find_seed_tables(tmp_path / "nope.json")


# --------------------------------------------------------------------------------------------
# One quick run, end to end
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "rep"
    code = main(["reproduce", "--quick", "--workers", "2", "--out", str(out)])
    assert code == 0
    return out, json.loads((out / "results.json").read_text())


def test_quick_run_writes_report_results_and_figures(quick_run):
    out, res = quick_run
    text = (out / "report.md").read_text()
    for k in range(1, 9):
        assert re.search(rf"^## {k}\. ", text, re.M), f"section {k} missing"
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert images, "the report embeds no figure"
    for name in images:
        assert (out / name).is_file() and name.endswith(".png")
    assert set(res) >= {"meta", "timing", *(f"s{k}" for k in range(1, 9))}


def test_quick_run_refuses_to_overwrite(quick_run, capsys):
    out, _ = quick_run
    assert main(["reproduce", "--quick", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err


def test_sweep_poles_match_the_eigenvalues(quick_run):
    """Our pipeline (sweep -> APSAM -> yfit) against the linearised model (independent)."""
    _, res = quick_run
    for c in res["s1"]["cases"]:
        sc = emt.load_scenario("paper-sim", overrides=[f"rsc.kp={c['krp']}"])
        ev = emt.closed_loop_eigen(sc).critical_oscillatory().eigenvalue
        # on the f1+fd branch the dq pair sigma +- j wd is sigma + j(w1 + wd)
        want = complex(ev.real, W1 + abs(ev.imag))
        got = complex(*c["ours"]["z_o"])
        # 0.02 1/s, 0.05 rad/s: the sweep's measured accuracy near f1 is ~1e-4 of ||Y||
        # (sweep.rig EMT_SETTLE_S) and the estimator's bias on exact data 1e-5 1/s
        assert abs(got.real - want.real) < 0.02
        assert abs(got.imag - want.imag) < 0.05
        assert c["assessment"]["stable"] == (ev.real < 0)
    for c in res["s3"]["cases"]:
        sc = emt.load_scenario("paper-hil", overrides=[f"grid.cs={c['cs_uf'] * 1e-6!r}"])
        ev = emt.closed_loop_eigen(sc).critical_oscillatory().eigenvalue
        assert abs(c["ours"]["z_o"][0] - ev.real) < 0.02
        if ev.real > 0:  # an unstable system must never be called stable
            assert not c["assessment"]["stable"]


def test_ringdowns_match_the_eigenvalues(quick_run):
    _, res = quick_run
    for c in res["s1"]["cases"] + [c for c in res["s3"]["cases"] if c["time_domain"]]:
        td = c["time_domain"]
        assert "ringdown" in td, td
        # 0.05 1/s: the ringdown fit's window of ~1-3 s resolves sigma to a few 1e-2
        assert abs(td["ringdown"][0] - c["eigen"][0]) < 0.05


def test_seed_values_in_the_report_come_from_the_file(quick_run):
    out, res = quick_run
    tables, _ = load_seed_tables()
    if tables is None:
        pytest.skip("the seed's tables are not available here")
    text = (out / "report.md").read_text()
    for row in tables["tab_omega_damp_simulation"]["rows"]:
        assert f"j{row[5][1]:.5g}" in text
    assert res["s1"]["cases"][0]["seed"]["z_o"] == tables["tab_omega_damp_simulation"][
        "rows"][0][5]


def test_report_says_when_seed_values_are_unavailable(quick_run):
    _, res = quick_run
    res = json.loads(json.dumps(res))
    res["meta"]["seed_tables"] = None
    assert "seed's values are unavailable" in render(res, {})


def test_quick_and_burden_timings_are_reported(quick_run):
    _, res = quick_run
    assert res["timing"]["total_s"] > 0
    s2 = res["s2"]
    assert s2["points"] == 5000
    # both criteria count the same RHP zeros on the same data (independent algorithms)
    assert s2["apsam"]["rhp_zeros"] == s2["gnc"]["rhp_zeros"]


def test_bad_options_exit_2(tmp_path):
    assert main(["reproduce", "--out", str(tmp_path / "x"), "--workers", "0"]) == 2
    assert main(["reproduce", "--out", str(tmp_path / "x"), "--seed-tables",
                 str(tmp_path / "missing.json")]) == 2
    assert main(["reproduce", "--out", str(tmp_path / "x"), "--scheduler", "tcp://x:1"]) == 2
    assert not Path(tmp_path / "x" / "report.md").exists()
