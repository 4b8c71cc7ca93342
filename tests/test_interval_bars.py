"""The interval study with error bars (issue 30, item 4): ``apsam reproduce``'s interval table
(the seed's ``Table_f_jiange``) carries the assessed critical pole with its bars and says
whether each difference from the finest interval is larger than the bars; the band figure
(:mod:`apsam.plots.interval`) draws the bands it is given.

Truth: hand-made rows (differences and bars chosen so each verdict is known), and a
synthetic state-space device (:mod:`apsam.synthetic.cases`, ``seed-sim`` case 0: its
critical zero 0.1 + j351.70 1/s, rad/s, an eigenvalue of the interconnection) measured with
0.1 % per-point noise whose level is given to the assessment as the data's bars.
"""

import warnings

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from apsam.app.branches import branch_of
from apsam.app.reproduce.estimators import fbars, frequency_interval, vs_finest_text
from apsam.app.reproduce.figures import interval_series
from apsam.app.reproduce.rows import (
    assessed_pole,
    quiet_assess,
    subsample_dense,
    versus_finest,
)
from apsam.grid import SeriesRLC
from apsam.plots.interval import IntervalSeries, plot_interval_bands
from apsam.response import FrequencyResponse
from apsam.synthetic import cases as sc

F1 = sc.F1_HZ
STEPS = (2.0, 1.0, 0.5)


def _bands(ax):
    """The fill_between collections of an axes."""
    return [c for c in ax.collections if isinstance(c, PolyCollection)]


def _band_limits(band, x):
    """(lower, upper) of a fill_between band at abscissa ``x`` (its polygon's vertices)."""
    v = band.get_paths()[0].vertices
    ys = v[np.isclose(v[:, 0], x), 1]
    return ys.min(), ys.max()


# -- the band figure ----------------------------------------------------------------------

def test_band_figure_draws_the_given_bands():
    """Bands from x - u to x + u at every interval where u is finite, none where it is not
    (the 2 Hz omega bar is NaN: the omega band spans only 0.5 and 1 Hz)."""
    sr = IntervalSeries("case", step_hz=[2.0, 1.0, 0.5], sigma=[0.3, 0.2, 0.1],
                        omega=[350.0, 351.0, 351.5], u_sigma=[0.05, 0.02, 0.01],
                        u_omega=[np.nan, 0.2, 0.1], ref_sigma=0.1, ref_omega=351.6)
    fig = plot_interval_bands([sr])
    assert isinstance(fig, Figure)
    ax_s, ax_w = fig.axes
    (bs,), (bw,) = _bands(ax_s), _bands(ax_w)
    for x, s, u in zip(sr.step_hz, sr.sigma, sr.u_sigma, strict=True):
        assert _band_limits(bs, x) == pytest.approx((s - u, s + u), abs=1e-12)
    assert _band_limits(bw, 1.0) == pytest.approx((350.8, 351.2), abs=1e-9)
    assert _band_limits(bw, 0.5) == pytest.approx((351.4, 351.6), abs=1e-9)
    assert not np.isclose(bw.get_paths()[0].vertices[:, 0], 2.0).any()
    # the eigenvalue is drawn as the reference line
    assert any(np.allclose(ln.get_ydata(), 0.1) for ln in ax_s.get_lines())


def test_band_figure_on_given_axes_one_row_per_series():
    fig = Figure()
    pairs = [(fig.add_subplot(2, 2, 1), fig.add_subplot(2, 2, 2)),
             (fig.add_subplot(2, 2, 3), fig.add_subplot(2, 2, 4))]
    mk = [IntervalSeries(f"c{k}", [1.0, 0.5], [k, k], [1.0, 1.0], [0.1, 0.1], [0.1, 0.1])
          for k in range(2)]
    assert plot_interval_bands(mk, ax=pairs) is fig
    assert all(len(_bands(a)) == 1 for pair in pairs for a in pair)
    with pytest.raises(ValueError, match="pairs"):
        plot_interval_bands(mk, ax=pairs[:1])
    with pytest.raises(ValueError, match="shape"):
        IntervalSeries("bad", [1.0, 0.5], [0.0], [1.0, 1.0], [0.1, 0.1], [0.1, 0.1])


# -- the table's rows ---------------------------------------------------------------------

def _row(step, z, u):
    return {"step_hz": step, "assessed": {"z_o": z, "uncertainty": u}}


def test_versus_finest_on_hand_made_rows():
    """Finest 0.5 Hz: 0 + j350 +- (0.03, 0.4). 2 Hz: d sigma 0.2 against sqrt(0.04^2 +
    0.03^2) = 0.05 (real), d omega 0.3 against 0.5 (within); 1 Hz: both within; 4 Hz: no
    bars (no verdict, never "within")."""
    rows = [_row(2.0, [0.2, 350.3], [0.04, 0.3]), _row(1.0, [0.01, 349.9], [0.04, 0.3]),
            _row(0.5, [0.0, 350.0], [0.03, 0.4]), _row(4.0, [1.0, 340.0], None)]
    versus_finest(rows)
    v2, v1, v05, v4 = (r["assessed"]["vs_finest"] for r in rows)
    assert v05 == {"finest": True, "step_hz": 0.5}
    assert v2["u"] == pytest.approx([0.05, 0.5]) and v2["d"] == pytest.approx([0.2, 0.3])
    assert v2["real"] == [True, False] and v1["real"] == [False, False]
    assert v4 is None
    cells = [vs_finest_text(r["assessed"]) for r in rows]
    assert cells == ["real (sigma)", "within bars", "finest", "no bars"]
    assert fbars(rows[0]["assessed"]) == "0.2 +- 0.04, 350.3 +- 0.3"
    assert "(no bars)" in fbars(rows[3]["assessed"])


def test_versus_finest_without_any_bars_gives_no_verdict():
    rows = [_row(2.0, [0.2, 350.3], None), _row(1.0, None, None)]
    versus_finest(rows)
    assert all(r["assessed"]["vs_finest"] is None for r in rows)


def _synthetic_rows():
    """Case 0 of seed-sim on a seed-like plan with a 0.5 Hz dense band, 0.1 % noise per
    point carried as its bars; the interval rows as section 4 builds them."""
    case = sc.cases("seed-sim", 1)[0]
    f = np.unique(np.concatenate([np.arange(-1000.0, -200.0, 10.0),
                                  np.arange(-200.0, 0.0, 5.0), np.arange(0.0, 100.01, 0.5),
                                  np.arange(105.0, 201.0, 5.0),
                                  np.arange(210.0, 1001.0, 10.0)]))
    y0 = case.response(f).matrix
    u = np.full(y0.shape, 1e-3)
    rng = np.random.default_rng(7)
    eps = (rng.standard_normal(y0.shape) + 1j * rng.standard_normal(y0.shape)) / np.sqrt(2)
    y = FrequencyResponse(f, y0 * (1.0 + u * eps), F1, uncertainty=u)
    grid = SeriesRLC(r_ohm=sc.R_OHM, l_h=sc.L_H, c_f=case.c_f)
    z = case.critical
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for step in STEPS:
            ys = subsample_dense(y, step)
            rows.append({"step_hz": step, "points": len(ys),
                         "assessed": assessed_pole(quiet_assess(ys, grid, use_uncertainty=True), F1,
                                                   branch_of(z.imag, F1), z)})
    versus_finest(rows)
    return case, rows


def test_interval_rows_carry_finite_bars_that_cover_the_exact_zero():
    """Every row: resolved, the right verdict (2 RHP zeros: unstable), the per-point noise
    model, finite positive bars (measured ~0.0015 1/s and rad/s for 0.1 % noise) with the
    exact zero within 3 bars in both parts (measured within 0.4). The rows are the same
    noisy measurement subsampled, so no difference from the finest is real (measured
    <= 0.35 of the combined bar): none may be called real."""
    case, rows = _synthetic_rows()
    assert case.truth == 2 and case.critical.real == pytest.approx(0.1, abs=1e-6)
    assert [r["points"] for r in rows] == [271, 321, 421]
    for r in rows:
        p = r["assessed"]
        assert p["resolved"] and not p["stable"] and p["noise"] == "per-point"
        u = np.array(p["uncertainty"])
        assert np.isfinite(u).all() and (u > 0).all() and (u < 0.05).all()
        assert (np.array(p["error"]) <= 3.0 * u).all(), (p["error"], u)
    assert all(fbars(r["assessed"]).endswith("(unstable)") for r in rows)
    assert rows[-1]["assessed"]["vs_finest"]["finest"]
    assert [vs_finest_text(r["assessed"]) for r in rows[:2]] == ["within bars"] * 2
    # the figure's data are these rows, the eigenvalue the reference
    s4 = {"cases": [{"krp": 0.1, "eigen": [case.critical.real, case.critical.imag],
                     "rows": rows}]}
    (sr,) = interval_series(s4)
    assert sr.u_sigma == pytest.approx([r["assessed"]["uncertainty"][0] for r in rows])
    assert sr.ref_sigma == pytest.approx(0.1, abs=1e-6)


def test_report_table_prints_the_bars_and_keeps_its_columns():
    """The section's table keeps the seed's and the estimators' columns and adds the
    assessed pole with bars and the vs-finest verdict (hand-made section-4 results)."""
    rows = [{"step_hz": 2.0, "points": 270,
             "linear": {"z_o": [-3.9, 353.7], "error": [0.7, 0.8]},
             "yfit": {"z_o": [-3.2, 352.8], "error": [0.003, 0.02]},
             **_row(2.0, [-3.0, 352.8], [0.03, 0.12])},
            {"step_hz": 1.0, "points": 320,
             "linear": {"z_o": [-2.9, 355.7], "error": [0.3, 2.8]},
             "yfit": {"z_o": [-3.21, 352.84], "error": [0.002, 0.001]},
             **_row(1.0, [-3.21, 352.84], [0.006, 0.011])}]
    versus_finest(rows)
    res = {"meta": {"seed_tables": None},
           "s4": {"steps_hz": [2.0, 1.0], "all_steps_hz": [2.0, 1.0, 0.5], "seed": None,
                  "cases": [{"krp": 0.15, "eigen": [-3.207, 352.84], "rows": rows,
                             "checks": ["conditioning", "windows"]}]}}
    text = "\n".join(frequency_interval(res, {}))
    header = next(ln for ln in text.splitlines() if ln.startswith("| Krp"))
    for col in ("seed (Table_f_jiange)", "ours, linear", "ours, yfit", "|d sigma| yfit",
                "ours, assessed (sigma +- u, omega +- u)", "vs finest"):
        assert col in header
    assert "-3 +- 0.03, 352.8 +- 0.12 | real (sigma)" in text
    assert "| finest |" in text and "conditioning, windows" in text
    assert "more than the bars in Krp 0.15 at 2 Hz" in text
