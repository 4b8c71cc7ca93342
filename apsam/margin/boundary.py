"""Stability boundaries in p: root-finding on the critical zero's real part, the count's
bracket, and the white-box side from closed-loop eigenvalues (:mod:`apsam.margin.compute`).

Where sigma changes sign between two evaluated values, ``sigma(p) = 0`` is solved by
:func:`scipy.optimize.brentq` on the continued critical root (:func:`_sigma_boundary`), its
uncertainty ``u_sigma / |d sigma / d p|``; where only the count changes, the boundary is the
count's bracket (:func:`_find_boundaries`). :func:`eigen_margin` brackets and solves the
largest real part of the closed-loop eigenvalues.
"""

from __future__ import annotations

import itertools
import warnings as _warnings
from collections.abc import Callable

import numpy as np

from ..critical_pole.local_fit import FitSpec
from ..critical_pole.yfit import LocalRoot, root_uncertainty
from ..response import FrequencyResponse
from .family import GridFamily
from .locus import DEFAULT_POINTS, _coord, _Point, _prepare, _rightmost, continued_roots
from .results import Boundary, EigenMargin

TWO_PI = 2.0 * np.pi


# --------------------------------------------------------------------------------------------
# Boundaries from the scan
# --------------------------------------------------------------------------------------------
def _brent(fun, lo: float, hi: float, f_lo: float, f_hi: float, xtol: float,
           max_iter: int = 60) -> float:
    """Root of ``fun`` in ``[lo, hi]`` with ``f_lo``, ``f_hi`` of opposite signs: scipy's
    brentq (scipy is a dependency of the project's numerics)."""
    from scipy.optimize import brentq

    if f_lo == 0:
        return lo
    if f_hi == 0:
        return hi
    return float(brentq(fun, lo, hi, xtol=xtol, rtol=4 * np.finfo(float).eps,
                        maxiter=max_iter))


def _sigma_boundary(a: _Point, b: _Point, y: FrequencyResponse, family: GridFamily,
                    form: str, noise_rel: float, span: float, notes: list[str],
                    rhp_below: int, rhp_above: int) -> Boundary:
    """``sigma(p) = 0`` between two points whose critical zeros have opposite signs."""
    f1 = y.f1_hz
    cache: dict[float, LocalRoot | None] = {}

    def root_at(p: float) -> LocalRoot | None:
        if p not in cache:
            prep = _prepare(y, family.grid_at(p), form)
            # seeds: the two ends and every root found so far, nearest p first
            found = sorted(((abs(q - p), r.zero) for q, r in cache.items() if r is not None),
                           key=lambda t: t[0])
            seeds = [z for _, z in found[:2]] + [a.zero, b.zero]
            with _warnings.catch_warnings():
                _warnings.simplefilter("ignore", RuntimeWarning)
                cache[p] = _rightmost(continued_roots(prep, seeds, f1))
        return cache[p]

    def sigma(p: float) -> float:
        r = root_at(p)
        if r is None:
            raise _NoRoot(p)
        return float(r.zero.real)

    xtol = 1e-9 * max(span, abs(a.p), abs(b.p))
    try:
        s_lo, s_hi = sigma(a.p), sigma(b.p)
        if (s_lo > 0) == (s_hi > 0):
            # the continued root is not the one the points report: use theirs
            s_lo, s_hi = a.zero.real, b.zero.real
        p_star = _brent(sigma, a.p, b.p, s_lo, s_hi, xtol)
    except _NoRoot as exc:
        notes.append(f"the critical zero could not be followed at {family.name} = {exc.p:.6g} "
                     f"between {a.p:.6g} and {b.p:.6g}: the boundary there is the linear "
                     "interpolation of sigma")
        p_star = a.p + (b.p - a.p) * a.zero.real / (a.zero.real - b.zero.real)
        return Boundary(p_star, abs(b.p - a.p) / 2, rhp_below, rhp_above,
                        method="interpolation")
    except ValueError as exc:  # brentq: no sign change of the followed root
        notes.append(f"root-finding on sigma failed between {a.p:.6g} and {b.p:.6g} ({exc})")
        p_star = a.p + (b.p - a.p) * a.zero.real / (a.zero.real - b.zero.real)
        return Boundary(p_star, abs(b.p - a.p) / 2, rhp_below, rhp_above,
                        method="interpolation")
    root = root_at(p_star)
    # slope by a central difference (1e-4 of the bracket keeps truncation below the
    # uncertainty; the root is smooth in p)
    h = 1e-4 * (b.p - a.p)
    try:
        slope = (sigma(min(p_star + h, b.p)) - sigma(max(p_star - h, a.p))) / (
            min(p_star + h, b.p) - max(p_star - h, a.p))
    except _NoRoot:
        slope = (b.zero.real - a.zero.real) / (b.p - a.p)
    unc = None
    prep = _prepare(y, family.grid_at(p_star), form)
    spec = FitSpec(samples=len(root.idx))
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore", RuntimeWarning)
        # per-point errors (prep.u), when the data carry them, in place of noise_rel: the
        # boundary's uncertainty is then theirs carried to sigma, over the slope d sigma/d p
        u = root_uncertainty(prep.freq_hz, prep.y, prep.grid, root, spec, noise_rel, prep.u)
    if u is not None and slope != 0 and np.isfinite(slope):
        unc = float(u[0] / abs(slope))
    if rhp_below == rhp_above:
        notes.append(f"the critical zero crosses the axis at {family.name} = {p_star:.6g} "
                     f"but the RHP count is {rhp_below} on both sides: the count and the "
                     "pole estimate disagree there")
    return Boundary(float(p_star), unc, rhp_below, rhp_above, complex(root.zero),
                    float(slope))


class _NoRoot(Exception):
    def __init__(self, p):
        super().__init__(p)
        self.p = p



def _count_near(pts: list[_Point], i: int, step: int) -> int:
    """The count of the nearest point from ``i`` in direction ``step`` whose assessment is
    resolved (the count next to a boundary is where the winding is least sure)."""
    j = i
    while 0 <= j < len(pts):
        if pts[j].assessed_resolved:
            return pts[j].rhp
        j += step
    return pts[i].rhp


def _find_boundaries(pts: list[_Point], y: FrequencyResponse, family: GridFamily, form: str,
                     span: float, notes: list[str]) -> list[Boundary]:
    """Every boundary between the evaluated points (increasing p), sorted by value: by
    root-finding on sigma where the critical zero changes side (:func:`_sigma_boundary`), and
    the count's bracket where the (resolved) count changes with no such crossing beside it.
    Appends to ``notes`` what the reader should know about them."""
    boundaries: list[Boundary] = []
    for i, (a, b) in enumerate(itertools.pairwise(pts)):
        if np.isfinite(a.zero) and np.isfinite(b.zero) and (a.zero.real > 0) != (
                b.zero.real > 0):
            bd = _sigma_boundary(a, b, y, family, form, max(a.noise, b.noise), span, notes,
                                 _count_near(pts, i, -1), _count_near(pts, i + 1, 1))
            boundaries.append(bd)
    # a change of the (resolved) count with no crossing of the critical zero beside it
    counted = [q for q in pts if q.assessed_resolved]
    for a, b in itertools.pairwise(counted):
        if a.rhp == b.rhp or any(a.p <= bd.value <= b.p for bd in boundaries):
            continue
        boundaries.append(Boundary(0.5 * (a.p + b.p), 0.5 * (b.p - a.p), a.rhp, b.rhp,
                                   method="count"))
        notes.append(f"the RHP count changes from {a.rhp} to {b.rhp} between "
                     f"{family.name} = {a.p:.6g} and {b.p:.6g} {family.unit} but no "
                     "critical zero is resolved across it: the boundary is the count's "
                     "bracket (uncertainty its half-width)")
    boundaries.sort(key=lambda bd: bd.value)
    return boundaries


# --------------------------------------------------------------------------------------------
# The white-box side
# --------------------------------------------------------------------------------------------
def eigen_margin(eigenvalues_at: Callable[[float], np.ndarray], lo: float, hi: float,
                 f1_hz: float, *, points: int = DEFAULT_POINTS, log: bool = False,
                 xtol_rel: float = 1e-9) -> EigenMargin:
    """Boundaries from the closed-loop eigenvalues (white box): bracketing + brentq on the
    largest real part.

    Parameters
    ----------
    eigenvalues_at : callable
        ``p -> eigenvalues`` of the closed loop at p (dq frame, 1/s and rad/s; with the
        model's operating point solved at that p).
    lo, hi : float
        Range of p.
    f1_hz : float
        Fundamental (Hz), for the stationary-frame frequency.
    points : int
        Values scanned for sign changes (evenly spaced, or geometrically with ``log``).
    xtol_rel : float
        Tolerance of the root-finding, relative to ``max(|lo|, |hi|)``; the eigenvalues are
        exact up to the linearisation's rounding, so the boundary is reported with this
        tolerance as its uncertainty.
    """
    to_u, from_u = _coord(log and lo > 0)
    ps = np.clip(from_u(np.linspace(float(to_u(lo)), float(to_u(hi)), points)), lo, hi)
    w1 = TWO_PI * f1_hz

    def rightmost(p):
        ev = np.asarray(eigenvalues_at(float(p)), dtype=complex)
        k = int(np.argmax(ev.real))
        return ev[k], int(np.sum(ev.real > 0))

    vals = [rightmost(p) for p in ps]
    real = np.array([v[0].real for v in vals])
    imag_dq = np.array([abs(v[0].imag) for v in vals])
    rhp = np.array([v[1] for v in vals], dtype=int)
    xtol = xtol_rel * max(abs(lo), abs(hi))
    bounds = []
    for i in range(points - 1):
        if (real[i] > 0) != (real[i + 1] > 0):
            p_star = _brent(lambda p: rightmost(p)[0].real, ps[i], ps[i + 1], real[i],
                            real[i + 1], xtol)
            h = 1e-4 * (ps[i + 1] - ps[i])
            slope = (rightmost(p_star + h)[0].real - rightmost(p_star - h)[0].real) / (2 * h)
            ev = rightmost(p_star)[0]
            bounds.append(Boundary(float(p_star), float(xtol), int(rhp[i]), int(rhp[i + 1]),
                                   complex(ev.real, w1 + abs(ev.imag)), float(slope),
                                   "eigenvalues"))
    return EigenMargin(p=np.asarray(ps, dtype=float), real=real, imag=w1 + imag_dq,
                       imag_dq=imag_dq, rhp=rhp, boundaries=tuple(bounds))
