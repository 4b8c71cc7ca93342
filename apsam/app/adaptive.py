"""Adaptive sweep: measure coarsely, refine only where the APSAM criterion needs it.

:func:`adaptive_sweep` measures a coarse uniform plan, assesses it with
:func:`apsam.assess.assess`, and round after round adds points at half the local spacing
(:func:`refinement_points`) in every interval the assessment marks not resolved and around
the critical zero and its MSD mirror, until the verdict is resolved and the critical-zero
estimate moved by less than ``tol_sigma`` (1/s) and ``tol_omega`` (rad/s) between two
rounds. Every measured point is reused, and a frequency whose mirror ``2 f1 - f`` was
measured is filled by the mirror relation without a run. When ``max_points``, ``max_rounds``
or the finest step stops the refinement with the criteria not met, the result says so
(``meta["adaptive"]["converged"] = False`` and a reason) and a warning is issued:
convergence is never claimed then.

Why adaptive, the refinement rules and the measured choice of the neighbourhood:
``docs/sweep.md``.
"""

from __future__ import annotations

import itertools
import math
import time
import warnings
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

import numpy as np

from apsam.app import models
from apsam.app.branches import mirror_omega
from apsam.app.models import run_sweep
from apsam.errors import InputError
from apsam.msd import mirror_freq, mirror_matrix
from apsam.response import FrequencyResponse
from sweep.plan import make_plan, to_fraction, uniform_plan
from sweep.rig import Rig, as_rig

#: Default spacing of the initial plan, Hz: coarse enough to be cheap over (-1000, 1000) Hz
#: (251 points), fine enough that the D trajectory's large loops are sampled.
DEFAULT_DF0_HZ = "8"
#: Default finest spacing, Hz: half the seed's finest interval (its table Table_f_jiange),
#: because with a series C the GNC cross-check needed 0.25 Hz next to the axis poles on
#: paper-hil (the reason: ``docs/sweep.md``, the adaptive sweep); elsewhere the refinement
#: stops earlier.
DEFAULT_DF_MIN_HZ = "0.25"
#: Half-width of the refined neighbourhood of the critical zero, in units of the current
#: local spacing there. The estimator's local model uses the samples near the zero; with a
#: spacing that changes inside its reach the estimate jittered: measured on paper-hil at
#: 800 uF with tolerances 0.001 1/s, 0.01 rad/s, 3 spacings left it moving by up to
#: 0.004 1/s between rounds at the finest step (not converged), 6 converged 0.0006 1/s
#: from the eigenvalue (324 points), 10 gave 0.0004 1/s (364 points).
NEIGHBOURHOOD_SPACINGS = 6
#: Default tolerances between rounds: the accuracy asked of a sweep in the sweep issue.
DEFAULT_TOL_SIGMA = 0.01
DEFAULT_TOL_OMEGA = 0.2


def _on_grid(lo: Fraction, hi: Fraction, step: Fraction) -> list[Fraction]:
    """Multiples of ``step`` (Hz) in ``[lo, hi]``."""
    k0 = math.ceil(lo / step)
    k1 = math.floor(hi / step)
    return [k * step for k in range(k0, k1 + 1)]


def _local_spacing(measured: Sequence[Fraction], f: Fraction) -> Fraction:
    """Largest gap (Hz) of the measured points on either side of ``f``."""
    import bisect

    i = bisect.bisect_left(measured, f)
    gaps = []
    if 0 < i < len(measured):
        gaps.append(measured[i] - measured[i - 1])
    if i + 1 < len(measured):
        gaps.append(measured[i + 1] - measured[i])
    if 0 < i - 1 < len(measured):
        gaps.append(measured[i - 1] - measured[i - 2])
    return max(gaps) if gaps else Fraction(1)


def refinement_points(measured: Sequence[Fraction], intervals, centres_hz, *,
                      df_min: Fraction, fmin: Fraction, fmax: Fraction,
                      f1: Fraction) -> list[Fraction]:
    """The next round's new frequencies (Hz, exact), sorted by priority.

    Parameters
    ----------
    measured : sequence of Fraction
        Frequencies measured so far (Hz), sorted.
    intervals : sequence of (float, float)
        Unresolved intervals ``(fmin_hz, fmax_hz)`` to refine.
    centres_hz : sequence of float
        Frequencies (Hz) whose neighbourhood to refine (critical zero and its mirror).
    df_min : Fraction
        Finest spacing, Hz.
    fmin, fmax : Fraction
        Range of the sweep, Hz.
    f1 : Fraction
        Fundamental, Hz (never measured).

    Returns
    -------
    list of Fraction
        New frequencies, those nearest a centre first (they go first when ``max_points``
        cuts a round short), then those of the unresolved intervals.
    """
    have = set(measured)
    new: dict[Fraction, float] = {}

    def add(points, priority):
        for p in points:
            if fmin <= p <= fmax and p != f1 and p not in have:
                new[p] = min(new.get(p, math.inf), priority)

    for c in centres_hz:
        if not np.isfinite(c):
            continue
        fc = Fraction(round(c / float(df_min))) * df_min
        h = _local_spacing(measured, fc)
        step = max(h / 2, df_min)
        half = NEIGHBOURHOOD_SPACINGS * h
        for p in _on_grid(fc - half, fc + half, step):
            add([p], abs(float(p) - c))
    for lo, hi in intervals:
        a, b = to_fraction(repr(float(lo))), to_fraction(repr(float(hi)))
        inside = [m for m in measured if a <= m <= b]
        gaps = [y - x for x, y in itertools.pairwise(inside)] or [b - a]
        step = max(max(gaps) / 2, df_min)
        add(_on_grid(a, b, step), 1e9)
    return sorted(new, key=lambda p: (new[p], p))


def _estimate(a) -> tuple[float, float] | None:
    cp = a.critical_pole
    return None if cp is None else (float(cp.real), float(cp.imag))


def _moved(prev, cur, f1_hz: float) -> tuple[float, float]:
    """|d sigma| (1/s) and |d omega| (rad/s) between two estimates; omega is compared with
    the mirror ``2 w1 - omega`` too (the two zeros of an MSD pair are the same mode)."""
    if prev is None or cur is None:
        return math.inf, math.inf
    dw = min(abs(cur[1] - prev[1]), abs(cur[1] - mirror_omega(prev[1], f1_hz)))
    return abs(cur[0] - prev[0]), dw


def _merge(freqs: list[Fraction], mats: dict[Fraction, np.ndarray], f1_hz: float,
           meta: dict, uncs: dict[Fraction, np.ndarray | None] | None = None
           ) -> FrequencyResponse:
    """The points measured so far as one response; their per-point uncertainties with them
    when every point has one (a round swept without checks has none)."""
    fs = sorted(freqs)
    u = None
    if uncs is not None and all(uncs.get(f) is not None for f in fs):
        u = np.stack([uncs[f] for f in fs])
    return FrequencyResponse(np.array([float(f) for f in fs]),
                             np.stack([mats[f] for f in fs]), f1_hz=f1_hz, kind="admittance",
                             meta=meta, uncertainty=u)


def default_grid(rig: Rig):
    """The grid the device sees: the scenario's network (``emt.grid_branch``, through the
    seam) when the rig runs a scenario. Only the grid's impedance is read, never the device's
    linearisation."""
    import emt

    if isinstance(rig.device, emt.Scenario):
        try:
            return models.grid_impedance(rig.device)
        except emt.InputError as exc:  # a device without a network (the toy)
            raise InputError(f"adaptive sweep: give the grid (grid=SeriesRLC(...)): {exc}"
                             ) from None
    raise InputError("adaptive sweep: give the grid (grid=SeriesRLC(...)) for a rig that "
                     "runs no scenario")


def adaptive_sweep(scenario_or_runner, *, tol_sigma: float = DEFAULT_TOL_SIGMA,
                   tol_omega: float = DEFAULT_TOL_OMEGA, max_points: int | None = None,
                   grid=None, fmin_hz="-1000", fmax_hz="1000", df0_hz=DEFAULT_DF0_HZ,
                   df_min_hz=DEFAULT_DF_MIN_HZ, max_rounds: int = 12, form: str = "admittance",
                   overrides: Sequence[str] = (), checkpoint_prefix=None, resume: bool = False,
                   quiet: bool = True, seed: int = 0, **sweep_kw) -> FrequencyResponse:
    """An adaptive virtual frequency sweep (``docs/sweep.md``).

    Parameters
    ----------
    scenario_or_runner : Rig, ToyDevice, emt Scenario, or scenario name / TOML path
        The device under test (:func:`sweep.rig.as_rig`).
    tol_sigma : float
        Largest change of the critical zero's real part between rounds, 1/s.
    tol_omega : float
        Largest change of its imaginary part between rounds, rad/s.
    max_points : int, optional
        Most frequency points in the result (measured or mirrored); None: no limit.
    grid : SeriesRLC or MeasuredGrid, optional
        Grid of the assessment (default: the scenario's, :func:`default_grid`).
    fmin_hz, fmax_hz : str or number
        Range, Hz (exact decimals).
    df0_hz, df_min_hz : str or number
        Initial and finest spacing, Hz. Refinement halves the local spacing each round, so
        ``df0 / df_min`` should be a power of 2.
    max_rounds : int
        Most refinement rounds (a safety stop; reported like ``max_points``).
    form : {"admittance", "impedance"}
        Determinant form of the assessment.
    overrides : sequence of str
        Scenario overrides ``group.field=value``.
    checkpoint_prefix : path-like, optional
        Round ``r`` keeps its runs in ``PREFIX.r{r}.partial.jsonl``; with ``resume`` the
        rounds found there are not recomputed (a round's plan depends only on earlier rounds'
        data, so a resumed sweep retraces the same rounds).
    resume : bool
    quiet : bool
        No progress bars.
    seed : int
        Seed of the measurement noise (round ``r`` uses ``seed + r``).
    **sweep_kw
        Passed to :func:`sweep.core.run_sweep` (amplitude, settle_s, workers, executor,
        scheduler, noise, mirror, multitone, ...).

    Returns
    -------
    FrequencyResponse
        Every point measured (and mirrored), sorted; ``meta["adaptive"]`` holds the settings,
        ``history`` (per round: ``round``, ``finest_df_hz``, ``points_added``, ``measured``,
        ``mirrored``, ``runs``, ``n_points``, estimate ``sigma``/``omega``/``freq_hz``,
        ``stable``, ``resolved``, ``unresolved``, ``wall_s``), ``converged`` and ``reason``.
    """
    rig = as_rig(scenario_or_runner, overrides)
    if grid is None:
        grid = default_grid(rig)
    _check_settings(tol_sigma, tol_omega, max_points)
    f1, df_min, base = _initial_plan(rig, fmin_hz, fmax_hz, df0_hz, df_min_hz, max_points)
    st = _Rounds(rig, f1, dict(checkpoint_prefix=checkpoint_prefix, resume=resume,
                               quiet=quiet, seed=seed, **sweep_kw))
    converged, reason = st.run(grid, form, list(base.freqs), tol=(tol_sigma, tol_omega),
                               df_min=df_min, band=(base.freqs[0], base.freqs[-1]),
                               max_rounds=max_rounds, max_points=max_points)
    final = _merge(sorted(st.mats), st.mats, rig.f1_hz, {}, st.uncs)
    if not converged:
        warnings.warn(f"adaptive sweep not converged: {reason}", stacklevel=2)
    lo, hi = base.freqs[0], base.freqs[-1]
    settings = {
        "tol_sigma": float(tol_sigma), "tol_omega": float(tol_omega),
        "max_points": max_points, "max_rounds": max_rounds, "df0_hz": str(Fraction(df0_hz)),
        "df_min_hz": str(df_min), "form": form,
        "grid": grid.describe() if hasattr(grid, "describe") else type(grid).__name__,
        "converged": converged, "reason": reason}
    plan = {"name": f"adaptive df0={df0_hz} df_min={df_min} fmin={lo} fmax={hi}",
            "n": len(final), "f1_hz": str(f1), "resolution_hz": str(df_min),
            "excluded": list(base.to_meta()["excluded"])}
    return final.replace(meta=st.meta(plan, settings, len(final)))


def _check_settings(tol_sigma: float, tol_omega: float, max_points: int | None) -> None:
    if not (tol_sigma > 0 and tol_omega > 0):
        raise InputError(f"--tol-sigma and --tol-omega must be > 0, got {tol_sigma}, "
                         f"{tol_omega}")
    if max_points is not None and max_points < 16:
        raise InputError(f"--max-points must be at least 16 (an assessment needs them), got "
                         f"{max_points}")


def _initial_plan(rig: Rig, fmin_hz, fmax_hz, df0_hz, df_min_hz, max_points: int | None):
    """``(f1, df_min, plan)``: the fundamental and the finest step (Hz, exact) and the
    initial uniform plan; InputError for a bad step or a plan above ``max_points``."""
    f1 = to_fraction(repr(float(rig.f1_hz)))
    df_min = to_fraction(df_min_hz, "df_min")
    base = uniform_plan(df0_hz, fmin_hz, fmax_hz, f1)
    lo, hi = base.freqs[0], base.freqs[-1]
    if df_min <= 0:
        raise InputError(f"df_min must be positive, got {df_min}")
    if max_points is not None and len(base.freqs) > max_points:
        raise InputError(f"--max-points {max_points} is below the {len(base.freqs)} points "
                         f"of the initial plan (df0 = {df0_hz} Hz over [{lo}, {hi}] Hz)")
    return f1, df_min, base


class _Rounds:
    """What the rounds of one adaptive sweep have measured: every point's matrix (exact
    frequency -> 2x2), the history, the first sweep's meta, the runs and failures."""

    def __init__(self, rig: Rig, f1: Fraction, sweep_kw: dict):
        self.rig, self.f1 = rig, f1
        self.checkpoint_prefix = sweep_kw.pop("checkpoint_prefix")
        self.sweep_kw = sweep_kw
        self.mats: dict[Fraction, np.ndarray] = {}
        self.uncs: dict[Fraction, np.ndarray | None] = {}
        self.history: list[dict] = []
        self.first_meta: dict = {}
        self.total_runs = 0
        self.failed: list[dict] = []

    def measure(self, rnd: int, new: list[Fraction]):
        """Round ``rnd``: fill by the mirror relation what is known already (``Y(2 f1 - f) =
        P conj(Y(f)) P``, :func:`apsam.msd.mirror_matrix`), measure the rest. Returns
        ``(mirrored, measured, runs)`` of the round."""
        f1 = self.f1
        mirrored = [f for f in new if (2 * f1 - f) in self.mats]
        for f in mirrored:
            self.mats[f] = mirror_matrix(self.mats[2 * f1 - f])
            # the mirror swaps the entries (apsam.msd.mirror_matrix): so do their errors
            src = self.uncs.get(2 * f1 - f)
            self.uncs[f] = None if src is None else src[::-1, ::-1].copy()
        to_measure = [f for f in new if f not in self.mats]
        n_runs = 0
        if to_measure:
            kw = dict(self.sweep_kw)
            seed = kw.pop("seed")
            ck = (None if self.checkpoint_prefix is None
                  else Path(f"{self.checkpoint_prefix}.r{rnd}.partial.jsonl"))
            y = run_sweep(self.rig, make_plan(to_measure, f1, f"adaptive round {rnd}"),
                          checkpoint=ck, seed=seed + rnd, **kw)
            if not self.first_meta:
                self.first_meta = dict(y.meta)
            # the runs made: the plan's and the error-bar checks' repeats
            n_runs = int(y.meta["runs"]["n_runs"]) + int(
                (y.meta.get("uncertainty") or {}).get("cost", {}).get("runs", 0))
            self.failed.extend(y.meta.get("failed", []))
            us = y.uncertainty if y.uncertainty is not None else [None] * len(y)
            for fr, m, u in zip(y.freq_hz, y.matrix, us, strict=True):
                self.mats[to_fraction(repr(float(fr)))] = m
                self.uncs[to_fraction(repr(float(fr)))] = u
        self.total_runs += n_runs
        return mirrored, to_measure, n_runs

    def run(self, grid, form: str, new: list[Fraction], *, tol: tuple[float, float],
            df_min: Fraction, band: tuple[Fraction, Fraction], max_rounds: int,
            max_points: int | None) -> tuple[bool, str]:
        """Measure and assess round after round from the frequencies ``new``, refining
        until converged (``tol`` = sigma 1/s, omega rad/s) or stopped; ``(converged,
        reason)``."""
        from apsam.assess import assess

        prev = None
        for rnd in range(max_rounds + 1):
            t0 = time.perf_counter()
            mirrored, to_measure, n_runs = self.measure(rnd, new)
            measured = sorted(self.mats)
            a = assess(_merge(measured, self.mats, self.rig.f1_hz, {}, self.uncs), grid,
                       form=form)
            cur = _estimate(a)
            ds, dw = _moved(prev, cur, self.rig.f1_hz)
            self.history.append(_round_record(rnd, measured, len(new), len(mirrored),
                                              len(to_measure), n_runs, a, ds, dw, t0))
            if a.resolved and ds < tol[0] and dw < tol[1]:
                return True, (f"resolved and the critical-zero estimate moved by "
                              f"{ds:.3g} 1/s, {dw:.3g} rad/s (< {tol[0]}, {tol[1]})")
            prev = cur
            new = refinement_points(measured, [(u.fmin_hz, u.fmax_hz) for u in a.unresolved],
                                    _centres(a, grid, self.f1), df_min=df_min, fmin=band[0],
                                    fmax=band[1], f1=self.f1)
            reason, new = _next_round(new, a, ds, dw, rnd == max_rounds, max_rounds,
                                      max_points, len(measured))
            if reason:
                return False, reason
        return False, ""  # pragma: no cover - the last round always stops with a reason

    def meta(self, plan: dict, settings: dict, n_points: int) -> dict:
        """The result's meta: the first sweep's, with the plan, the runs, the failures and
        ``adaptive`` (the settings, the history and the counts)."""
        h = self.history
        meta = dict(self.first_meta)
        meta["plan"] = plan
        meta["runs"] = {"n_runs": self.total_runs, "per_round": [r["runs"] for r in h]}
        meta["failed"] = self.failed
        meta["adaptive"] = {**settings, "history": h, "n_points": n_points,
                            "n_measured": sum(r["measured"] for r in h),
                            "n_mirrored": sum(r["mirrored"] for r in h)}
        return meta


def _round_record(rnd: int, measured, n_added: int, n_mirrored: int, n_measured: int,
                  n_runs: int, a, ds: float, dw: float, t0: float) -> dict:
    """One entry of ``meta["adaptive"]["history"]`` (see :func:`adaptive_sweep`)."""
    cp = a.critical_pole
    return {
        "round": rnd,
        "finest_df_hz": str(min(y - x for x, y in itertools.pairwise(measured))),
        "points_added": n_added, "measured": n_measured, "mirrored": n_mirrored,
        "runs": n_runs, "n_points": len(measured),
        "sigma": None if cp is None else float(cp.real),
        "omega": None if cp is None else float(cp.imag),
        "freq_hz": None if cp is None else float(cp.imag / (2 * math.pi)),
        "d_sigma": None if not np.isfinite(ds) else ds,
        "d_omega": None if not np.isfinite(dw) else dw,
        "stable": bool(a.stable), "rhp_zeros": int(a.rhp_zeros),
        "resolved": bool(a.resolved),
        "unresolved": [[u.fmin_hz, u.fmax_hz] for u in a.unresolved],
        "wall_s": time.perf_counter() - t0,
    }


def _centres(a, grid, f1: Fraction) -> list[float]:
    """Frequencies (Hz) whose neighbourhood the next round refines: the critical zero and
    its MSD partner (:func:`apsam.msd.mirror_freq`) and, when the verdict is not resolved for
    a reason with no interval attached, the grid's axis poles."""
    cp = a.critical_pole
    centres = []
    if cp is not None:
        fc = cp.imag / (2 * math.pi)
        centres = [fc, float(mirror_freq(fc, float(f1)))]
    if not a.resolved and not a.unresolved:
        # not resolved for a reason with no interval attached (the GNC cross-check
        # disagrees with the trajectory, a sign mismatch of the critical pole): with a
        # series C the eigenloci run to infinity at the axis poles and need the densest
        # sampling there (measured on paper-hil: 0.25 Hz within 10 Hz of 0 and 100 Hz
        # made the GNC agree, 0.5 Hz over (-100, 200) Hz did not)
        pole_fn = getattr(grid, "axis_poles_hz", None)
        centres += [float(p) for p in (pole_fn(float(f1)) if pole_fn else ())]
    return centres


def _next_round(new: list[Fraction], a, ds: float, dw: float, last: bool, max_rounds: int,
                max_points: int | None, n_measured: int) -> tuple[str, list[Fraction]]:
    """``(reason to stop, "" to go on; the next round's frequencies, cut to max_points)``."""
    cp = a.critical_pole
    if not new:
        if cp is None:
            return ("no critical-zero estimate (the estimator found no zero near the "
                    "axis to refine around); verdict "
                    + ("resolved" if a.resolved else "not resolved")), new
        return ("the finest step was reached where refinement is asked for, but "
                + ("the verdict is not resolved" if not a.resolved else
                   f"the estimate still moved by {ds:.3g} 1/s, {dw:.3g} rad/s")), new
    if last:
        return f"max_rounds = {max_rounds} reached", new
    if max_points is not None:
        room = max_points - n_measured
        if room <= 0:
            return f"max_points = {max_points} reached", new
        new = new[:room]
    return "", new
