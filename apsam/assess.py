"""The APSAM assessment: D(jw) -> axis crossings -> IDTA -> verdict, with checks.

:func:`assess` prepares D from a device scan and a grid (:func:`prepare`: the mirror
completion, the axis poles of a series capacitor treated by the factor
``(s - j w_p) / (s - j w_p + alpha_p)``, which keeps D's RHP zeros and poles), reads the
sampled path (:func:`read_path`: the winding, the seed's IDTA levels; the closure past the
data's ends from the global model where the admittance grows, :mod:`apsam.winding.closure`), runs
the
global model (:mod:`apsam.model.route`), the GNC cross-check and the local critical-pole
estimate, and reconciles them (:func:`apsam.verdict.rules.decide`). In the impedance form the
count is corrected by the RHP zeros of ``det Y_DFIG``
(:func:`apsam.winding.impedance_form.impedance_form_correction`, re-exported here).
Derivations and measured cases (the choice of ``alpha_p``, the impedance form's correction,
devices whose admittance grows): ``docs/method/verdict.md``.
"""

from __future__ import annotations

import dataclasses
import warnings as _warnings

import numpy as np
from threadpoolctl import threadpool_limits

from .critical_pole.branch import reported_from_samples, reported_pole
from .critical_pole.estimate import estimate_critical_pole
from .determinant import FORMS, axis_pole_factor, d_noise_std, determinant_from_matrices
from .errors import InputError
from .gnc import gnc_details
from .model.route import ModelRoute, model_route
from .noise import d_noise_per_point, estimate_noise_rel, per_point_summary, reference_level
from .response import FREQ_ATOL_HZ, FrequencyResponse
from .results import Assessment, CriticalPole, UnresolvedInterval
from .verdict.rules import decide, path_count
from .winding import closure as ends
from .winding import crossings as cr
from .winding import idta
from .winding.impedance_form import _impedance_count
from .winding.impedance_form import impedance_form_correction as impedance_form_correction

#: Fewest samples an assessment accepts: the crossings, the end slopes (outer 20 % of each
#: end) and the interpolation checks need a handful on each side of f1.
MIN_POINTS = 16

#: alpha_p in units of 2 pi * (gap around the pole): see the module docstring.
ALPHA_GAPS = 4.0

#: Smallest alpha_p / (2 pi), Hz: see the module docstring.
ALPHA_MIN_HZ = 10.0


def axis_pole_alphas(freq_hz: np.ndarray, poles_hz) -> tuple[float, ...]:
    """Indentation constants ``alpha_p`` (rad/s) for each axis pole, see module docstring."""
    f = np.asarray(freq_hz, dtype=float)
    med = float(np.median(np.diff(f))) if f.size > 1 else 1.0
    out = []
    for fp in poles_hz:
        i = np.searchsorted(f, fp)
        gap = f[i] - f[i - 1] if 0 < i < f.size else med
        out.append(2.0 * np.pi * max(ALPHA_MIN_HZ, ALPHA_GAPS * max(gap, med)))
    return tuple(out)


def _needs_mirror(freq_hz: np.ndarray, f1_hz: float) -> bool:
    """One-sided data: most mirror frequencies ``2 f1 - f`` lie outside the data's range."""
    fm = 2.0 * f1_hz - freq_hz
    outside = (fm < freq_hz[0] - FREQ_ATOL_HZ) | (fm > freq_hz[-1] + FREQ_ATOL_HZ)
    return bool(outside.mean() > 0.5)


@dataclasses.dataclass(frozen=True)
class Prepared:
    """The samples an assessment works on (:func:`prepare`).

    Attributes
    ----------
    y : FrequencyResponse
        Device admittance (S, MSD), mirror-completed where needed, without the samples at
        the grid's axis poles.
    poles : tuple of float
        The grid's axis poles, Hz; ``alphas`` their indentation constants (rad/s).
    z : ndarray, shape (n, 2, 2)
        Grid impedance at ``y.freq_hz`` (ohm).
    factor : ndarray, shape (n,)
        The axis-pole factor (ones in the impedance form or without poles).
    d_raw, d : ndarray, shape (n,)
        D untreated and with ``factor`` applied.
    notes : list of str
        What was done to the data.
    """

    y: FrequencyResponse
    poles: tuple[float, ...]
    alphas: tuple[float, ...]
    z: np.ndarray
    factor: np.ndarray
    d_raw: np.ndarray
    d: np.ndarray
    notes: list[str]

    @property
    def f(self) -> np.ndarray:
        return self.y.freq_hz

    @property
    def f1(self) -> float:
        return float(self.y.f1_hz)


def prepare(device: FrequencyResponse, grid, form: str, complete_mirror) -> Prepared:
    """Step 1: admittance, mirror completion, axis-pole samples dropped, D and its factor."""
    notes: list[str] = []
    y = device if device.kind == "admittance" else device.inverted()
    f1 = y.f1_hz
    if len(y) < 2:
        raise InputError(f"the device data have {len(y)} samples; at least {MIN_POINTS} "
                         "are needed")
    mirror = _needs_mirror(y.freq_hz, f1) if complete_mirror == "auto" else complete_mirror
    if mirror:
        n0 = len(y)
        y = y.completed_by_mirror()
        notes.append(f"the data were completed by the mirror relation Y(2 f1 - f) = "
                     f"P conj(Y(f)) P ({len(y) - n0} samples added); this assumes a balanced "
                     "three-phase device")
    # a grid object without axis poles (no series C) need not define the method
    pole_fn = getattr(grid, "axis_poles_hz", None)
    poles = tuple(float(p) for p in pole_fn(f1)) if pole_fn is not None else ()
    at_pole = np.zeros(len(y), dtype=bool)
    for fp in poles:
        at_pole |= np.abs(y.freq_hz - fp) <= FREQ_ATOL_HZ
    if at_pole.any():
        notes.append("dropped the samples at " + ", ".join(
            f"{v:g} Hz" for v in y.freq_hz[at_pole]) + ", where the grid impedance is "
            "infinite (series capacitor)")
        y = y.select(~at_pole)
    if len(y) < MIN_POINTS:
        raise InputError(f"the device data have {len(y)} usable samples; at least "
                         f"{MIN_POINTS} are needed")
    f = y.freq_hz
    z = grid.impedance(f, f1)
    d_raw = determinant_from_matrices(z, y.matrix, form)
    alphas = axis_pole_alphas(f, poles) if poles else ()
    if form == "admittance" and poles:
        factor = axis_pole_factor(f, poles, alphas)
    else:
        factor = np.ones(f.size, dtype=complex)
    return Prepared(y, poles, alphas, z, factor, d_raw, d_raw * factor, notes)


@dataclasses.dataclass(frozen=True)
class PathReading:
    """Step 2, the sampled trajectory: crossings, IDTA, winding and what it cannot settle.

    Attributes
    ----------
    count : int or None
        RHP zeros by the winding (None when the winding is net counter-clockwise or the
        impedance form's correction cannot be read).
    hard : list of str
        Problems no model can mend (the path through the origin, an axis skipped, the
        impedance form's correction unclear, RHP poles).
    ambiguous : list of UnresolvedInterval
        Intervals where the path's side of the origin is within its uncertainty.
    closure_rad : float or None
        The clockwise closure from the last sample back to the first when it is the model's
        (:func:`model_closure`); None when the ends' slopes fix it. A path with points
        inserted between the samples (the hybrid path) has the same ends and so this closure.
    """

    crossings: list
    levels: np.ndarray
    region: tuple[int, int]
    wind: idta.Winding
    count: int | None
    hard: list[str]
    ambiguous: list[UnresolvedInterval]
    notes: list[str]
    closure_rad: float | None = None


def read_path(prep: Prepared, form: str, noise_rel: float,
              model: ModelRoute | None = None,
              uncertainty: np.ndarray | None = None) -> PathReading:
    """Step 2: the winding of the samples and the seed's IDTA reading (module docstring).
    Where the model route saw the admittance grow at the ends (``model.form_choice``), the
    closure is the model's (:func:`apsam.winding.closure.model_closure`). ``uncertainty``:
    per-point errors of ``prep.y`` (``(n, 2, 2)``), which set D's noise per sample
    (:func:`apsam.noise.d_noise_per_point`) in place of ``noise_rel``."""
    f, d, f1 = prep.f, prep.d, prep.f1
    hard: list[str] = []
    notes: list[str] = []
    closure, ok = None, True
    if form == "admittance" and model is not None and model.form_choice:
        closure, ok, note = ends.model_closure(prep, model)
        notes.append(note)
    cross, wind = path_count(f, d, f1, closure_rad=closure, closure_ok=ok)
    types = np.array([c.type for c in cross], dtype=int)
    levels = np.array([c.level for c in cross], dtype=int)
    if (types == 0).any() or np.any(d == 0):
        at = [c.freq_hz for c in cross if c.type == 0]
        hard.append("D passes through the origin (a zero on the jw-axis, marginal stability)"
                    + (f" near {at[0]:g} Hz" if at else ""))
    for k in idta.level_skips(types):
        lo, hi = cross[k - 1].interval, cross[k].interval
        hard.append(f"the crossing sequence skips an axis in [{f[lo]:g}, {f[hi + 1]:g}] Hz "
                    "(level jump of 2): the side of the origin is unknown")
    if uncertainty is not None:
        noise = d_noise_per_point(prep.z, prep.y.matrix, form, uncertainty) * np.abs(
            prep.factor)
        amb = cr.ambiguous_intervals(f, d, noise)
    else:
        noise = noise_rel * d_noise_std(prep.z, prep.y.matrix, form) * np.abs(prep.factor)
        amb = cr.ambiguous_intervals(f, d, noise if noise_rel > 0 else None)
    count: int | None = wind.rhp_zeros
    if form == "impedance":
        count = _impedance_count(prep, count, noise_rel, hard, notes, uncertainty)
    if count is not None and count < 0:
        hard.append(ends.counter_clockwise(prep, model, -count, wind, noise_rel))
        count = None
    return PathReading(cross, levels, idta.stable_region(levels), wind, count, hard, amb, notes,
                       closure)


def run_model_route(prep: Prepared, grid, noise_rel: float,
                    uncertainty: np.ndarray | None = None) -> tuple[ModelRoute | None, str]:
    """Step 3: the global model (:mod:`apsam.model.route`), or None with the reason;
    ``uncertainty`` the per-point errors of ``prep.y`` (weights and targets, there)."""
    try:
        with np.errstate(all="ignore"):
            return model_route(prep.f, prep.y.matrix, prep.f1, grid, noise_rel,
                               uncertainty), ""
    except (np.linalg.LinAlgError, ValueError, FloatingPointError) as exc:
        return None, f"the model route failed ({exc})"


def run_gnc(prep: Prepared, count: int | None, wind_converged: bool,
            model_closed: bool = False) -> tuple[object, list[str], bool]:
    """Step 4: the GNC on the same samples (the same determinant's winding: a check of the
    path-following, not an independent count). Returns the result, notes, and whether it
    disagrees with ``count`` (never where ``model_closed``: the path's closure is the
    model's, :func:`model_closure`)."""
    notes: list[str] = []
    try:
        gd = gnc_details(prep.f, prep.z, prep.y.matrix, prep.f1, prep.poles, prep.alphas)
    except (ValueError, FloatingPointError) as exc:  # a degenerate eigenproblem: report
        return None, [f"the GNC cross-check failed ({exc})"], False
    res = gd.result
    disagree = bool(gd.converged and wind_converged and count is not None
                    and res.rhp_zeros != count)
    if disagree and model_closed:
        # the GNC closes its eigenloci from the data's ends, which here have not reached D's
        # asymptote (the path's closure is the model's): its count is no check of the path
        disagree = False
        notes.append(f"the GNC's count ({res.rhp_zeros}) is not compared: it closes its "
                     "eigenloci from the data's ends, which have not reached D's asymptote")
    if not gd.per_locus_exact:
        notes.append("the GNC's split of its count between the two eigenloci "
                     f"{list(res.encirclements)} is best effort (the loci move half a "
                     "turn or more between samples" + (" in " + ", ".join(
                         f"[{a:g}, {b:g}] Hz" for a, b in gd.reconciled_hz[:3])
                         if gd.reconciled_hz else ", or do not close on themselves")
                     + "); its total is the winding of det(I + L)")
    return res, notes, disagree


def local_critical_pole(prep: Prepared, grid, form: str, estimator, crossings,
                        noise_rel: float, per_point: bool = False) -> CriticalPole | None:
    """Step 5: the critical pole from local fits (:mod:`apsam.critical_pole.estimate`);
    ``per_point``: its uncertainty from ``prep.y``'s per-point errors."""
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore", RuntimeWarning)
        kw = {} if estimator is None else {"estimator": estimator}
        if per_point:
            kw["per_point"] = True
        return estimate_critical_pole(prep.y, grid, form=form, d=prep.d_raw,
                                      crossings=crossings, noise_rel=noise_rel, **kw)


def check_noise_and_mirror(noise_rel, complete_mirror) -> None:
    """InputError unless ``noise_rel`` is None or a finite number >= 0 and
    ``complete_mirror`` is "auto", True or False (the assessments' shared arguments)."""
    if noise_rel is not None and not (np.isfinite(noise_rel) and noise_rel >= 0):
        raise InputError(f"noise_rel must be a number >= 0, got {noise_rel!r}")
    if complete_mirror not in ("auto", True, False):
        raise InputError(f"complete_mirror must be 'auto', True or False, got "
                         f"{complete_mirror!r}")


def assess(device: FrequencyResponse, grid, *, form: str = "admittance", estimator=None,
           noise_rel: float | None = None, complete_mirror="auto",
           use_uncertainty: bool = False) -> Assessment:
    """Assess the stability of a device on a grid with the APSAM criterion.

    Parameters
    ----------
    device : FrequencyResponse
        Device admittance (S) or impedance (ohm, inverted first), MSD.
    grid : SeriesRLC or MeasuredGrid
        Anything with ``impedance(freq_hz, f1_hz)`` (ohm, ``(n, 2, 2)``); ``axis_poles_hz(f1_hz)``
        (Hz; none if absent) and ``describe()`` are used when present.
    form : {"admittance", "impedance"}
        ``det(I + Z_grid Y_DFIG)`` or ``det(I + Z_DFIG Y_grid)``.
    estimator : str, optional
        Critical-pole estimator name, passed on to
        :func:`apsam.critical_pole.estimate.estimate_critical_pole`.
    noise_rel : float, optional
        Declared relative noise of the device data (:mod:`apsam.noise` for the definition).
        When None (the default) the level is estimated from the data, or, with
        ``use_uncertainty``, the data's per-point errors are used if they have them
        (``device.uncertainty``); the estimate is reported in
        ``extra["noise_rel_estimated"]`` either way, and ``extra["noise"]`` says which noise
        model was used.
    complete_mirror : {"auto", True, False}
        Add the mirror-frequency samples ``Y(2 f1 - f) = P conj(Y(f)) P``; "auto" does so when
        the data are one-sided.
    use_uncertainty : bool
        Use the device's per-point errors when it has them and ``noise_rel`` is None. Off by
        default at this stage: on the seed cases of ``apsam reproduce --quick`` the rig's
        bars move three verdicts that the eigenvalues confirm from resolved to unresolved
        (a misfit of the global model near f1 read against the bars, weighted by them) and
        one the other way (``docs/method/verdict.md``, per-point noise). The estimate is
        reported beside them either way.

    Returns
    -------
    Assessment
        ``freq_hz`` and ``d`` are the samples assessed: D with the axis-pole factor applied
        (module docstring). ``extra["model"]`` is the model route's report
        (:class:`apsam.model.route.ModelRoute`), ``extra["seed_rule_stable"]`` what the
        seed's rule "last IDTA within the first +-1" alone would say.

    Raises
    ------
    InputError
        For a bad ``form``, ``noise_rel`` or ``complete_mirror``, or too few samples.
    """
    if form not in FORMS:
        raise InputError(f"form must be 'admittance' or 'impedance', got {form!r}")
    check_noise_and_mirror(noise_rel, complete_mirror)
    # one BLAS thread: the assessment's matrices are small (at most a few thousand rows by a
    # hundred columns) and OpenBLAS's threads cost more than they give there (Z-tool's scan:
    # 32 s CPU with two threads on a loaded 2-core machine, 1.25 s with one)
    with threadpool_limits(limits=1, user_api="blas"):
        return _assess(device, grid, form, estimator, noise_rel, complete_mirror,
                       use_uncertainty)


def _model_json(model, prep: Prepared) -> dict:
    """The model route's JSON with its critical zero on the reported branch
    (:mod:`apsam.critical_pole.branch`)."""
    out = model.to_json()
    crit = out.get("critical_pole")
    if crit is not None:
        z = reported_from_samples(complex(crit["real"], crit["imag"]), prep.f1, prep.f,
                                  prep.y.matrix, prep.z)
        if z.imag != crit["imag"]:
            out["critical_pole"] = {**crit, "imag": float(z.imag),
                                    "freq_hz": float(z.imag / (2.0 * np.pi))}
    return out


def noise_report(prep: Prepared, estimated: float, noise_rel, per_point: bool) -> dict:
    """``extra["noise"]``: which noise model the assessment used (``"per-point"``,
    ``"estimated"`` or ``"declared"``), the estimated level beside it, and the per-point
    errors' median and maximum when the data have them."""
    out = {"model": "per-point" if per_point else (
               "declared" if noise_rel is not None else "estimated"),
           "estimated_rel": float(estimated) if np.isfinite(estimated) else None}
    if prep.y.uncertainty is not None:
        out.update(per_point_summary(prep.y.uncertainty))
        out["reference_rel"] = reference_level(prep.y.matrix, prep.y.uncertainty)
    return out


def _assess(device, grid, form, estimator, noise_rel, complete_mirror,
            use_uncertainty=False) -> Assessment:
    """:func:`assess` after its argument checks."""
    prep = prepare(device, grid, form, complete_mirror)
    estimated = estimate_noise_rel(prep.f, prep.y.matrix)
    per_point = bool(noise_rel is None and use_uncertainty and prep.y.uncertainty is not None)
    u = prep.y.uncertainty if per_point else None
    if per_point:
        # one number where one is needed (the fit's residual target, the reports): the level
        # an exact model's residual would have (apsam.noise.reference_level)
        noise = reference_level(prep.y.matrix, u)
    else:
        noise = float(noise_rel) if noise_rel is not None else (
            float(estimated) if np.isfinite(estimated) else 0.0)
    model, model_why = run_model_route(prep, grid, noise, u)
    path = read_path(prep, form, noise, model, u)
    gnc_res, gnc_notes, gnc_disagrees = run_gnc(
        prep, path.count, path.wind.converged,
        model_closed=bool(form == "admittance" and model is not None and model.form_choice))
    cp_local = local_critical_pole(prep, grid, form, estimator, path.crossings, noise,
                                   per_point)
    decision = decide(prep, form, path, model, cp_local, gnc_disagrees, noise,
                      estimator_requested=estimator is not None)
    notes = [*prep.notes, *path.notes, *decision.notes, *gnc_notes]
    critical = None if decision.critical_pole is None else reported_pole(
        decision.critical_pole, prep.f1, prep.f, prep.y.matrix, prep.z)
    if model is None:
        notes.append(model_why)
    describe = getattr(grid, "describe", None)
    levels = path.levels
    seed_rule = bool(len(levels) == 0 or path.region[0] <= levels[-1] <= path.region[1])
    extra = {"grid": describe() if describe is not None else type(grid).__name__,
             "f1_hz": prep.f1, "end_degree": int(path.wind.degree),
             "closure_rad": float(path.wind.degree * np.pi + path.wind.closure_gap_rad),
             "seed_rule_stable": seed_rule, "noise_rel": noise,
             "noise_rel_estimated": float(estimated) if np.isfinite(estimated) else None,
             "noise_declared": noise_rel is not None,
             "noise": noise_report(prep, estimated, noise_rel, per_point),
             "axis_poles_hz": list(prep.poles),
             "winding_rhp_zeros": path.count,
             "model": None if model is None else {
                 **_model_json(model, prep), "agrees": decision.model_agrees,
                 "rhp_zeros_with_local": decision.model_count, **decision.model_json()}}
    return Assessment(stable=bool(decision.count == 0 and decision.resolved),
                      rhp_zeros=decision.count, resolved=decision.resolved,
                      warnings=notes, crossings=path.crossings, stable_region=path.region,
                      critical_pole=critical, gnc=gnc_res, freq_hz=prep.f,
                      d=prep.d, unresolved=decision.unresolved, form=form, extra=extra)
