"""The n-port verdict: the samples' winding and the model's eigenvalue count reconciled.

Rules (each a note in words when it bites; the single-port rules of
:mod:`apsam.verdict.rules` as far as they carry over without a local estimate):

1. The count is the winding of the sampled D (:func:`apsam.verdict.rules.path_count`:
   crossings on the refined path, IDTA, closure from the ends). A path through the origin, an
   axis skipped, ends that do not fix the closure, a net counter-clockwise turn (RHP poles of
   D: an unstable device or network) leave it unresolved, as do intervals where the path's
   side of the origin is within its noise (:func:`apsam.winding.crossings.ambiguous_intervals`).
   Where the ends do not fix the closure (``D ~ c s^(2p)`` on an inductive network is reached
   late: its resonances with the buses' shunt capacitors lie past the data) and every fit
   reached its noise target, the curve is closed by the model's D (:func:`model_closure`),
   noted: the count is then the samples' path with the model's closure.
2. The count must equal the model's (the closed loop's eigenvalues, :mod:`.realisation`,
   every device fit at its noise target); a disagreement, or no model, leaves it unresolved
   naming both counts.
3. No zero of the model within :data:`apsam.model.route.ModelZero.SIGNIFICANCE`
   uncertainties of the axis where it matters: the critical zero, or a zero hidden between
   samples (:func:`apsam.verdict.rules.hidden_between_samples`).
4. A zero of the model beyond the data's ends that is not clearly stable leaves it
   unresolved, with the range to measure.
5. The critical pole is the model's rightmost zero in the band, a stable doublet (a zero
   beside a device-model pole, :data:`apsam.model.route.DOUBLET_FRACTION`) only where every
   fit reached its target and the doublet is significant; of a mirror pair the member above
   f1.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model.realisation import FAR_FACTOR
from ..model.route import DOUBLET_FRACTION, ModelZero
from ..results import UnresolvedInterval
from ..verdict.rules import hidden_between_samples, path_count
from ..winding import crossings as cr
from ..winding import idta
from ..winding.closure import JUNCTION_LIMIT_RAD
from .hybrid import settled

TWO_PI = 2.0 * np.pi


@dataclasses.dataclass(frozen=True)
class PathReading:
    """Rule 1: ``crossings``, ``wind`` (:class:`apsam.winding.idta.Winding`), ``count``
    (None where unreadable), ``hard`` (reasons no model mends), ``ambiguous``,
    ``closure_rad`` (the model's closure, None for the ends')."""

    crossings: list
    wind: idta.Winding
    count: int | None
    hard: list[str]
    ambiguous: list[UnresolvedInterval]
    closure_rad: float | None = None


def read_samples(freq_hz: np.ndarray, d: np.ndarray, f1_hz: float,
                 noise: np.ndarray | None, closure_rad: float | None = None) -> PathReading:
    """Rule 1 on the samples ``d`` (with the axis-pole factor) and D's noise (absolute std
    per sample, or None); ``closure_rad`` the model's closure past the data's ends
    (:func:`model_closure`), None for the ends' own."""
    f = np.asarray(freq_hz, dtype=float)
    cross, wind = path_count(f, d, f1_hz, closure_rad=closure_rad)
    types = np.array([c.type for c in cross], dtype=int)
    hard = []
    if (types == 0).any() or np.any(d == 0):
        hard.append("D passes through the origin (a zero on the jw-axis, marginal stability)")
    for k in idta.level_skips(types):
        lo, hi = cross[k - 1].interval, cross[k].interval
        hard.append(f"the crossing sequence skips an axis in [{f[lo]:g}, {f[hi + 1]:g}] Hz: "
                    "the side of the origin is unknown")
    count: int | None = int(wind.rhp_zeros)
    if not wind.converged:
        hard.append(f"the data's ends do not fix the closure of the D curve (end slopes "
                    f"{wind.slopes[0]:.2f}, {wind.slopes[1]:.2f}): extend the scans")
        count = None
    elif count < 0:
        hard.append(f"D winds {-count} time(s) counter-clockwise: D has RHP poles (a device "
                    "or the network is unstable on its own), the criterion's premise fails")
        count = None
    amb = cr.ambiguous_intervals(f, d, noise if noise is not None and np.any(noise > 0)
                                 else None)
    return PathReading(cross, wind, count, hard, amb, closure_rad)


def model_closure(freq_hz: np.ndarray, d: np.ndarray, f1_hz: float, d_at) -> tuple[float, bool]:
    """The clockwise closure of the D curve past the data's ends from the model's D
    (``d_at``: complex s -> D, with the axis-pole factor), as
    :func:`apsam.winding.closure.model_closure` for one port: up the axis from the last sample,
    round the arc of radius ``FAR_FACTOR`` times the data's half-band (where the model's zeros
    are counted), back to the first sample; with the steps from the samples to the model at
    both ends, and whether those are within :data:`JUNCTION_LIMIT_RAD`."""
    f = np.asarray(freq_hz, dtype=float)
    w = TWO_PI * np.array([f[0], f[-1]])
    w1 = TWO_PI * f1_hz
    radius = FAR_FACTOR * max(abs(w[0] - w1), abs(w[1] - w1))
    dm = d_at(1j * w)
    j_first = float(idta.wrap_angle(np.angle(d[0]) - np.angle(dm[0])))
    j_last = float(idta.wrap_angle(np.angle(dm[1]) - np.angle(d[-1])))
    closure = -j_last + idta.model_closure(d_at, w[0], w[1], w1, radius) - j_first
    return closure, bool(max(abs(j_first), abs(j_last)) <= JUNCTION_LIMIT_RAD)


def is_doublet(zero: ModelZero, device_poles: np.ndarray) -> bool:
    """A stable zero within :data:`DOUBLET_FRACTION` of a device-model pole's distance to
    the axis from that pole (as :meth:`apsam.model.route.ModelRoute.is_doublet`)."""
    if zero.zero.real > 0 or device_poles.size == 0:
        return False
    p = device_poles[np.argmin(np.abs(device_poles - zero.zero))]
    return bool(abs(p - zero.zero) < DOUBLET_FRACTION * abs(p.real))


def critical_zero(zeros, device_poles: np.ndarray, f1_hz: float,
                  sure: bool = True) -> ModelZero | None:
    """Rule 5: the rightmost in-band zero, a stable doublet only where the fits reached their
    targets (``sure``) and it is significant (as the single port without a local estimate,
    :meth:`apsam.model.route.ModelRoute.rightmost_zero`: a critical zero beside a device pole
    is still the critical zero); of a mirror pair ``sigma + j w``, ``sigma + j (2 w1 - w)``
    the member above f1."""
    best = next((z for z in zeros if z.in_band and (
        not is_doublet(z, device_poles) or (sure and z.significant))), None)
    if best is None or best.zero.imag >= TWO_PI * f1_hz:
        return best
    w_mirror = 2.0 * TWO_PI * f1_hz - best.zero.imag
    for z in zeros:
        if z.in_band and abs(z.zero.real - best.zero.real) <= 1e-6 * max(1.0, abs(
                best.zero.real)) and abs(z.zero.imag - w_mirror) <= 1e-6 * max(1.0, w_mirror):
            return z
    return best


@dataclasses.dataclass(frozen=True)
class Decision:
    """What :func:`decide` concludes: ``count`` (RHP zeros, None where unknown),
    ``resolved``, ``notes``, ``unresolved`` intervals, ``critical`` zero; the samples' own
    count, the hybrid path's (None without suspects) and the model's; ``agrees`` (the count
    against the model's, None without a model) and ``agrees_independently`` (the samples'
    own winding against the model's eigenvalue count)."""

    count: int | None
    resolved: bool
    notes: list[str]
    unresolved: list[UnresolvedInterval]
    critical: ModelZero | None
    samples_count: int | None
    model_count: int | None
    agrees: bool | None
    hybrid_count: int | None = None
    agrees_independently: bool | None = None


def _zero_rules(freq_hz, zeros, crit, notes, unresolved) -> bool:
    """Rules 3 and 4; False when one bites."""
    ok = True
    f = np.asarray(freq_hz, dtype=float)
    for z in zeros:
        if z.significant:
            continue
        if z.in_band and (z is crit or hidden_between_samples(f, z)):
            ok = False
            what = "the critical zero" if z is crit else "a zero hidden between samples"
            notes.append(f"{what} {z.zero.real:.4g} {z.zero.imag:+.6g}j 1/s ({z.freq_hz:.4g} "
                         f"Hz) lies within {ModelZero.SIGNIFICANCE:g} of its uncertainties "
                         f"({z.uncertainty[0]:.2g} 1/s) of the axis: its side is not known")
            unresolved.append(UnresolvedInterval(z.freq_hz, z.freq_hz, "zero near the axis"))
    for z in zeros:
        if not z.in_band and z.zero.real > -ModelZero.SIGNIFICANCE * z.uncertainty[0]:
            ok = False
            notes.append(f"the model has a zero beyond the data at {z.freq_hz:.4g} Hz "
                         f"({z.zero.real:.3g} 1/s) that is not clearly stable: measure the "
                         f"scans to {abs(z.freq_hz) * 1.5:.3g} Hz")
            unresolved.append(UnresolvedInterval(z.freq_hz, z.freq_hz, "zero beyond the data"))
    return ok


def decide(freq_hz: np.ndarray, f1_hz: float, path: PathReading, zeros,
           device_poles: np.ndarray, model_ok: bool, model_why: str,
           suspect_intervals=(), hybrid: int | None = None) -> Decision:
    """Rules 1-5 (module docstring).

    Parameters
    ----------
    zeros : sequence of ModelZero or None
        The model's zeros of D, rightmost first (None: no model).
    device_poles : ndarray
        Every device model's poles (rad/s, MSD), for the doublets.
    model_ok : bool
        Every device fit reached its noise target; ``model_why`` says why not.
    suspect_intervals, hybrid : list of UnresolvedInterval, int or None
        What the samples cannot settle and the hybrid path's count there
        (:mod:`.hybrid`).
    """
    notes = list(path.hard)
    unresolved: list[UnresolvedInterval] = []
    resolved = not path.hard
    if zeros is None:
        notes.append(f"no model: {model_why}; the winding is not checked")
        unresolved = list(path.ambiguous)
        notes += [f"[{u.fmin_hz:g}, {u.fmax_hz:g}] Hz: {u.reason}" for u in unresolved]
        return Decision(path.count, False, notes, unresolved, None, path.count, None, None)
    for u in suspect_intervals:
        if not settled(u, zeros):
            resolved = False
            unresolved.append(u)
            notes.append(f"[{u.fmin_hz:g}, {u.fmax_hz:g}] Hz: {u.reason}; the model's zeros "
                         "there are not significant, so it cannot settle the path")
    count = path.count
    if suspect_intervals and path.count is not None:
        count = hybrid
        notes.append(f"the count is the hybrid path's (the model's D inserted in "
                     f"{len(suspect_intervals)} interval(s) the samples cannot settle): "
                     f"{hybrid}; the samples alone wind {path.count} time(s)")
    model_count = int(sum(z.zero.real > 0 for z in zeros))
    if not model_ok:
        resolved = False
        notes.append(f"the model is not relied on: {model_why}")
    agrees = count is not None and count == model_count
    if count is not None and not agrees:
        resolved = False
        rhp = ", ".join(f"{z.zero.real:.3g} {z.zero.imag:+.5g}j" for z in zeros
                        if z.zero.real > 0) or "none"
        notes.append(f"the winding counts {count} RHP zero(s), the model's closed loop "
                     f"{model_count} (its RHP zeros: {rhp} 1/s)")
    crit = critical_zero(zeros, device_poles, f1_hz, model_ok)
    resolved = _zero_rules(freq_hz, zeros, crit, notes, unresolved) and resolved
    if crit is None:
        notes.append("no critical pole: the model has no zero of D in the data band")
    return Decision(count, bool(resolved and count is not None), notes, unresolved, crit,
                    path.count, model_count, agrees if count is not None else None,
                    hybrid if suspect_intervals else None,
                    None if path.count is None else path.count == model_count)
