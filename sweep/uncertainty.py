"""Per-point error bars of a sweep from checks the rig runs itself (issue 30), no model.

Contract: :func:`estimate` gives ``u`` (n, 2, 2), the rms relative error of every MSD entry
in the project's ``noise_rel`` sense (``Y_meas = Y (1 + u eps)``, ``E |eps|^2 = 1``,
:mod:`apsam.noise`), so entry ``ij``'s absolute rms error is ``u_ij |Y_ij|``; and a summary
(checks run, their cost, per-check medians) for ``SweepResult.meta["uncertainty"]``.

The checks (:data:`CHECKS`; each compares the sweep with a variant of itself, so every term
is an error of *this* measurement, seen by the rig):

* ``conditioning`` (free): the two-injection voltage matrix ``U`` at each frequency carries
  the spectra's own errors (the seeded ``noise``, and a float floor) into ``Y = I U^-1``
  by first-order propagation; ``cond(U)`` is reported and warned about above
  :data:`COND_WARN`.
* ``windows`` (free: no simulated second added, the record starts earlier): the same
  record analysed over windows starting ``delta`` and ``2 delta`` earlier. What differs is
  the injection transient not yet decayed (a periodic response gives the same bins in any
  whole-period window); a decaying transient shrinks by a ratio ``r`` per ``delta``, so
  from the two differences ``d1, d2`` the error left in the main window is
  ``|d1| / (r - 1)`` (Aitken's extrapolation), ``r = |d2| / |d1|``.
* ``amplitude`` (+100 % simulated s): every run again at half amplitude. A third-order
  effect scales with the amplitude squared, so the error at amplitude ``a`` is
  ``4/3 (Y(a) - Y(a/2))``; the transient, leakage and discretisation errors are linear in
  the injection, hence the same relative size in both runs and absent from the difference.
* ``step`` (a subset of the tone groups, within :data:`STEP_BUDGET` of the simulated time,
  at least one group): those runs again at half the step. RK4's error is of order 4 in
  ``h``, so ``16/15 (Y(h) - Y(h/2))``; a group not rerun gets the measured groups' error
  scaled by ``(h f)^4`` and ``h^4`` (the forced frequency's and the device's poles' share),
  whichever is larger.

Each check gives an estimate of one error; they are independent, so ``u`` is their root-sum
of squares times :data:`SAFETY`. The calibration against exact models is
``benchmarks/sweep_error_bars.py``; ``docs/sweep.md`` ("Error bars") derives the rules.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from .errors import InputError
from .extraction import assemble
from .specs import RunSpec, SweepDesign

__all__ = ["CHECKS", "PRESETS", "CheckPlan", "estimate", "plan_checks", "resolve_checks",
           "window_transient"]

#: Every check, in the order they are reported.
CHECKS = ("conditioning", "windows", "amplitude", "step")

#: Named sets. ``default`` (= ``budget``) runs every check, its repeats within
#: :data:`BUDGETS`: the free checks alone (``cheap``: conditioning and windows, no run added)
#: miss nonlinearity, half of the error on vsc-2l-scr2 (coverage 0.49 against >= 0.95 with
#: every check; ``benchmarks/sweep_error_bars.py``); ``full`` repeats every run.
PRESETS = {"default": CHECKS, "budget": CHECKS, "cheap": ("conditioning", "windows"),
           "full": CHECKS, "none": ()}

#: Share of the main runs' simulated seconds each preset's repeats may add (None: no
#: limit, every run's half-amplitude repeat). The issue's ceiling for the default: 60 %.
BUDGETS = {"default": 0.6, "budget": 0.6}

#: The error each check measures (``meta["uncertainty"]["not_covered"]`` names those of the
#: checks not run).
ERRORS = {"conditioning": "spectral noise", "windows": "settling transient",
          "amplitude": "nonlinearity", "step": "discretisation"}

#: Warn where cond(U) exceeds this (a peer's manual test suite's limit).
COND_WARN = 100.0

#: Relative float floor of a measured spectrum (the kernel's and the FFT's rounding).
FLOOR_REL = 1e-12

#: The ``windows`` check's earlier starts, as fractions of the settling time (delta, 2 delta).
WINDOW_SHIFT = 0.25

#: Largest share of the main runs' simulated seconds the ``step`` check may add (it reruns
#: at least one pair of runs, so a plan of one or two groups may exceed it).
STEP_BUDGET = 0.25

#: Factor on the root-sum of squares. Each check estimates the size of its error, not an
#: upper bound (Aitken's extrapolation assumes one decaying mode; the step rule assumes
#: RK4's asymptotic order); 3 makes the bars cover the true error on the calibration
#: scenarios (benchmarks/sweep_error_bars.py) while their median stays within 10x of it.
SAFETY = 3.0

#: Ratio ``r`` below which the window differences are taken as not decaying: then the error
#: left is taken as the difference itself (no extrapolation).
MIN_DECAY = 1.5


def resolve_checks(checks) -> tuple[str, ...]:
    """The checks of ``checks``: a preset name (:data:`PRESETS`), None (``"none"``) or a
    sequence of names of :data:`CHECKS`, returned in :data:`CHECKS` order."""
    if checks is None:
        return ()
    if isinstance(checks, str):
        if checks in PRESETS:
            return PRESETS[checks]
        checks = [c.strip() for c in checks.split(",") if c.strip()]
    bad = [c for c in checks if c not in CHECKS]
    if bad:
        raise InputError(f"unknown check(s) {', '.join(map(str, bad))}: choose from "
                         f"{', '.join(CHECKS)} or {', '.join(PRESETS)}")
    return tuple(c for c in CHECKS if c in checks)


@dataclasses.dataclass(frozen=True)
class CheckPlan:
    """The runs of a sweep's checks.

    Attributes
    ----------
    checks : tuple of str
    design : SweepDesign
        The sweep's design, its main runs with the further windows of the ``windows``
        check (same indices, same tones, steps and windows: the same measurement).
    runs : tuple of RunSpec
        The check runs, indexed after the main runs.
    amplitude, step : dict
        Main run index -> the index of its half-amplitude / half-step repeat.
    amplitude_subset : bool
        The half-amplitude repeats cover a subset of the pairs (a budget): the other
        points' nonlinearity is inferred (:func:`_amplitude`), not unknown.
    """

    checks: tuple[str, ...]
    design: SweepDesign
    runs: tuple[RunSpec, ...] = ()
    amplitude: dict = dataclasses.field(default_factory=dict)
    step: dict = dataclasses.field(default_factory=dict)
    amplitude_subset: bool = False

    @property
    def all_runs(self) -> tuple[RunSpec, ...]:
        return self.design.runs + self.runs

    def cost(self) -> dict:
        """Simulated seconds and integration steps the checks add, absolute and relative
        to the main runs'."""
        base_s = sum(r.t_end_s for r in self.design.runs)
        base_n = sum(r.t_end_s / r.dt_s for r in self.design.runs)
        add_s = sum(r.t_end_s for r in self.runs)
        add_n = sum(r.t_end_s / r.dt_s for r in self.runs)
        return {"simulated_s": float(add_s), "relative": float(add_s / base_s),
                "steps_relative": float(add_n / base_n), "runs": len(self.runs)}


def _pairs(sd: SweepDesign) -> list[tuple[int, int]]:
    """The (a, b) run pairs of a design (the planner emits them consecutively)."""
    return sorted({(ra, rb) for _, ra, rb, _ in sd.sources})


def plan_checks(sd: SweepDesign, checks, *, budget: float | None = None) -> CheckPlan:
    """The check runs of design ``sd`` for ``checks`` (see :func:`resolve_checks`).

    ``budget`` (a share of the main runs' simulated seconds, e.g. 0.6): the repeats stay
    within it, the ``step`` check taking a quarter (:func:`_step_subset`) and the
    ``amplitude`` check the rest (:func:`_amplitude_subset`: its other points inferred);
    None: every run's half-amplitude repeat and :data:`STEP_BUDGET`.
    """
    checks = resolve_checks(checks)
    runs = list(sd.runs)
    if "windows" in checks:
        for k, r in enumerate(runs):
            shift = math.floor(WINDOW_SHIFT * r.settle_s / r.sample_s + 1e-9)
            if shift >= 1:
                runs[k] = dataclasses.replace(r, windows=(shift, 2 * shift))
    design = dataclasses.replace(sd, runs=tuple(runs))
    extra: list[RunSpec] = []
    amp: dict[int, int] = {}
    step: dict[int, int] = {}
    nxt = len(runs)
    total = sum(r.t_end_s for r in sd.runs)
    step_pairs = []
    if "step" in checks:
        step_pairs = _step_subset(sd, STEP_BUDGET if budget is None
                                  else min(STEP_BUDGET, 0.25 * budget))
    if "amplitude" in checks:
        if budget is None:
            amp_runs = list(sd.runs)
        else:
            left = budget * total - sum(sd.runs[k].t_end_s for p in step_pairs for k in p)
            amp_runs = [sd.runs[k] for p in _amplitude_subset(sd, left) for k in p]
        for r in amp_runs:
            amp[r.index] = nxt + len(extra)
            extra.append(dataclasses.replace(
                r, index=amp[r.index], amplitudes_pu=tuple(0.5 * a for a in r.amplitudes_pu)))
    for ra, rb in step_pairs:
        for r in (sd.runs[ra], sd.runs[rb]):
            step[r.index] = nxt + len(extra)
            # half the step, twice the decimation: the same recorded sample grid
            extra.append(dataclasses.replace(r, index=step[r.index], dt_s=0.5 * r.dt_s,
                                             decimate=2 * r.decimate))
    return CheckPlan(checks, design, tuple(extra), amp, step,
                     amplitude_subset=budget is not None)


def _power(sd: SweepDesign, pair) -> float:
    """Injected power of a pair's runs, ``sum a^2`` (pu^2): the third-order error of a
    run's tones grows with it (the compression of every tone by all the others)."""
    return max(sum(a * a for a in sd.runs[k].amplitudes_pu) for k in pair)


def _amplitude_subset(sd: SweepDesign, budget_s: float) -> list[tuple[int, int]]:
    """Run pairs the budgeted ``amplitude`` check repeats: first the pair with the most
    tones (its points sample the nonlinearity over the widest band), then the others in
    decreasing injected power (the most nonlinear first) while within ``budget_s``."""
    pairs = _pairs(sd)
    if not pairs:
        return []

    def cost(p):
        return sum(sd.runs[k].t_end_s for k in p)

    order = [max(pairs, key=lambda p: len(sd.runs[p[0]].tone_k))]
    order += sorted(pairs, key=lambda p: -_power(sd, p))
    chosen: list[tuple[int, int]] = []
    spent = 0.0
    for p in order:
        if p in chosen or (chosen and spent + cost(p) > budget_s):
            continue
        chosen.append(p)
        spent += cost(p)
    return chosen


def _step_subset(sd: SweepDesign, share: float = STEP_BUDGET) -> list[tuple[int, int]]:
    """Run pairs the ``step`` check repeats: first the pair with the largest ``h f_top``
    (the forced response's worst resolution), then the one with the largest ``h`` (the
    device's poles'), then the cheapest others while within ``share`` of the simulated
    seconds (at least one pair)."""
    pairs = _pairs(sd)
    if not pairs:
        return []
    budget = share * sum(r.t_end_s for r in sd.runs)

    def cost(p):
        return sum(sd.runs[k].t_end_s for k in p)

    def hf(p):
        r = sd.runs[p[0]]
        return r.dt_s * _f_top(r)

    order = [max(pairs, key=hf), max(pairs, key=lambda p: sd.runs[p[0]].dt_s)]
    order += sorted(pairs, key=cost)
    chosen: list[tuple[int, int]] = []
    spent = 0.0
    for p in order:
        if p in chosen:
            continue
        if chosen and spent + cost(p) > budget:
            continue
        chosen.append(p)
        spent += cost(p)
    return chosen


def _f_top(r: RunSpec) -> float:
    return float(max(abs(k) for k in r.bin_k) * r.grid_hz)


def _spectra(rec: dict, key: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    src = rec if key is None else rec[key]
    v = np.array(src["v"], dtype=float)
    i = np.array(src["i"], dtype=float)
    return v[:, 0] + 1j * v[:, 1], i[:, 0] + 1j * i[:, 1]


def _matrix(sd: SweepDesign, spectra: dict) -> tuple[np.ndarray, np.ndarray]:
    """``(ok, Y)`` of ``spectra`` (run index -> (V, I)), warnings of the assembly muted (the
    main assembly has given them)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok, mat, _ = assemble(sd, spectra)
    return ok, mat


def _rel(d: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``|d| / |y|`` per entry, 0 where both are 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.abs(d) / np.abs(y)
    return np.where(np.isfinite(out), out, 0.0)


def _voltage_matrices(sd: SweepDesign, spectra: dict):
    """Per plan frequency: ``U`` (2x2, columns the runs), each column run's kept-bin RMS
    of V and I (the noise model's signal levels), and whether the point is mirrored."""
    f1k = sd.plan.grid[2]
    n = len(sd.plan)
    um = np.full((n, 2, 2), np.nan + 0j)
    s_v = np.zeros((n, 2))
    s_i = np.zeros((n, 2))
    for k, (rep, ra, rb, _) in enumerate(sd.sources):
        if ra not in spectra or rb not in spectra:
            continue
        for col, r in enumerate((ra, rb)):
            where = {b: m for m, b in enumerate(sd.runs[r].bin_k)}
            v, c = spectra[r]
            um[k, 0, col] = v[where[rep]]
            um[k, 1, col] = np.conj(v[where[2 * f1k - rep]])
            s_v[k, col] = np.sqrt(np.mean(np.abs(v) ** 2))
            s_i[k, col] = np.sqrt(np.mean(np.abs(c) ** 2))
    mirrored = np.array([s[3] for s in sd.sources], dtype=bool)
    return um, s_v, s_i, mirrored


def _conditioning(sd: SweepDesign, spectra: dict, y: np.ndarray, noise: float):
    """``(u, cond)``: the spectra's errors (rms ``noise`` of each run's kept-bin level,
    plus :data:`FLOOR_REL`) through ``Y = I U^-1`` to first order, and ``cond(U)``.

    ``dY = (dI - Y dU) U^-1`` with independent entries of ``dI`` (variance ``s_I^2 e^2``
    in the column of run k) and ``dU`` (``s_V^2 e^2``):
    ``E|dY_ij|^2 = sum_k |U^-1_kj|^2 e^2 (s_I,k^2 + s_V,k^2 sum_l |Y_il|^2)``.
    """
    um, s_v, s_i, mirrored = _voltage_matrices(sd, spectra)
    n = len(sd.plan)
    u = np.zeros((n, 2, 2))
    cond = np.full(n, np.nan)
    good = np.isfinite(um).all(axis=(1, 2))
    if not good.any():
        return u, cond
    e2 = float(noise) ** 2 + FLOOR_REL ** 2
    ug = um[good]
    inv = np.linalg.inv(ug)
    cond[good] = np.linalg.cond(ug)
    yg = y[good].copy()
    # the propagation is done in the measured frame (before the mirror of assemble)
    mg = mirrored[good]
    yg[mg] = np.conj(yg[mg][:, ::-1, ::-1])
    ysq = np.sum(np.abs(yg) ** 2, axis=2)  # (m, rows i): sum_l |Y_il|^2
    var = np.zeros(yg.shape)
    for kcol in range(2):
        w = np.abs(inv[:, kcol, :]) ** 2
        var += e2 * w[:, None, :] * (s_i[good, kcol, None, None] ** 2
                                     + s_v[good, kcol, None, None] ** 2 * ysq[:, :, None])
    ug_rel = _rel(np.sqrt(var), yg)
    ug_rel[mg] = ug_rel[mg][:, ::-1, ::-1]
    u[good] = ug_rel
    return u, cond


def _windows(sd: SweepDesign, records: dict, y: np.ndarray) -> np.ndarray:
    """The ``windows`` check's estimate of the transient left in the main window."""
    return window_transient(sd, records, y)[0]


def window_transient(sd: SweepDesign, records: dict,
                     y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The ``windows`` check per entry: ``(err, r)``, the relative transient left in the main
    window (n, 2, 2) and its growth ratio per window shift going earlier (``r > 1``: a
    decaying transient; NaN where it cannot be told). :mod:`sweep.settling` reads ``r``."""
    sp1, sp2 = {}, {}
    for k, rec in records.items():
        w = rec.get("windows")
        if k < len(sd.runs) and w and len(w) == 2:
            sp1[k] = _spectra(w[0])
            sp2[k] = _spectra(w[1])
    _, y1 = _matrix(sd, sp1)
    _, y2 = _matrix(sd, sp2)
    d1 = np.abs(y1 - y)
    d2 = np.abs(y2 - y1)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = d2 / d1
    err = np.where(np.isfinite(r) & (r > MIN_DECAY), d1 / (r - 1.0), d1)
    return np.nan_to_num(_rel(err, y)), r


def _amplitude(sd: SweepDesign, records: dict, plan: CheckPlan, y: np.ndarray):
    sp = {k: _spectra(records[j]) for k, j in plan.amplitude.items() if j in records}
    got, yh = _matrix(sd, sp)
    u = 4.0 / 3.0 * _rel(yh - y, y)
    # a repeat that failed leaves the point's nonlinearity unknown: NaN, not 0
    u[~got] = np.nan
    if plan.amplitude_subset:
        planned = np.array([s[1] in plan.amplitude for s in sd.sources], dtype=bool)
        _infer_nonlinearity(sd, u, got, ~planned)
    return u


def _infer_nonlinearity(sd: SweepDesign, u: np.ndarray, got: np.ndarray,
                        todo: np.ndarray) -> None:
    """Fill ``u`` at the points ``todo`` (not repeated at half amplitude) from the measured
    ones, in place: the third-order error of a point scales with its run's injected power
    ``P = sum a^2`` (:func:`_power`) times a device factor ``c(f)`` smooth in the offset
    ``|f - f1|``; ``c`` of each entry is taken as the larger of the nearest measured
    points' below and above the offset (in the measured frame: entries of mirrored points
    swapped)."""
    if not todo.any() or not got.any():
        return
    f1k = sd.plan.grid[2]
    mir = np.array([s[3] for s in sd.sources], dtype=bool)
    off = np.array([abs(s[0] - f1k) for s in sd.sources], dtype=float)
    power = np.array([_power(sd, (s[1], s[2])) for s in sd.sources])
    frame = u.copy()
    frame[mir] = frame[mir][:, ::-1, ::-1]
    meas = np.flatnonzero(got)
    order = meas[np.argsort(off[meas])]
    c = np.nan_to_num(frame[order]) / power[order, None, None]
    offs = off[order]
    for k in np.flatnonzero(todo):
        j = int(np.searchsorted(offs, off[k]))
        near = [i for i in (j - 1, j) if 0 <= i < len(offs)]
        est = power[k] * np.max(c[near], axis=0)
        u[k] = est[::-1, ::-1] if mir[k] else est


def _step(sd: SweepDesign, records: dict, plan: CheckPlan, y: np.ndarray) -> np.ndarray:
    sp = {k: _spectra(records[j]) for k, j in plan.step.items() if j in records}
    ok, yh = _matrix(sd, sp)
    n = len(sd.plan)
    u = np.zeros((n, 2, 2))
    if not ok.any():
        return u
    u[ok] = 16.0 / 15.0 * _rel(yh[ok] - y[ok], y[ok])
    # the groups not rerun: the measured groups' largest error, scaled by RK4's order
    # (h f_top)^4 and h^4, whichever is larger (the forced response's or the poles' share)
    meas = {}
    for k in np.flatnonzero(ok):
        ra = sd.sources[k][1]
        meas.setdefault(ra, []).append(k)
    for k in np.flatnonzero(~ok):
        r = sd.runs[sd.sources[k][1]]
        best = np.zeros((2, 2))
        for ra, ks in meas.items():
            m = sd.runs[ra]
            q = np.nan_to_num(u[ks]).max(axis=0)
            scale = max((r.dt_s * _f_top(r) / (m.dt_s * _f_top(m))) ** 4,
                        (r.dt_s / m.dt_s) ** 4)
            best = np.maximum(best, q * scale)
        u[k] = best
    return u


def estimate(plan: CheckPlan, records: dict, y: np.ndarray, ok: np.ndarray, *,
             noise: float = 0.0) -> tuple[np.ndarray | None, dict]:
    """The per-point uncertainty of a sweep and its summary.

    Parameters
    ----------
    plan : CheckPlan
    records : dict
        Run index -> finished run record (main and check runs).
    y : ndarray (n, 2, 2)
        The sweep's matrix from the main runs' spectra *without* the seeded noise (every
        check differences noiseless spectra; the noise enters through ``conditioning``).
    ok : ndarray of bool (n,)
        The plan frequencies measured.
    noise : float
        The seeded relative noise on the spectra.

    Returns
    -------
    u : ndarray (n_ok, 2, 2) or None
        ``SAFETY * sqrt(sum of the checks' squares)`` at the measured frequencies; None when
        no check ran.
    summary : dict
        ``{"checks", "cost", "median", "combined_median", "safety", ...}`` (JSON-ready).
    """
    sd = plan.design
    main = {k: _spectra(r) for k, r in records.items() if k < len(sd.runs)}
    parts: dict[str, np.ndarray] = {}
    extra: dict = {}
    if "conditioning" in plan.checks:
        parts["conditioning"], cond = _conditioning(sd, main, y, noise)
        c = cond[ok]
        hi = [str(sd.plan.freqs[k]) for k in np.flatnonzero(ok & (cond > COND_WARN))]
        extra["cond"] = {"median": _med(c), "max": float(np.nanmax(c)) if c.size else None,
                         "above": hi[:20], "n_above": len(hi), "limit": COND_WARN}
        if hi:
            warnings.warn(f"{len(hi)} frequencies have a two-injection voltage matrix "
                          f"cond > {COND_WARN:g} (first {hi[0]} Hz)", stacklevel=3)
    if "windows" in plan.checks:
        parts["windows"] = _windows(sd, records, y)
    if "amplitude" in plan.checks:
        parts["amplitude"] = _amplitude(sd, records, plan, y)
    if "step" in plan.checks:
        parts["step"] = _step(sd, records, plan, y)
    summary = {"checks": list(plan.checks), "cost": plan.cost(), "safety": SAFETY,
               # what the bars leave out: a reader must not take them for the whole error
               "not_covered": [ERRORS[c] for c in CHECKS if c not in plan.checks],
               "definition": "rms relative error of each MSD entry (noise_rel: Y_meas = "
                             "Y (1 + u eps), E|eps|^2 = 1)",
               "median": {k: _med(v[ok]) for k, v in parts.items()}, **extra}
    if not parts:
        summary["combined_median"] = None
        return None, summary
    u = SAFETY * np.sqrt(sum(v ** 2 for v in parts.values()))[ok]
    summary["combined_median"] = _med(u)
    summary["combined_p90"] = float(np.quantile(u, 0.9)) if u.size else None
    return u, summary


def _med(x: np.ndarray) -> float | None:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else None
