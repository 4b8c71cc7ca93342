"""Per-point uncertainties carried through (issue 30, item 4): the response object, the native
files, and the assessment's noise model.

Truth: the exact zeros of D of synthetic state-space devices (:mod:`apsam.synthetic.cases`,
class ``seed-sim``: the critical zero at 52-60 Hz, sigma -0.3..+0.3 1/s, eigenvalues of the
interconnection). The noise is the project's ``noise_rel`` model (:mod:`apsam.noise`),
``Y (1 + u eps)``, ``E|eps|^2 = 1``, with a level that changes 30-fold with frequency: 0.1 %
in [0, 100) Hz (where the critical zero and its mirror lie) and 3 % elsewhere, or the reverse.
The true per-point levels are given to the assessment as the data's uncertainty.
"""

import functools
import json
import warnings

import numpy as np
import pytest

from apsam.app.cli.dispatch import main
from apsam.assess import assess
from apsam.errors import InputError
from apsam.formats.native import read_response, write_response
from apsam.grid import SeriesRLC
from apsam.response import FrequencyResponse
from apsam.synthetic import cases as sc

F1 = sc.F1_HZ
N_CASES = 10
LOW, HIGH = 0.001, 0.03


def profile(f, inside, outside):
    """Per-point, per-entry levels: ``inside`` for 0 <= f < 100 Hz, ``outside`` elsewhere."""
    band = (f >= 0.0) & (f < 2 * F1)
    return np.where(band, inside, outside)[:, None, None] * np.ones((1, 2, 2))


def noisy(case, k, inside, outside):
    """The case's seed-plan scan with the profile's noise, carrying the true levels."""
    f = sc.plan("seed", case.c_f)
    y0 = case.response(f).matrix
    u = profile(f, inside, outside)
    rng = np.random.default_rng(100 + k)
    eps = (rng.standard_normal(y0.shape) + 1j * rng.standard_normal(y0.shape)) / np.sqrt(2)
    return FrequencyResponse(f, y0 * (1.0 + u * eps), F1, uncertainty=u)


def grid_of(case):
    return SeriesRLC(r_ohm=sc.R_OHM, l_h=sc.L_H, c_f=case.c_f)


def within(a, case, k=3.0):
    """The reported critical pole is the exact critical zero (or its MSD mirror) within ``k``
    reported uncertainties in both parts."""
    cp = a.critical_pole
    if cp is None or cp.uncertainty is None:
        return False
    z = case.critical
    mirror = complex(z.real, 4 * np.pi * F1 - z.imag)
    return any(abs(cp.real - w.real) <= k * cp.uncertainty[0]
               and abs(cp.imag - w.imag) <= k * cp.uncertainty[1] for w in (z, mirror))


@functools.cache
def runs(inside, outside, n, single=True):
    """(case, assessment with the single estimate (None unless ``single``), assessment with
    the per-point bars)."""
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for k, case in enumerate(sc.cases("seed-sim", n)):
            y = noisy(case, k, inside, outside)
            out.append((case, assess(y, grid_of(case), use_uncertainty=False) if single
                        else None, assess(y, grid_of(case), use_uncertainty=True)))
    return out


# -- the object ---------------------------------------------------------------------------

def _response(n=12, seed=0):
    rng = np.random.default_rng(seed)
    f = np.linspace(60.0, 200.0, n)
    m = rng.normal(size=(n, 2, 2)) + 1j * rng.normal(size=(n, 2, 2))
    u = rng.uniform(0.001, 0.03, size=(n, 2, 2))
    return FrequencyResponse(f, m, F1, uncertainty=u)


@pytest.mark.parametrize("bad, what", [
    (np.ones((3, 2, 2)), "shape"), (np.full((12, 2, 2), np.nan), "non-finite"),
    (-np.ones((12, 2, 2)), "negative")])
def test_uncertainty_is_validated_in_one_line(bad, what):
    r = _response()
    with pytest.raises(InputError) as exc:
        FrequencyResponse(r.freq_hz, r.matrix, F1, uncertainty=bad)
    assert what in str(exc.value) and "\n" not in str(exc.value)


def test_uncertainty_follows_selection_sorting_and_mirroring():
    r = _response()
    sub = r.select(np.array([1, 5, 7]))
    assert np.array_equal(sub.uncertainty, r.uncertainty[[1, 5, 7]])
    with pytest.warns(UserWarning):
        s = FrequencyResponse(r.freq_hz[::-1], r.matrix[::-1], F1,
                              uncertainty=r.uncertainty[::-1])
    assert np.array_equal(s.uncertainty, r.uncertainty)
    c = r.completed_by_mirror()
    # each mirrored sample 2 f1 - f carries its source's errors swapped (P conj(Y) P)
    for i, fm in enumerate(2 * F1 - r.freq_hz):
        j = int(np.argmin(np.abs(c.freq_hz - fm)))
        assert np.array_equal(c.uncertainty[j], r.uncertainty[i][::-1, ::-1])
    assert r.between(100.0, 150.0).uncertainty.shape[0] == len(r.between(100.0, 150.0))


def test_inversion_propagates_the_absolute_errors_in_quadrature():
    # independent reference: Monte Carlo of the noise model itself; 40000 draws give the rms
    # to ~0.4 % (1/sqrt(2 N)), first-order theory differs by O(u^2) ~ 1e-3: 3 % tolerance
    r = _response()
    z = r.inverted()
    rng = np.random.default_rng(1)
    k, n = 4, 40000
    eps = (rng.standard_normal((n, 2, 2)) + 1j * rng.standard_normal((n, 2, 2))) / np.sqrt(2)
    inv = np.linalg.inv(r.matrix[k] * (1.0 + r.uncertainty[k] * eps))
    exact = np.linalg.inv(r.matrix[k])
    mc = np.sqrt(np.mean(np.abs(inv - exact) ** 2, axis=0)) / np.abs(exact)
    assert z.uncertainty[k] == pytest.approx(mc, rel=0.03)
    assert z.kind == "impedance"


def test_of_copies_a_sweep_results_uncertainty():
    class Result:  # the fields of sweep.result.SweepResult (apsam does not import sweep)
        pass
    r = _response()
    res = Result()
    res.freq_hz, res.matrix, res.f1_hz, res.meta, res.kind = r.freq_hz, r.matrix, F1, {}, \
        "admittance"
    assert FrequencyResponse.of(res).uncertainty is None
    res.uncertainty = r.uncertainty
    assert np.array_equal(FrequencyResponse.of(res).uncertainty, r.uncertainty)
    # a failed check (NaN) is taken as the worst measured value, never as exact
    res.uncertainty = r.uncertainty.copy()
    res.uncertainty[3, 0, 1] = np.nan
    with pytest.warns(UserWarning, match="unknown"):
        got = FrequencyResponse.of(res)
    assert got.uncertainty[3, 0, 1] == np.nanmax(res.uncertainty)
    assert got.meta["uncertainty_unknown"] == 1


# -- the files ----------------------------------------------------------------------------

@pytest.mark.parametrize("ext", ["csv", "npz", "mat"])
def test_native_round_trip_keeps_u_to_the_printed_precision(tmp_path, ext):
    # CSV writes 17 significant digits (repr): the read value is the written one exactly
    r = _response()
    p = write_response(r, tmp_path / f"y.{ext}")
    back = read_response(p)
    assert np.array_equal(back.uncertainty, r.uncertainty)
    assert np.array_equal(back.matrix, r.matrix)
    if ext == "csv":
        header = next(ln for ln in p.read_text().splitlines() if not ln.startswith("#"))
        assert header.endswith(",u11,u12,u21,u22")


def test_a_file_without_u_reads_unchanged(tmp_path):
    r = _response()
    plain = FrequencyResponse(r.freq_hz, r.matrix, F1)
    p = write_response(plain, tmp_path / "y.csv")
    text = p.read_text()
    assert "u11" not in text
    back = read_response(p)
    assert back.uncertainty is None
    assert np.array_equal(back.matrix, r.matrix) and np.array_equal(back.freq_hz, r.freq_hz)
    # the same bytes as a writer that never heard of u: the data columns are the old ones
    lines = [ln for ln in text.splitlines() if not ln.startswith("#")]
    assert lines[0] == "freq_hz,y11_re,y11_im,y12_re,y12_im,y21_re,y21_im,y22_re,y22_im"
    assert all(len(ln.split(",")) == 9 for ln in lines)


def test_u_columns_all_or_none_and_not_negative(tmp_path):
    p = write_response(_response(), tmp_path / "y.csv")
    text = p.read_text()
    lines = text.splitlines()
    hdr = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    cut = tmp_path / "cut.csv"
    cut.write_text("\n".join(lines[:hdr] + [",".join(lines[hdr].split(",")[:-1])]
                             + [",".join(ln.split(",")[:-1]) for ln in lines[hdr + 1:]]))
    with pytest.raises(InputError, match="u22"):
        read_response(cut)
    neg = tmp_path / "neg.csv"
    row = lines[hdr + 1].split(",")
    row[-1] = "-0.01"
    neg.write_text("\n".join([*lines[:hdr + 1], ",".join(row), *lines[hdr + 2:]]))
    with pytest.raises(InputError, match=r"u22.*negative"):
        read_response(neg)


def test_a_frame_change_conserves_the_total_error_variance(tmp_path):
    # dq = A^-1 Y A with A unitary: quadrature propagation through |A|^2 keeps the sum of the
    # entries' variances of each sample (columns of |A|^2 sum to 1); to rounding
    r = _response()
    p = write_response(r, tmp_path / "y.csv", frame="dq")
    back = read_response(p)
    for i, f in enumerate(r.freq_hz):
        j = int(np.argmin(np.abs(back.freq_hz - f)))
        v_in = np.sum((r.uncertainty[i] * np.abs(r.matrix[i])) ** 2)
        v_out = np.sum((back.uncertainty[j] * np.abs(back.matrix[j])) ** 2)
        assert v_out == pytest.approx(v_in, rel=1e-9)


# -- the assessment -----------------------------------------------------------------------

def test_per_point_bars_decide_at_least_as_often_and_never_wrong():
    """0.1 % where the critical zero is, 3 % elsewhere: the single estimate (the median over
    windows, ~2.2 %) overstates the noise at the zero 20-fold. Measured: per-point 10 of 10
    right, resolved and within 3 uncertainties; the estimate 3 of 10 (the rest unresolved)."""
    good_pp = good_est = 0
    for case, est, pp in runs(LOW, HIGH, N_CASES):
        for a in (est, pp):
            assert not a.resolved or a.rhp_zeros == case.truth, "confident wrong verdict"
        good_est += bool(est.resolved and within(est, case))
        good_pp += bool(pp.resolved and within(pp, case))
        assert pp.extra["noise"]["model"] == "per-point"
        assert est.extra["noise"]["model"] == "estimated"
    assert good_pp >= good_est
    assert good_pp >= 8, (good_pp, good_est)


def test_significance_decided_by_the_bars_not_by_the_single_level():
    """Case 0 (an RHP pair +0.1 1/s at 56 Hz): with the single level the model's critical
    zero is not significant (0.115 +- 0.038, measured) and the verdict unresolved; with the
    per-point bars it is (0.099 +- 0.0016) and the verdict UNSTABLE with 2 RHP zeros."""
    case, est, pp = runs(LOW, HIGH, N_CASES)[0]
    assert case.truth == 2 and case.critical.real == pytest.approx(0.1, abs=1e-6)
    assert not est.extra["model"]["critical_pole"]["significant"] and not est.resolved
    crit = pp.extra["model"]["critical_pole"]
    assert crit["significant"] and crit["real"] == pytest.approx(0.1, abs=3 * 0.0016 + 1e-3)
    assert pp.resolved and pp.rhp_zeros == 2 and not pp.stable


def test_large_bars_where_the_zero_is_give_no_confident_wrong_verdict():
    """The reverse profile (3 % at the zero, 0.1 % elsewhere): the estimate (~0.1 %)
    understates the noise at the zero. Measured on 6 cases: per-point resolved 3, all right
    and within 3 uncertainties (the estimate, not run here to save time, resolved none of
    12)."""
    resolved = 0
    for case, _, pp in runs(HIGH, LOW, 6, single=False):
        assert not pp.resolved or pp.rhp_zeros == case.truth, "confident wrong verdict"
        if pp.resolved:
            resolved += 1
            assert within(pp, case)
    assert resolved >= 2


def test_json_reports_both_noise_levels(tmp_path, capsys):
    case, _, pp = runs(LOW, HIGH, N_CASES)[3]
    y = noisy(case, 3, LOW, HIGH)
    p = write_response(y, tmp_path / "y.csv")
    # the default (for now) is the estimated level; the bars are reported beside it
    code = main(["assess", str(p), "--json", "--r", str(sc.R_OHM), "--l", str(sc.L_H)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert json.loads(out)["noise"]["model"] == "estimated"
    code = main(["assess", str(p), "--json", "--r", str(sc.R_OHM), "--l", str(sc.L_H),
                 "--noise-model", "per-point"])
    out, err = capsys.readouterr()
    assert code == 0, err
    j = json.loads(out)
    assert j["noise"]["model"] == "per-point"
    assert j["noise"]["per_point_max_rel"] == pytest.approx(HIGH)
    assert j["noise"]["per_point_median_rel"] in (pytest.approx(LOW), pytest.approx(HIGH))
    assert j["noise"]["estimated_rel"] == pytest.approx(pp.extra["noise_rel_estimated"])
    assert (j["stable"], j["rhp_zeros"], j["resolved"]) == (pp.stable, pp.rhp_zeros,
                                                            pp.resolved)
    # --noise declared: the bars are not used, and the JSON says so
    code = main(["assess", str(p), "--json", "--r", str(sc.R_OHM), "--l", str(sc.L_H),
                 "--noise", "0.01"])
    out, _ = capsys.readouterr()
    assert code == 0 and json.loads(out)["noise"]["model"] == "declared"


def test_margin_boundary_and_locus_carry_the_bars():
    """Case 6 (sigma -0.1 1/s on the base grid) against the series resistance: the exact
    boundary (the closed loop's rightmost zero crossing the axis, by eigenvalues) is
    r* = 0.03190 ohm; measured 0.03160 +- 0.00031 from the per-point bars (1 sigma). The locus
    gets its sigma per value of r; without bars the JSON has none of the new keys."""
    from scipy.optimize import brentq

    from apsam.margin.compute import margin
    from apsam.margin.family import series_family
    from apsam.synthetic import devices as sy

    case = sc.cases("seed-sim", 7)[6]
    y = noisy(case, 6, LOW, HIGH)

    def crit(r):
        z = sy.closed_loop_zeros_msd(case.device, F1, r, sc.L_H, None)
        return float(np.max(z.real[np.abs(z.real) < 5.0]))

    exact = brentq(crit, 0.02, 0.05, xtol=1e-12)
    family = series_family(SeriesRLC(sc.R_OHM, sc.L_H), "r", F1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = margin(y, family, 0.0, 0.1, points=3, max_points=5, use_uncertainty=True)
    j = res.to_json()
    assert j["noise_model"] == "per-point"
    assert len(j["locus"]["real_uncertainty"]) == len(j["locus"]["p"])
    (b,) = [b for b in j["boundaries"] if b["method"] == "critical pole"]
    assert b["uncertainty"] is not None and 0 < b["uncertainty"] < 0.01
    assert abs(b["value"] - exact) <= 3 * b["uncertainty"]
    # the sigma it rests on: at the evaluated r nearest the boundary, the locus' bar covers the
    # exact zero's real part within 3 of them
    i = int(np.argmin(np.abs(np.array(j["locus"]["p"]) - exact)))
    assert abs(j["locus"]["real"][i] - crit(j["locus"]["p"][i])) <= \
        3 * j["locus"]["real_uncertainty"][i]
    # without bars the JSON has no new key (the full JSON of margins without bars was
    # compared with the tree before this change: identical)
    import dataclasses

    plain = dataclasses.replace(res, real_uncertainty=None, imag_uncertainty=None).to_json()
    assert "noise_model" not in plain and "real_uncertainty" not in plain["locus"]
