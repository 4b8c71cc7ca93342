"""Lessons 4 and 5 of the teaching notebooks (:mod:`apsam.app.lessons.notebook`): the critical pole
and the sweep interval (on the synthetic device of lessons 2-4, then on the swept
``paper-sim`` DFIG), and the series compensation of ``paper-hil``. The DFIG lessons need the
simulator and import it when called.

A dq eigenvalue ``sigma +- j w_d`` is compared with an estimate on the MSD branch nearer it
(:mod:`apsam.app.branches`; the mirror relation of seed eq. 7).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np
from matplotlib.figure import Figure

from apsam.app import models
from apsam.app.branches import dq_on_branch, mirror_omega, reported_branch
from apsam.app.lessons.synthetic import (
    F1_HZ,
    dt_idta_figure,
    lesson_device,
    lesson_grid,
    plan_hz,
)
from apsam.assess import assess
from apsam.critical_pole.estimate import estimate_critical_pole
from apsam.grid import SeriesRLC
from apsam.response import FrequencyResponse
from apsam.synthetic import devices as synthetic

# --------------------------------------------------------------------------------------------
# Lesson 4: the critical pole and the sweep interval
# --------------------------------------------------------------------------------------------
ESTIMATORS = ("linear", "cubic", "lagrange", "yfit")


def with_noise(response: FrequencyResponse, level: float, seed: int = 0) -> FrequencyResponse:
    """``Y (1 + e)`` per entry, ``Re e`` and ``Im e`` independent normal of standard deviation
    ``level`` (dimensionless); the convention of ``assess(noise_rel=...)``."""
    rng = np.random.default_rng(seed)
    shape = response.matrix.shape
    e = level * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))
    return response.replace(matrix=response.matrix * (1.0 + e))


def estimator_table(sigma: float = 0.26, steps: Sequence[float] = (2.0, 1.0, 0.5),
                    estimators: Sequence[str] = ESTIMATORS, noise: float = 0.0,
                    seed: int = 0) -> list[dict]:
    """Critical-pole estimates of every estimator at every sweep interval (Hz).

    Each row: ``step_hz``, ``estimator``, ``zero`` (complex rad/s or None), ``exact`` (the
    exact zero of the MSD branch nearer the estimate), the errors ``err_real`` (1/s) and
    ``err_imag`` (rad/s) against it.
    """
    dev, z = lesson_device(sigma)
    # a dq mode shows as two MSD zeros, z and its mirror sigma + j(2 w1 - w): an estimate
    # is judged against the nearer one
    pair = (complex(z), complex(z.real, mirror_omega(z.imag, F1_HZ)))
    rows = []
    for step in steps:
        resp = synthetic.admittance_response(dev, plan_hz(step), F1_HZ)
        if noise > 0:
            resp = with_noise(resp, noise, seed)
        for name in estimators:
            cp = estimate_critical_pole(resp, lesson_grid(), estimator=name, noise_rel=noise)
            zero = None if cp is None else cp.zero
            ref = pair[0] if zero is None else min(pair, key=lambda p: abs(p.imag - zero.imag))
            rows.append({"step_hz": float(step), "estimator": name, "zero": zero,
                         "exact": ref,
                         "err_real": None if zero is None else abs(zero.real - ref.real),
                         "err_imag": None if zero is None else abs(zero.imag - ref.imag)})
    return rows


def critical_pole_view(step_hz: float = 1.0, noise: float = 0.0, sigma: float = 0.26) -> Figure:
    """Callback: where each estimator puts the critical zero at one sweep interval, and the
    real-part errors of all estimators at 2, 1 and 0.5 Hz."""
    rows = estimator_table(sigma, steps=sorted({2.0, 1.0, 0.5, float(step_hz)}, reverse=True),
                           noise=noise)
    exact = lesson_device(sigma)[1]
    refs = [exact, complex(exact.real, mirror_omega(exact.imag, F1_HZ))]
    return _estimates_figure(rows, step_hz, refs, "exact zero and its MSD mirror",
                             f"estimates at {step_hz:g} Hz, noise {noise:g}",
                             "error of the real part against the exact zero", floor=1e-8)


def _estimates_figure(rows, step_hz: float, refs, ref_label: str, title: str,
                      err_title: str, floor: float) -> Figure:
    """Lesson 4's figure: the estimates at ``step_hz`` beside the reference zeros ``refs``
    (left), and each estimator's real-part error over the sweep intervals of ``rows``, drawn
    no lower than ``floor`` 1/s (right)."""
    fig = Figure(figsize=(10, 4.0))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14, top=0.86, wspace=0.3)
    ax1, ax2 = fig.subplots(1, 2)
    markers = dict(zip(ESTIMATORS, "svD^", strict=True))
    ax1.plot([z.real for z in refs], [z.imag for z in refs], "o", mfc="none", mec="k",
             ms=12, label=ref_label)
    for r in rows:
        if r["step_hz"] == float(step_hz) and r["zero"] is not None:
            ax1.plot([r["zero"].real], [r["zero"].imag], markers.get(r["estimator"], "."),
                     label=r["estimator"])
    ax1.axvline(0, color="0.3", lw=0.6)
    ax1.set_xlabel("\u03c3 (1/s)")
    ax1.set_ylabel("\u03c9 (rad/s)")
    ax1.set_title(title, fontsize=9)
    ax1.legend(fontsize=8)
    ax1.grid(True, lw=0.3)
    for name in ESTIMATORS:
        pts = [(r["step_hz"], r["err_real"]) for r in rows
               if r["estimator"] == name and r["err_real"] is not None]
        if pts:
            x, y = zip(*pts, strict=True)
            ax2.semilogy(x, np.maximum(y, floor), markers[name] + "-", label=name)
    ax2.set_xlabel("sweep interval (Hz)")
    ax2.set_ylabel("|error of \u03c3| (1/s)")
    ax2.invert_xaxis()
    ax2.set_title(err_title, fontsize=9)
    ax2.legend(fontsize=8)
    ax2.grid(True, lw=0.3, which="both")
    return fig


# The same study on the simulated DFIG (needs the simulator)
SIM = "paper-sim"


def sim_plan_hz(step_hz: float = 0.5) -> list[float]:
    """The seed's bands (10 Hz out to +-1000 Hz, 5 Hz out to +-200 Hz) with ``step_hz`` in
    [0, 100) Hz, f1 left out (Hz)."""
    f = np.concatenate([np.arange(-1000.0, -200.0, 10.0), np.arange(-200.0, 0.0, 5.0),
                        np.arange(0.0, 100.0, step_hz), np.arange(100.0, 200.0, 5.0),
                        np.arange(200.0, 1000.5, 10.0)])
    return [float(x) for x in f if abs(x - F1_HZ) > 1e-9]


@functools.lru_cache(maxsize=8)
def sim_sweep(krp: float, step_hz: float = 0.5) -> FrequencyResponse:
    """Virtual sweep of ``paper-sim`` with the RSC current-loop gain ``krp`` (pu), ``step_hz``
    in [0, 100) Hz (cached: a slider may come back to a value)."""
    import emt

    sc = emt.load_scenario(SIM, overrides=[f"rsc.kp={float(krp)!r}"])
    return models.run_sweep(sc, sim_plan_hz(step_hz), workers=1)


def subsample(y: FrequencyResponse, step_hz: float, band_hz=(0.0, 100.0)) -> FrequencyResponse:
    """Keep the samples outside ``band_hz`` and, inside it, those on a ``step_hz`` grid:
    a coarser sweep from a finer one (its frequencies are a subset)."""
    f = y.freq_hz
    inside = (f >= band_hz[0]) & (f < band_hz[1])
    on_grid = np.abs(f / step_hz - np.round(f / step_hz)) < 1e-9
    return y.select(~inside | on_grid)


def sim_eigen_zero(krp: float, near: complex) -> complex:
    """The linearised ``paper-sim``'s rightmost oscillatory mode as an MSD zero on the branch
    nearest ``near`` (rad/s): the reference for the sweep-based estimates."""
    import emt

    sc = emt.load_scenario(SIM, overrides=[f"rsc.kp={float(krp)!r}"])
    ev = complex(emt.closed_loop_eigen(sc).critical_oscillatory().eigenvalue)
    return msd_zero_of(ev, near)


def dfig_estimator_table(krp: float = 0.1, steps: Sequence[float] = (2.0, 1.0, 0.5),
                         estimators: Sequence[str] = ESTIMATORS) -> list[dict]:
    """:func:`estimator_table` on the swept ``paper-sim`` DFIG, against its eigenvalue."""
    import emt

    y = sim_sweep(float(krp), min(0.5, min(steps)))
    grid = models.grid_impedance(emt.load_scenario(SIM, overrides=[f"rsc.kp={float(krp)!r}"]))
    rows = []
    for step in steps:
        ys = subsample(y, step)
        for name in estimators:
            cp = estimate_critical_pole(ys, grid, estimator=name)
            zero = None if cp is None else cp.zero
            ref = None if zero is None else sim_eigen_zero(krp, zero)
            rows.append({"step_hz": float(step), "estimator": name, "zero": zero,
                         "exact": ref,
                         "err_real": None if zero is None else abs(zero.real - ref.real),
                         "err_imag": None if zero is None else abs(zero.imag - ref.imag)})
    return rows


def dfig_critical_pole_view(krp: float = 0.1, step_hz: float = 1.0) -> Figure:
    """Callback: the estimators on the swept DFIG at ``krp``: the estimates at ``step_hz``
    beside the eigenvalue, and every estimator's error at 2, 1 and 0.5 Hz."""
    rows = dfig_estimator_table(krp)
    shown = [r for r in rows if r["step_hz"] == float(step_hz) and r["zero"] is not None]
    refs = sorted({complex(r["exact"]) for r in shown}, key=lambda z: (z.real, z.imag))
    return _estimates_figure(rows, step_hz, refs, "eigenvalue (linearised model)",
                             f"paper-sim, Krp = {krp:g}: estimates at {step_hz:g} Hz",
                             "error of the real part against the eigenvalue", floor=1e-6)


# --------------------------------------------------------------------------------------------
# Lesson 5: series compensation of paper-hil (needs the simulator)
# --------------------------------------------------------------------------------------------
HIL = "paper-hil"


def hil_scenario(cs_uf: float):
    """The ``paper-hil`` scenario with series capacitance ``cs_uf`` (uF, 35 kV side)."""
    import emt

    return emt.load_scenario(HIL, overrides=[f"grid.cs={float(cs_uf) * 1e-6!r}"])


def hil_grid(cs_uf: float) -> SeriesRLC:
    """The grid of ``paper-hil`` at ``cs_uf`` (uF) as the assessment sees it (SI, 0.69 kV)."""

    return models.grid_impedance(hil_scenario(cs_uf))


def hil_sweep(plan="seed", workers: int = 1) -> FrequencyResponse:
    """The virtual frequency sweep of the ``paper-hil`` DFIG (against an ideal source: the
    result does not depend on the series capacitor)."""

    return models.run_sweep(hil_scenario(1000.0), plan, workers=workers)


def msd_zero_of(eigenvalue: complex, near: complex, f1_hz: float = F1_HZ) -> complex:
    """The MSD zero ``sigma + j(w1 +- |w_d|)`` of a dq eigenvalue ``sigma +- j w_d`` on the
    branch nearest ``near`` (rad/s)."""
    pair = [dq_on_branch(eigenvalue, f1_hz, b) for b in ("f1+fd", "f1-fd")]
    return min(pair, key=lambda z: abs(z.imag - complex(near).imag))


def hil_eigenvalue(cs_uf: float) -> complex:
    """The rightmost oscillatory eigenvalue of the linearised ``paper-hil`` (dq frame, 1/s and
    rad/s): the truth the sweep-based verdict is judged against."""
    import emt

    return complex(emt.closed_loop_eigen(hil_scenario(cs_uf)).critical_oscillatory().eigenvalue)


def compensation_case(y: FrequencyResponse, cs_uf: float) -> dict:
    """Assess the swept ``paper-hil`` DFIG on the line with ``cs_uf`` (uF)."""
    a = assess(y, hil_grid(cs_uf))
    cp = a.critical_pole
    return {"cs_uf": float(cs_uf), "assessment": a, "stable": a.stable,
            "rhp_zeros": a.rhp_zeros, "resolved": a.resolved,
            "critical_pole": None if cp is None else cp.zero}


def hil_eigen_zero(cs_uf: float, eigenvalue: complex | None = None) -> complex:
    """The linearised ``paper-hil``'s rightmost oscillatory mode at ``cs_uf`` (uF) as an MSD
    zero (1/s, rad/s), on the branch every report names it by (the one whose frequency
    carries the larger share of the mode's phase current, :mod:`apsam.critical_pole.branch`), read
    from the exact model and not from the sweep."""
    sc = hil_scenario(cs_uf)
    ev = hil_eigenvalue(cs_uf) if eigenvalue is None else complex(eigenvalue)
    return dq_on_branch(ev, F1_HZ, reported_branch(sc, ev))


def compensation_table(y: FrequencyResponse, cs_list: Sequence[float]) -> list[dict]:
    """:func:`compensation_case` for each capacitance, plus the eigenvalue reference
    (``eigen_zero``, :func:`hil_eigen_zero`; ``eigen_stable``)."""
    rows = []
    for cs in cs_list:
        row = compensation_case(y, cs)
        ev = hil_eigenvalue(cs)
        row["eigen_zero"] = hil_eigen_zero(cs, ev)
        row["eigen_stable"] = ev.real < 0
        rows.append(row)
    return rows


def compensation_view(y: FrequencyResponse, cs_uf: float = 800.0) -> Figure:
    """Callback: DT curves (0-15 Hz) and IDTA of the swept DFIG at ``cs_uf`` (uF)."""
    c = compensation_case(y, cs_uf)
    a = c["assessment"]
    fig, ax2 = dt_idta_figure(a, 0.0, 15.0)
    ax2.legend(loc="best", fontsize=8)
    cp = c["critical_pole"]
    cp_txt = "none" if cp is None else f"{cp.real:+.3f} {cp.imag:+.2f}j 1/s"
    fig.suptitle(f"Cs = {cs_uf:g} uF: critical pole {cp_txt}", fontsize=10)
    return fig


def boundary(fun: Callable[[float], float], lo: float, hi: float, tol: float) -> float:
    """Bisection for the sign change of ``fun`` in ``[lo, hi]`` (e.g. uF) to ``tol``.

    Raises ValueError when ``fun(lo)`` and ``fun(hi)`` have the same sign.
    """
    f_lo, f_hi = fun(lo), fun(hi)
    if np.sign(f_lo) == np.sign(f_hi):
        raise ValueError(f"no sign change between {lo:g} and {hi:g}")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        f_mid = fun(mid)
        if np.sign(f_mid) == np.sign(f_lo):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def hil_critical_pole(y: FrequencyResponse, cs_uf: float) -> complex | None:
    """The critical pole (rad/s) of the swept DFIG on the line with ``cs_uf`` (uF), from the
    assessment's default critical-pole estimator alone (no verdict: cheaper in a loop)."""
    cp = estimate_critical_pole(y, hil_grid(cs_uf))
    return None if cp is None else cp.zero


def hil_boundary_from_eigen(lo_uf: float = 800.0, hi_uf: float = 1000.0,
                            tol_uf: float = 2.0) -> float:
    """The same boundary (uF) from the linearised model's eigenvalues (the reference)."""
    return boundary(lambda cs: hil_eigenvalue(cs).real, lo_uf, hi_uf, tol_uf)


__all__ = ["ESTIMATORS", "HIL", "SIM", "boundary", "compensation_case", "compensation_table",
           "compensation_view", "critical_pole_view", "dfig_critical_pole_view",
           "dfig_estimator_table", "estimator_table", "hil_boundary_from_eigen",
           "hil_critical_pole", "hil_eigen_zero", "hil_eigenvalue", "hil_grid",
           "hil_scenario", "hil_sweep", "msd_zero_of", "sim_eigen_zero", "sim_plan_hz", "sim_sweep",
           "subsample", "with_noise"]
