"""Stability margins from one scan: the critical pole's locus as one grid parameter moves.

The device is one scan ``Y_DFIG(jw)``, held fixed (the screening assumption that the
device's operating point does not move with the grid); the grid is a white-box family
``Z_grid(s; p)`` (:mod:`apsam.margin.family`). :func:`margin` evaluates, at adaptively chosen
values of ``p``, the RHP-zero count of ``D(s; p) = det(I + Z_grid(s; p) Y_DFIG(s))`` by its
winding (:func:`winding_count`; ``counter="assess"`` runs the full
:func:`apsam.assess.assess` instead) and the critical zero ``sigma(p) + j omega(p)`` of D
(the rightmost root of the global search, :func:`global_roots`, and of continuation from
the neighbouring values of ``p``, :func:`continued_roots`), and returns the stability
boundaries with their uncertainties (:class:`MarginResult`, :class:`Boundary`).
:func:`eigen_margin` is the white-box side: it takes a callable that gives the closed-loop
eigenvalues at ``p`` (the command line builds it from the EMT model; this module imports
neither ``emt`` nor ``sweep``).

Frames and units: ``p`` in the parameter's unit, sigma in 1/s, omega in rad/s in the
stationary frame (MSD); of a zero's MSD mirror pair the locus reports the member that
continues the previous value of ``p``. The module holds :func:`margin` and re-exports the
pieces it is built from: the grid families (:mod:`apsam.margin.family`), the result types
(:mod:`apsam.margin.results`), the locus at each p (:mod:`apsam.margin.locus`) and the
boundaries (:mod:`apsam.margin.boundary`).

The method (continuation, refinement in ``p``, how boundaries and their uncertainties are
found): ``docs/method/margin.md``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..critical_pole.branch import reported_from_samples
from ..determinant import FORMS
from ..errors import InputError
from ..response import FrequencyResponse
from .boundary import _find_boundaries, eigen_margin
from .family import (
    SERIES_PARAMETERS,
    GridFamily,
    compensation_capacitance,
    compensation_level,
    series_family,
    short_circuit_ratio,
)
from .locus import (
    CONTINUATION_SAMPLES,
    COUNTERS,
    DEFAULT_MAX_POINTS,
    DEFAULT_POINTS,
    WindingCount,
    _coord,
    _device_admittance,
    _evaluate_range,
    _Point,
    _wants_refinement,
    continued_roots,
    global_roots,
    winding_count,
)
from .results import Boundary, EigenMargin, MarginResult

TWO_PI = 2.0 * np.pi


def margin(device: FrequencyResponse, family: GridFamily, lo: float, hi: float, *,
           form: str = "admittance", noise_rel: float | None = None,
           counter: str = "winding",
           points: int = DEFAULT_POINTS,
           max_points: int = DEFAULT_MAX_POINTS, log: bool | None = None,
           use_uncertainty: bool = False) -> MarginResult:
    """The critical pole's locus and the stability boundaries as one grid parameter moves.

    Parameters
    ----------
    device : FrequencyResponse
        One scan of the device, MSD admittance (S) or impedance (ohm, inverted).
    family : GridFamily
        ``p -> grid`` (e.g. :func:`series_family`).
    lo, hi : float
        The range of p (the family's unit).
    form : {"admittance", "impedance"}
        Which D (:mod:`apsam.determinant`).
    noise_rel : float, optional
        Declared relative noise of the scan (1 sd): widens the count's ambiguity bands and
        enters the boundaries' uncertainties (with the local fits' own residuals). None
        (default): 0 (no noise declared), or with ``use_uncertainty`` the scan's per-point
        errors (``device.uncertainty``) when it has them, which then also give the locus its
        error bars (``real_uncertainty``, ``imag_uncertainty``). A declared value sets the
        per-point errors aside.
    counter : {"winding", "assess"}
        How the RHP count is read at each p: ``"winding"`` (default), the winding of D as
        :func:`winding_count` reads it; ``"assess"``, the full :func:`apsam.assess.assess`
        at every p (with its cross-checks; much slower where those fit global models).
    points : int
        Values of p evaluated first (evenly spaced; geometrically with ``log``).
    max_points : int
        Most values of p the refinement may evaluate (root-finding on the boundaries comes
        on top and costs local fits only).
    log : bool, optional
        Geometric spacing; default: when ``lo > 0`` and ``hi / lo >= 10``.
    use_uncertainty : bool
        Use the scan's per-point errors (off by default, as in :func:`apsam.assess.assess`).

    Returns
    -------
    MarginResult

    Raises
    ------
    InputError
        Bad range (:meth:`GridFamily.check_range`), form, noise or point counts.
    """
    _check_margin_arguments(family, lo, hi, form, counter,
                            0.0 if noise_rel is None else noise_rel, points, max_points)
    y = _scan_admittance(device, noise_rel if use_uncertainty else 0.0)
    per_point = y.uncertainty is not None
    noise_rel = 0.0 if noise_rel is None else float(noise_rel)
    f1 = y.f1_hz
    log = (lo > 0 and hi / lo >= 10) if log is None else bool(log)
    to_u, from_u = _coord(log)
    span_u = float(to_u(hi)) - float(to_u(lo))
    evaluated = _evaluate_range(y, family, lo, hi, (to_u, from_u), form, noise_rel, counter,
                                points, max_points)
    pts = [evaluated[k] for k in sorted(evaluated)]
    notes: list[str] = []
    boundaries = _find_boundaries(pts, y, family, form, hi - lo, notes)
    if len(evaluated) >= max_points and _wants_refinement(pts, to_u, span_u, f1):
        notes.append(f"the refinement stopped at {max_points} values of {family.name}: "
                     "raise the maximum for a finer locus")

    p_arr, real, imag, boundaries = _reported_locus(pts, boundaries, y, family)
    rhp = np.array([q.rhp for q in pts], dtype=int)
    _locus_notes(pts, family, notes)
    closest = None
    if not boundaries:
        closest = _closest_approach(p_arr, real, imag, rhp, pts, family, lo, hi, notes)
    trajectories = _pick_trajectories(pts, boundaries, family.operating)
    return MarginResult(parameter=family.name, unit=family.unit, range=(float(lo), float(hi)),
                        p=p_arr, real=real, imag=imag,
                        resolved=np.array([q.resolved for q in pts], dtype=bool),
                        rhp=rhp, window=np.array([q.window for q in pts], dtype=int),
                        boundaries=tuple(boundaries), operating=family.operating,
                        closest=closest, warnings=tuple(notes), trajectories=trajectories,
                        f1_hz=float(f1), **_locus_uncertainty(pts, per_point))


def _scan_admittance(device: FrequencyResponse, noise_rel: float | None) -> FrequencyResponse:
    """The scan as an admittance; a declared ``noise_rel`` sets its per-point errors aside."""
    y = _device_admittance(device)
    if noise_rel is not None and y.uncertainty is not None:
        y = y.replace(uncertainty=None)  # a declared level replaces the per-point errors
    return y


def _reported_locus(pts: list[_Point], boundaries, y: FrequencyResponse, family: GridFamily):
    """``(p, real, imag, boundaries)`` of the evaluated locus, each zero (and each boundary's
    zero) on the member of its mirror pair :func:`apsam.assess.assess` reports
    (:func:`_reported`)."""
    p_arr = np.array([q.p for q in pts])
    zeros = np.array([q.zero for q in pts], dtype=complex)
    real = zeros.real.copy()
    imag = np.array([_reported(z, p, y, family).imag for z, p in zip(zeros, p_arr,
                                                                       strict=True)])
    boundaries = [b if not np.isfinite(b.zero) else dataclasses.replace(
        b, zero=_reported(b.zero, b.value, y, family)) for b in boundaries]
    return p_arr, real, imag, boundaries


def _locus_uncertainty(pts, per_point: bool) -> dict:
    """The locus' error bars from per-point errors (``{}`` without them): the critical zero's
    one-sigma (real 1/s, imag rad/s) at each evaluated p, NaN where none was computed."""
    if not per_point:
        return {}
    unc = [q.uncertainty if q.uncertainty is not None else (np.nan, np.nan) for q in pts]
    return {"real_uncertainty": np.array([u[0] for u in unc], dtype=float),
            "imag_uncertainty": np.array([u[1] for u in unc], dtype=float),
            "noise_model": "per-point"}


def _check_margin_arguments(family: GridFamily, lo: float, hi: float, form: str, counter: str,
                            noise_rel: float, points: int, max_points: int) -> None:
    """Raise :class:`InputError` for a bad range, form, counter, noise level or point
    counts (the checks of :func:`margin`)."""
    family.check_range(lo, hi)
    if form not in FORMS:
        raise InputError(f"form must be 'admittance' or 'impedance', got {form!r}")
    if counter not in COUNTERS:
        raise InputError(f"counter must be one of {', '.join(COUNTERS)}, got {counter!r}")
    if not (np.isfinite(noise_rel) and noise_rel >= 0):
        raise InputError(f"noise_rel must be a number >= 0, got {noise_rel!r}")
    if points < 3 or max_points < points:
        raise InputError(f"need 3 <= points <= max_points, got {points} and {max_points}")


def _locus_notes(pts: list[_Point], family: GridFamily, notes: list[str]) -> None:
    """Append to ``notes`` where the count is unresolved and where no critical zero was
    found."""
    unresolved_counts = [q.p for q in pts if not q.assessed_resolved]
    if unresolved_counts:
        notes.append(f"the assessment is not resolved at {len(unresolved_counts)} of "
                     f"{len(pts)} values of {family.name} (e.g. {unresolved_counts[0]:.6g} "
                     f"{family.unit}): their RHP counts are the best reading of the data")
    missing = [q.p for q in pts if not np.isfinite(q.zero)]
    if missing:
        notes.append(f"no critical zero was found at {len(missing)} of {len(pts)} values of "
                     f"{family.name} (e.g. {missing[0]:.6g} {family.unit}): no zero close "
                     "enough to the axis for the scan's samples to resolve it")


def state_over_range(rhp: np.ndarray, resolved: np.ndarray) -> tuple[str, str]:
    """``(state, words)`` over the evaluated values, read from the resolved RHP counts (never
    from the signs of sigma: a critical zero's sign is no verdict). ``state`` is
    ``"stable"`` or ``"unstable"`` when every value's count is resolved and they all say so,
    ``"mostly stable"`` / ``"mostly unstable"`` when the resolved ones all do and some are
    unresolved, else ``"unknown"``; ``words`` says it with the counts."""
    rhp, resolved = np.asarray(rhp, dtype=int), np.asarray(resolved, dtype=bool)
    ok = resolved & (rhp >= 0)
    n, n_ok = rhp.size, int(ok.sum())
    counts = sorted(set(rhp[ok].tolist()))
    if n_ok == 0:
        return "unknown", (f"no value's RHP count is resolved ({n} evaluated): stability "
                           "unknown")
    if all(c == 0 for c in counts):
        side = "stable"
    elif all(c > 0 for c in counts):
        side = "unstable"
    else:
        return "unknown", (f"the resolved RHP counts are {counts} ({n_ok} of {n} values "
                           "resolved)")
    if n_ok == n:
        return side, f"{side} throughout (RHP count {counts}, every value resolved)"
    return f"mostly {side}", (f"{side} at the {n_ok} of {n} values resolved (RHP count "
                              f"{counts}) and unresolved at {n - n_ok}: the whole range is "
                              "not established")


def _closest_approach(p_arr: np.ndarray, real: np.ndarray, imag: np.ndarray, rhp: np.ndarray,
                      pts, family: GridFamily, lo: float, hi: float,
                      notes: list[str]) -> dict | None:
    """Without a boundary: ``{"value", "real", "imag", "state"}`` of the point of largest
    sigma (stable over the range) or least sigma (unstable), None when no critical zero was
    resolved; the finding goes first in ``notes``, its state from the counts resolved at the
    points ``pts`` (:func:`state_over_range`)."""
    state, words = state_over_range(rhp, [q.assessed_resolved for q in pts])
    finite = np.isfinite(real)
    if not finite.any():
        notes.insert(0, f"no stability boundary in {family.name} = {lo:g} .. {hi:g} "
                     f"{family.unit}: {words}, and no critical zero was resolved anywhere, so "
                     "no closest approach can be given")
        return None
    unstable = state.endswith("unstable")
    k = int(np.nanargmin(real) if unstable else np.nanargmax(real))
    notes.insert(0, f"no stability boundary in {family.name} = {lo:g} .. {hi:g} "
                 f"{family.unit}: {words}; closest approach sigma = "
                 f"{real[k]:.4g} 1/s at {family.name} = {p_arr[k]:.6g} {family.unit} "
                 f"({imag[k] / TWO_PI:.4g} Hz)")
    return {"value": float(p_arr[k]), "real": float(real[k]), "imag": float(imag[k]),
            "state": state}


def _reported(z: complex, p: float, y: FrequencyResponse, family: GridFamily) -> complex:
    """The critical zero ``z`` at ``p`` named as :func:`apsam.assess.assess` names it with
    that grid: the member of its MSD pair on the reported branch
    (:mod:`apsam.critical_pole.branch`).
    Each value of p is named on its own, so where the mode's current moves from one side of
    f1 to the other the locus moves to the other member."""
    if not np.isfinite(z):
        return z
    f1 = y.f1_hz
    with np.errstate(divide="ignore", invalid="ignore"):
        z_grid = family.grid_at(float(p)).impedance(y.freq_hz, f1)
    return reported_from_samples(z, f1, y.freq_hz, y.matrix, z_grid)


def _pick_trajectories(pts: list[_Point], boundaries, operating, n_max: int = 5):
    """``(p, freq_hz, d)`` for the range ends, the points either side of each boundary and the
    point nearest the operating value (at most ``n_max``)."""
    chosen = [0, len(pts) - 1]
    ps = np.array([q.p for q in pts])
    for b in boundaries:
        i = int(np.searchsorted(ps, b.value))
        chosen += [max(i - 1, 0), min(i, len(pts) - 1)]
    if operating is not None:
        chosen.append(int(np.argmin(np.abs(ps - operating))))
    keep = []
    for i in chosen:
        if i not in keep:
            keep.append(i)
    keep = sorted(keep[:n_max])
    return tuple((pts[i].p, pts[i].freq_hz, pts[i].d) for i in keep)



__all__ = ["CONTINUATION_SAMPLES", "COUNTERS", "DEFAULT_MAX_POINTS", "DEFAULT_POINTS",
           "SERIES_PARAMETERS", "Boundary", "EigenMargin", "GridFamily", "MarginResult",
           "WindingCount", "compensation_capacitance", "compensation_level", "continued_roots",
           "eigen_margin", "global_roots", "margin", "series_family", "short_circuit_ratio",
           "state_over_range", "winding_count"]
