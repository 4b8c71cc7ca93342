"""The critical pole's locus in p (:func:`apsam.margin.compute.margin`): count and critical zero at
one value of the parameter, and the adaptive choice of the values evaluated.

At each p: the RHP-zero count from the winding of D (:func:`winding_count`, or the full
assessment), and the critical zero, the rightmost of the ``"yfit"`` search's roots
(:func:`global_roots`) and of the continuation from the roots at nearby p
(:func:`continued_roots`). The values of p: an even (or geometric) grid, then bisection where
:func:`_needs_refinement` asks for it (:func:`_evaluate_range`).
"""

from __future__ import annotations

import dataclasses
import itertools
import warnings as _warnings
from collections.abc import Sequence

import numpy as np

from ..critical_pole.local_fit import FitSpec, GridData
from ..critical_pole.yfit import LocalRoot, candidate_indices, local_root, root_uncertainty
from ..response import FREQ_ATOL_HZ, FrequencyResponse
from .family import GridFamily

TWO_PI = 2.0 * np.pi

#: Window sizes (samples) tried in turn by the continuation until the local root is valid.
CONTINUATION_SAMPLES = (8, 12, 16, 24)

#: Initial number of values of p, and the most values the adaptive refinement may reach.
DEFAULT_POINTS = 11
DEFAULT_MAX_POINTS = 41


# --------------------------------------------------------------------------------------------
# The critical root at one value of p
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Prepared:
    """Device samples and grid side of D at one p, as the local models need them."""

    freq_hz: np.ndarray
    y: np.ndarray
    grid: GridData
    u: np.ndarray | None = None  # per-point relative errors of y (apsam.noise), if any


def _device_admittance(device: FrequencyResponse) -> FrequencyResponse:
    """Admittance, completed by the mirror relation when the data are one-sided (as
    :func:`apsam.assess.assess` does with ``complete_mirror="auto"``)."""
    y = device if device.kind == "admittance" else device.inverted()
    fm = 2.0 * y.f1_hz - y.freq_hz
    outside = (fm < y.freq_hz[0] - FREQ_ATOL_HZ) | (fm > y.freq_hz[-1] + FREQ_ATOL_HZ)
    return y.completed_by_mirror() if outside.mean() > 0.5 else y


def _prepare(y: FrequencyResponse, grid, form: str) -> _Prepared:
    f1 = y.f1_hz
    poles_hz = tuple(getattr(grid, "axis_poles_hz", lambda _: ())(f1))
    keep = np.ones(len(y), dtype=bool)
    for fp in poles_hz:
        keep &= np.abs(y.freq_hz - fp) > FREQ_ATOL_HZ
    f, m = y.freq_hz[keep], np.array(y.matrix[keep])
    u = None if y.uncertainty is None else np.array(y.uncertainty[keep])
    exact = getattr(grid, "impedance_at", None)
    gd = GridData(
        form=form, z_at=None if exact is None else (lambda s: exact(s, f1)),
        z_samples=None if exact is not None else grid.impedance(f, f1),
        axis_poles_s=tuple(1j * TWO_PI * float(p) for p in poles_hz)
        if form == "admittance" else ())
    return _Prepared(f, m, gd, u)


def _mirror(z: complex, f1_hz: float) -> complex:
    return complex(z.real, 2.0 * TWO_PI * f1_hz - z.imag)


def continued_roots(prep: _Prepared, seeds: Sequence[complex], f1_hz: float,
                    samples: Sequence[int] = CONTINUATION_SAMPLES) -> list[LocalRoot]:
    """Valid local roots of D started from the frequencies of ``seeds`` (rad/s) and of their
    MSD mirrors; per start, the smallest window of ``samples`` whose root is valid.

    A seed is a critical zero at a nearby value of p: the root moves little, so a local model
    around its frequency finds it again (the continuation in p)."""
    out: list[LocalRoot] = []
    f = prep.freq_hz
    for z0 in seeds:
        if not np.isfinite(z0):
            continue
        for z in (z0, _mirror(z0, f1_hz)):
            f_start = z.imag / TWO_PI
            if not f[0] <= f_start <= f[-1]:
                continue
            for n in samples:
                if len(f) < n:
                    break
                spec = FitSpec(samples=n)
                r = local_root(f, prep.y, prep.grid, f_start, spec)
                if r is not None and r.valid:
                    out.append(dataclasses.replace(r, idx=np.asarray(r.idx)))
                    break
    return out


def _rightmost(roots: list[LocalRoot]) -> LocalRoot | None:
    return max(roots, key=lambda r: r.zero.real) if roots else None


@dataclasses.dataclass(frozen=True)
class WindingCount:
    """The RHP-zero count of D at one value of p from the winding of its trajectory.

    Attributes
    ----------
    rhp : int
        Clockwise turns of D(jw) around the origin (the RHP zeros of D).
    resolved : bool
        Whether the samples settle it (no passage through the origin, no level skip, no
        ambiguous interval, ends that fix the closure, no net counter-clockwise turn).
    freq_hz, d : ndarray
        The samples read (Hz) and D with the axis-pole factor applied.
    d_raw : ndarray
        D itself (for the critical-zero search).
    crossings : list of Crossing
    noise : float
        The relative noise level used.
    """

    rhp: int
    resolved: bool
    freq_hz: np.ndarray
    d: np.ndarray
    d_raw: np.ndarray
    crossings: list
    noise: float


def winding_count(y: FrequencyResponse, grid, form: str = "admittance",
                  noise_rel: float = 0.0) -> WindingCount:
    """The assessment's path reading alone (:func:`apsam.assess.assess`'s count before its
    model-route and GNC cross-checks): D with the axis-pole factor of a series capacitor,
    crossings on the refined path, the IDTA closure, the ambiguity bands of
    :func:`apsam.winding.crossings.ambiguous_intervals`, and for the impedance form the correction
    by the winding of ``det(Y_DFIG + Y_grid)``. The same public functions, in the same order.

    Parameters
    ----------
    y : FrequencyResponse
        Device admittance (S), already completed by the mirror relation if one-sided.
    grid : SeriesRLC or similar
    form : {"admittance", "impedance"}
    noise_rel : float
        Relative noise of the device entries (1 sd); not used where ``y`` carries per-point
        errors (``y.uncertainty``): D's noise is then from them
        (:func:`apsam.noise.d_noise_per_point`) and ``noise`` their reference level.
    """
    from ..assess import axis_pole_alphas, axis_pole_factor, d_noise_std, impedance_form_correction
    from ..determinant import determinant_from_matrices
    from ..noise import d_noise_per_point, reference_level
    from ..winding import crossings as cr
    from ..winding import idta

    f1 = y.f1_hz
    poles = tuple(float(p) for p in getattr(grid, "axis_poles_hz", lambda _: ())(f1))
    keep = np.ones(len(y), dtype=bool)
    for fp in poles:
        keep &= np.abs(y.freq_hz - fp) > FREQ_ATOL_HZ
    f, m = y.freq_hz[keep], np.asarray(y.matrix)[keep]
    u = None if y.uncertainty is None else np.asarray(y.uncertainty)[keep]
    z = grid.impedance(f, f1)
    d_raw = determinant_from_matrices(z, m, form)
    factor = np.ones(f.size, dtype=complex)
    if form == "admittance" and poles:
        factor = axis_pole_factor(f, poles, axis_pole_alphas(f, poles))
    d = d_raw * factor
    f_ref, d_ref = cr.refine_path(f, d)
    cross = [dataclasses.replace(c, interval=int(np.clip(np.searchsorted(f, c.freq_hz) - 1, 0,
                                                         f.size - 2)))
             for c in idta.crossings(f_ref, d_ref)]
    types = np.array([c.type for c in cross], dtype=int)
    wind = idta.winding(f_ref, d_ref, types, f1)
    if u is not None:
        noise = d_noise_per_point(z, m, form, u) * np.abs(factor)
        noise_rel = reference_level(m, u)
    else:
        noise = noise_rel * d_noise_std(z, m, form) * np.abs(factor) if noise_rel > 0 else None
    resolved = bool(wind.converged and not (types == 0).any() and not np.any(d == 0)
                    and not idta.level_skips(types).size
                    and not cr.ambiguous_intervals(f, d, noise))
    rhp = int(wind.rhp_zeros)
    if form == "impedance":
        zeros, _, _ = impedance_form_correction(f, z, m, f1, noise_rel, u)
        if zeros is None:
            resolved = False
        else:
            rhp = int(zeros)
    if rhp < 0:
        resolved = False
    return WindingCount(rhp, resolved, f, d, d_raw, cross, float(noise_rel))


def global_roots(prep: _Prepared, d_raw: np.ndarray, crossings) -> list[LocalRoot]:
    """Valid local roots started from every candidate of the trajectory (the ``"yfit"``
    estimator's search, :func:`apsam.critical_pole.estimate.local_fit_estimate`, without its
    uncertainty, which is computed at the boundaries only)."""
    spec = FitSpec()
    if len(prep.freq_hz) < spec.samples:
        return []
    out: list[LocalRoot] = []
    for i in candidate_indices(prep.freq_hz, d_raw, crossings):
        r = local_root(prep.freq_hz, prep.y, prep.grid, float(prep.freq_hz[i]), spec)
        if r is None or not r.valid:
            continue
        if any(abs(r.zero - q.zero) <= 1e-6 * r.model.h for q in out):
            continue
        out.append(r)
    return out


@dataclasses.dataclass(frozen=True)
class _Point:
    p: float
    zero: complex
    rhp: int
    resolved: bool
    window: int
    assessed_resolved: bool
    freq_hz: np.ndarray
    d: np.ndarray
    noise: float
    #: (real 1/s, imag rad/s) one-sigma uncertainty of ``zero`` from per-point errors, when
    #: the data carry them (:func:`apsam.critical_pole.yfit.root_uncertainty`)
    uncertainty: tuple[float, float] | None = None


#: How the RHP count at each p is read: the winding of D (fast) or the full assessment.
COUNTERS = ("winding", "assess")


def _evaluate(p: float, y: FrequencyResponse, family: GridFamily, seeds, form: str,
              noise_rel: float, counter: str) -> _Point:
    """Count, critical zero and D at one value of p."""
    grid = family.grid_at(p)
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore", RuntimeWarning)
        wc = winding_count(y, grid, form, noise_rel)
        rhp, ok, noise = wc.rhp, wc.resolved, wc.noise
        if counter == "assess":
            from ..assess import assess  # the full verdict (model route, GNC) at every p

            # per-point errors, when the data carry them, are the assessment's noise model
            a = assess(y, grid, form=form,
                       noise_rel=None if y.uncertainty is not None else noise_rel)
            rhp = -1 if a.rhp_zeros is None else int(a.rhp_zeros)  # -1: not readable
            ok = bool(a.resolved)
        prep = _prepare(y, grid, form)
        roots = global_roots(prep, wc.d_raw, wc.crossings) + continued_roots(prep, seeds,
                                                                            y.f1_hz)
        best = _rightmost(roots)
        unc = None
        if best is not None and prep.u is not None:
            # the locus' error bars: the critical zero's sigma from the per-point errors
            unc = root_uncertainty(prep.freq_hz, prep.y, prep.grid, best,
                                   FitSpec(samples=len(best.idx)), noise, prep.u)
    zero, window = complex(np.nan, np.nan), 0
    if best is not None:
        zero, window = complex(best.zero), len(best.idx)
    found = bool(np.isfinite(zero))
    consistent = found and (rhp < 0 or (zero.real > 0) == (rhp > 0))
    return _Point(float(p), zero, rhp, bool(ok and consistent), window, ok,
                  np.asarray(wc.freq_hz), np.asarray(wc.d), noise, unc)


# --------------------------------------------------------------------------------------------
# Adaptive refinement in p
# --------------------------------------------------------------------------------------------
def _coord(family_log: bool):
    if family_log:
        return np.log, np.exp
    return (lambda v: np.asarray(v, dtype=float)), (lambda u: np.asarray(u, dtype=float))


def _freq_jump(z0: complex, z1: complex, f1_hz: float) -> float:
    """Distance in rad/s between two zeros' frequencies, the MSD mirror taken into account."""
    return min(abs(z0.imag - z1.imag), abs(z0.imag - _mirror(z1, f1_hz).imag))


def _needs_refinement(a: _Point, b: _Point, width_u: float, span_u: float, sigma_scale: float,
                      f1_hz: float) -> int:
    """Priority (0: none) of bisecting the interval between two evaluated points."""
    fin_a, fin_b = np.isfinite(a.zero), np.isfinite(b.zero)
    sign_change = fin_a and fin_b and (a.zero.real > 0) != (b.zero.real > 0)
    if (a.rhp != b.rhp and a.assessed_resolved and b.assessed_resolved and not sign_change
            and width_u > 1e-4 * span_u):
        return 3  # a count-only boundary is bracketed by bisection
    if sign_change and width_u > span_u / 32:
        return 2
    if width_u <= span_u / 40:
        return 0
    if fin_a != fin_b or a.resolved != b.resolved:
        return 1
    if fin_a and fin_b:
        if abs(a.zero.real - b.zero.real) > 0.2 * sigma_scale:
            return 1
        if _freq_jump(a.zero, b.zero, f1_hz) > TWO_PI * 1.0:
            return 1
    return 0


def _refinement_todo(evaluated: dict[float, _Point], to_u, from_u, span_u: float,
                     f1_hz: float) -> list[tuple[int, float]]:
    """The intervals between evaluated points to bisect, as ``(priority, midpoint p)``,
    highest priority first (:func:`_needs_refinement`; the midpoint in the coordinate u)."""
    pts = [evaluated[k] for k in sorted(evaluated)]
    sig = np.array([q.zero.real for q in pts if np.isfinite(q.zero)])
    sigma_scale = float(np.ptp(sig)) if sig.size > 1 else 1.0
    sigma_scale = max(sigma_scale, 1e-3)
    todo = []
    for a, b in itertools.pairwise(pts):
        ua, ub = float(to_u(a.p)), float(to_u(b.p))
        prio = _needs_refinement(a, b, ub - ua, span_u, sigma_scale, f1_hz)
        if prio:
            todo.append((prio, float(from_u(0.5 * (ua + ub)))))
    todo.sort(key=lambda t: -t[0])
    return todo


def _evaluate_range(y: FrequencyResponse, family: GridFamily, lo: float, hi: float, coord,
                    form: str, noise_rel: float, counter: str, points: int,
                    max_points: int) -> dict[float, _Point]:
    """Evaluate ``points`` values of p evenly spaced in the coordinate ``coord = (to_u,
    from_u)`` over ``[lo, hi]``, then bisect the intervals :func:`_needs_refinement` asks for,
    highest priority first, until none is left or ``max_points`` values are evaluated. Each
    value is continued from the zeros at the two nearest values already evaluated."""
    to_u, from_u = coord
    u_lo, u_hi = float(to_u(lo)), float(to_u(hi))
    span_u = u_hi - u_lo
    evaluated: dict[float, _Point] = {}

    def run(p: float) -> None:
        near = sorted(evaluated.values(), key=lambda q: abs(q.p - p))[:2]
        seeds = [q.zero for q in near if np.isfinite(q.zero)]
        evaluated[p] = _evaluate(p, y, family, seeds, form, noise_rel, counter)

    for u in np.linspace(u_lo, u_hi, points):
        run(float(np.clip(from_u(u), lo, hi)))
    while len(evaluated) < max_points:
        todo = _refinement_todo(evaluated, to_u, from_u, span_u, y.f1_hz)
        if not todo:
            break
        for _, p in todo[:max_points - len(evaluated)]:
            run(p)
    return evaluated


def _wants_refinement(pts: list[_Point], to_u, span_u: float, f1_hz: float) -> bool:
    """Whether an interval between the evaluated points (increasing p) still asks for a
    bisection of priority 2 or more (a sign change of sigma, a count-only change): then the
    refinement stopped at its maximum, not because the locus is resolved."""
    return any(_needs_refinement(a, b, float(to_u(b.p) - to_u(a.p)), span_u, 1.0, f1_hz) >= 2
               for a, b in itertools.pairwise(pts))
