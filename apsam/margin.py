r"""Stability margins from one scan: the critical pole's locus as one grid parameter moves.

The device is one scan ``Y_DFIG(jw)`` (fixed: the screening assumption that the device's
operating point does not move with the grid) and the grid is a white-box family
``Z_grid(s; p)``. For every value ``p`` of the parameter this module finds

* the RHP-zero count of ``D(s; p) = det(I + Z_grid(s; p) Y_DFIG(s))`` by the winding of its
  trajectory, read as :func:`apsam.assess.assess` reads it (:func:`winding_count`: the same
  public functions, without the assessment's model-route and GNC cross-checks, which fit
  global models and would cost far more than the count at every p; ``counter="assess"``
  runs the full assessment at every p instead), and
* the critical zero ``sigma(p) + j omega(p)`` of D: the rightmost of the roots found by the
  ``"yfit"`` estimator's search (:func:`global_roots`, over the whole trajectory) and by
  *continuation*: local rational fits of the device started from the roots at the nearest
  values of ``p`` already evaluated (:func:`continued_roots`). Continuation keeps the locus
  where the global search's window is too short for a zero that has moved away from the axis
  (the local model is widened from 8 to 12, 16 and 24 samples until it is valid by the
  estimator's own tests, :func:`apsam.critical_pole.local_root`).

Adaptivity in ``p`` (:func:`_needs_refinement`): intervals are bisected where the RHP count
changes, where sigma changes sign, where sigma or the (mirror-aware) frequency changes fast,
and where the locus passes from resolved to unresolved, down to 1/40 of the range (1/32
around a sign change of sigma, before the root-finding; 1e-4 for a count-only change).

Boundaries. Where sigma changes sign between two evaluated values, ``sigma(p) = 0`` is solved
by :func:`scipy.optimize.brentq` on the continued critical root (cheap: local fits only);
its uncertainty is ``u_sigma / |d sigma / d p|``, with ``u_sigma`` the 1-sd uncertainty of the
root from the scan (:func:`apsam.critical_pole.root_uncertainty`: the declared noise or the
fit residual, and the model-order sensitivity) and the slope a central difference. Where the
count changes but sigma does not change sign (no root is resolved there), the boundary is
bracketed by bisection on the count alone, and its uncertainty is the bracket's half-width.

Frames and units: ``p`` in the parameter's unit, sigma in 1/s, omega in rad/s in the
stationary frame (MSD). The MSD zeros of a real dq-frame system come in pairs
``sigma + j omega`` and ``sigma + j(2 w1 - omega)`` (the same dq mode); the locus reports the
member that continues the previous value of ``p`` (the estimator may return either).

The white-box side (:func:`eigen_margin`) takes a callable that gives the closed-loop
eigenvalues at ``p``; the command line builds it from the EMT model (this module imports
neither ``emt`` nor ``sweep``).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import warnings as _warnings
from collections.abc import Callable, Sequence

import numpy as np

from . import critical_pole as cpm
from .determinant import FORMS
from .errors import InputError
from .grid import SeriesRLC
from .response import FREQ_ATOL_HZ, FrequencyResponse

TWO_PI = 2.0 * np.pi

#: Window sizes (samples) tried in turn by the continuation until the local root is valid.
CONTINUATION_SAMPLES = (8, 12, 16, 24)

#: Parameters of a series R-L(-C) branch that :func:`series_family` can vary.
SERIES_PARAMETERS = ("r", "l", "c", "k", "scr")

#: Initial number of values of p, and the most values the adaptive refinement may reach.
DEFAULT_POINTS = 11
DEFAULT_MAX_POINTS = 41


# --------------------------------------------------------------------------------------------
# Grid families
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class GridFamily:
    """A one-parameter family of grids ``p -> grid``.

    Attributes
    ----------
    name : str
        The parameter's name as the user gave it (``"c"``, ``"k"``, ``"grid.cs"``, ...).
    unit : str
        Its unit (``"F"``, ``"H"``, ``"ohm"``, ``"-"``).
    description : str
        One line saying what it is.
    grid_at : callable
        ``p -> grid`` (anything :func:`apsam.assess.assess` accepts; ``impedance_at`` is used
        by the continuation when present).
    minimum : float
        Smallest meaningful value.
    minimum_inclusive : bool
        Whether ``minimum`` itself is allowed.
    operating : float or None
        The value of the grid as given (today's operating point), if known.
    """

    name: str
    unit: str
    description: str
    grid_at: Callable[[float], object]
    minimum: float = 0.0
    minimum_inclusive: bool = False
    operating: float | None = None

    def check_range(self, lo: float, hi: float) -> None:
        """Raise :class:`InputError` unless ``minimum <(=) lo < hi`` are finite numbers."""
        for what, v in (("lower", lo), ("upper", hi)):
            if not (isinstance(v, int | float | np.floating) and math.isfinite(v)):
                raise InputError(f"--vary {self.name}: the {what} end {v!r} is not a finite "
                                 "number")
        if not lo < hi:
            raise InputError(f"--vary {self.name}={lo:g}:{hi:g}: the range must be LO:HI "
                             "with LO < HI")
        below = lo < self.minimum if self.minimum_inclusive else lo <= self.minimum
        if below:
            rel = ">=" if self.minimum_inclusive else ">"
            raise InputError(f"--vary {self.name}={lo:g}:{hi:g}: {self.name} must be {rel} "
                             f"{self.minimum:g} {self.unit} ({self.description})")


def compensation_capacitance(k: float, l_h: float, f1_hz: float) -> float | None:
    """Series C (F) of compensation level ``k``: ``1/(w1 C) = k w1 L`` (None for k = 0)."""
    if k == 0:
        return None
    w1 = TWO_PI * f1_hz
    return 1.0 / (k * w1 * w1 * l_h)


def compensation_level(grid: SeriesRLC, f1_hz: float) -> float:
    """``k = X_C / X_L`` at ``f1`` of a series branch (0 without C)."""
    if grid.c_f is None:
        return 0.0
    w1 = TWO_PI * f1_hz
    return 1.0 / (w1 * w1 * grid.l_h * grid.c_f)


def short_circuit_ratio(grid: SeriesRLC, f1_hz: float, s_base_va: float,
                        v_base_v: float) -> float:
    """``SCR = V^2 / (S |R + j w1 L|)`` (the R-L part at f1; a series C is not counted)."""
    return v_base_v**2 / (s_base_va * abs(complex(grid.r_ohm, TWO_PI * f1_hz * grid.l_h)))


def series_family(base: SeriesRLC, name: str, f1_hz: float, *, s_base_va: float | None = None,
                  v_base_v: float | None = None) -> GridFamily:
    """A family of series R-L(-C) grids around ``base`` varying one parameter.

    Parameters
    ----------
    base : SeriesRLC
        The grid as given (the other parameters stay at its values).
    name : {"r", "l", "c", "k", "scr"}
        ``r`` ohm, ``l`` H, ``c`` F (the series capacitor); ``k`` the compensation level as
        the published screening defines it, ``X_C = k X_L`` at f1 (C = 1/(k w1^2 L), no C at
        k = 0); ``scr`` the short-circuit ratio ``V^2/(S |R + j w1 L|)`` at the fixed X/R of
        ``base`` (R and L scaled together; a series C is kept as it is).
    f1_hz : float
        Fundamental, Hz.
    s_base_va, v_base_v : float, optional
        Rated power (VA) and line-line rms voltage (V) that define the SCR; needed for
        ``scr`` only.

    Raises
    ------
    InputError
        For an unknown name, or ``scr`` without a base.
    """
    r, ell, c = base.r_ohm, base.l_h, base.c_f
    if name == "r":
        return GridFamily("r", "ohm", "series resistance",
                          lambda p: SeriesRLC(p, ell, c), 0.0, True, r)
    if name == "l":
        return GridFamily("l", "H", "series inductance", lambda p: SeriesRLC(r, p, c), 0.0,
                          False, ell)
    if name == "c":
        return GridFamily("c", "F", "series capacitance", lambda p: SeriesRLC(r, ell, p), 0.0,
                          False, c)
    if name == "k":
        return GridFamily("k", "-", "series compensation level X_C/X_L at f1",
                          lambda p: SeriesRLC(r, ell, compensation_capacitance(p, ell, f1_hz)),
                          0.0, True, compensation_level(base, f1_hz))
    if name == "scr":
        if s_base_va is None or v_base_v is None:
            raise InputError("--vary scr needs the rated power and voltage that define the "
                             "short-circuit ratio (--s-base VA and --v-base V); the grid model "
                             "has no base of its own")
        for what, v in (("--s-base", s_base_va), ("--v-base", v_base_v)):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{what} must be a positive number, got {v!r}")
        scr0 = short_circuit_ratio(base, f1_hz, s_base_va, v_base_v)

        def at(p, scr0=scr0):
            factor = scr0 / p  # |Z| = V^2 / (S SCR) at the base's X/R
            return SeriesRLC(r * factor, ell * factor, c)

        return GridFamily("scr", "-", f"short-circuit ratio at X/R = "
                          f"{TWO_PI * f1_hz * ell / r if r > 0 else math.inf:.4g}", at, 0.0,
                          False, scr0)
    raise InputError(f"the series grid has no parameter {name!r} (choose one of "
                     f"{', '.join(SERIES_PARAMETERS)})")


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Boundary:
    """A value ``p*`` of the parameter where the system changes stability.

    Attributes
    ----------
    value : float
        ``p*`` (parameter unit).
    uncertainty : float or None
        1-sd uncertainty of ``p*`` (parameter unit), from the critical pole's uncertainty
        through ``d sigma/d p`` (or the bracket half-width for a count-only boundary).
    rhp_below, rhp_above : int
        RHP-zero counts just below and just above ``p*``.
    zero : complex
        The critical zero at ``p*`` (rad/s; real part ~0), nan for a count-only boundary.
    slope : float
        ``d sigma / d p`` at ``p*`` (1/s per parameter unit), nan if not computed.
    method : str
        ``"critical pole"`` (root-finding on sigma) or ``"count"`` (bisection on the count).
    """

    value: float
    uncertainty: float | None
    rhp_below: int
    rhp_above: int
    zero: complex = complex(np.nan, np.nan)
    slope: float = float("nan")
    method: str = "critical pole"

    def to_json(self) -> dict:
        return {"value": float(self.value),
                "uncertainty": None if self.uncertainty is None else float(self.uncertainty),
                "rhp_below": int(self.rhp_below), "rhp_above": int(self.rhp_above),
                "freq_hz": float(self.zero.imag / TWO_PI), "slope": float(self.slope),
                "method": self.method}


@dataclasses.dataclass(frozen=True)
class EigenMargin:
    """The white-box margin: closed-loop eigenvalues at every ``p`` (:func:`eigen_margin`).

    Attributes
    ----------
    p : ndarray
        Parameter values (increasing).
    real : ndarray
        Largest real part of the eigenvalues (1/s).
    imag : ndarray
        Its stationary-frame frequency: the upper member ``w1 + |w_dq|`` (rad/s).
    imag_dq : ndarray
        ``|Im|`` of that eigenvalue in the dq frame (rad/s).
    rhp : ndarray of int
        Eigenvalues with positive real part.
    boundaries : tuple of Boundary
    """

    p: np.ndarray
    real: np.ndarray
    imag: np.ndarray
    imag_dq: np.ndarray
    rhp: np.ndarray
    boundaries: tuple[Boundary, ...]

    def to_json(self) -> dict:
        return {"boundaries": [b.to_json() for b in self.boundaries],
                "locus": {"p": _floats(self.p), "real": _floats(self.real),
                          "imag": _floats(self.imag), "imag_dq": _floats(self.imag_dq),
                          "rhp": [int(n) for n in self.rhp]}}


@dataclasses.dataclass(frozen=True)
class MarginResult:
    """Everything :func:`margin` finds (arrays over the evaluated values of p, increasing).

    Attributes
    ----------
    parameter, unit : str
    range : (float, float)
        The range asked for.
    p : ndarray
        Evaluated values (parameter unit).
    real, imag : ndarray
        The critical zero (1/s, rad/s stationary frame; nan where none was found).
    resolved : ndarray of bool
        The assessment is resolved, a valid critical zero was found and its sign agrees
        with the count.
    rhp : ndarray of int
        RHP-zero count of the assessment.
    window : ndarray of int
        Samples of the local model that gave the zero (0: none).
    boundaries : tuple of Boundary
    operating : float or None
        The grid's own value of the parameter.
    closest : dict or None
        Without a boundary: ``{"value", "real", "imag"}`` of the point of largest sigma
        (when stable throughout) or least sigma (unstable throughout).
    warnings : tuple of str
    trajectories : tuple of (float, ndarray, ndarray)
        ``(p, freq_hz, d)`` of D(jw) at a few values of p (for the family figure).
    f1_hz : float
    white_box : EigenMargin or None
        The white-box side, when computed.
    """

    parameter: str
    unit: str
    range: tuple[float, float]
    p: np.ndarray
    real: np.ndarray
    imag: np.ndarray
    resolved: np.ndarray
    rhp: np.ndarray
    window: np.ndarray
    boundaries: tuple[Boundary, ...]
    operating: float | None
    closest: dict | None
    warnings: tuple[str, ...]
    trajectories: tuple = ()
    f1_hz: float = 50.0
    white_box: EigenMargin | None = None

    def nearest_boundary(self) -> Boundary | None:
        """The boundary nearest the operating value (the first one without it)."""
        if not self.boundaries:
            return None
        if self.operating is None:
            return self.boundaries[0]
        return min(self.boundaries, key=lambda b: abs(b.value - self.operating))

    def operating_json(self) -> dict | None:
        """``{"value", "boundary", "distance", "ratio"}``: the operating value's distance to the
        nearest boundary in the parameter's unit (``p* - p0``) and as a ratio ``p*/p0``."""
        if self.operating is None:
            return None
        b = self.nearest_boundary()
        out = {"value": float(self.operating), "boundary": None, "distance": None,
               "ratio": None}
        if b is not None:
            out["boundary"] = float(b.value)
            out["distance"] = float(b.value - self.operating)
            out["ratio"] = float(b.value / self.operating) if self.operating != 0 else None
        return out

    def to_json(self) -> dict:
        out = {"parameter": self.parameter, "unit": self.unit,
               "range": [float(self.range[0]), float(self.range[1])],
               "boundaries": [b.to_json() for b in self.boundaries],
               "locus": {"p": _floats(self.p), "real": _floats(self.real),
                         "imag": _floats(self.imag), "resolved": [bool(v) for v in
                                                                  self.resolved],
                         "rhp": [int(n) for n in self.rhp],
                         "window": [int(n) for n in self.window]},
               "operating": self.operating_json(),
               "closest_approach": self.closest,
               "warnings": list(self.warnings), "f1_hz": float(self.f1_hz)}
        if self.white_box is not None:
            out["white_box"] = self.white_box.to_json()
        return out

    def plot(self, ax=None):
        """The locus figure (:func:`apsam.plots_margin.plot_locus`); returns the Figure."""
        from .plots_margin import plot_locus

        return plot_locus(self, ax=ax)


def _floats(a) -> list:
    return [float(v) if np.isfinite(v) else None for v in np.asarray(a, dtype=float)]


# --------------------------------------------------------------------------------------------
# The critical root at one value of p
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class _Prepared:
    """Device samples and grid side of D at one p, as the local models need them."""

    freq_hz: np.ndarray
    y: np.ndarray
    grid: cpm.GridData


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
    exact = getattr(grid, "impedance_at", None)
    gd = cpm.GridData(
        form=form, z_at=None if exact is None else (lambda s: exact(s, f1)),
        z_samples=None if exact is not None else grid.impedance(f, f1),
        axis_poles_s=tuple(1j * TWO_PI * float(p) for p in poles_hz)
        if form == "admittance" else ())
    return _Prepared(f, m, gd)


def _mirror(z: complex, f1_hz: float) -> complex:
    return complex(z.real, 2.0 * TWO_PI * f1_hz - z.imag)


def continued_roots(prep: _Prepared, seeds: Sequence[complex], f1_hz: float,
                    samples: Sequence[int] = CONTINUATION_SAMPLES) -> list[cpm.LocalRoot]:
    """Valid local roots of D started from the frequencies of ``seeds`` (rad/s) and of their
    MSD mirrors; per start, the smallest window of ``samples`` whose root is valid.

    A seed is a critical zero at a nearby value of p: the root moves little, so a local model
    around its frequency finds it again (the continuation in p)."""
    out: list[cpm.LocalRoot] = []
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
                spec = cpm.FitSpec(samples=n)
                r = cpm.local_root(f, prep.y, prep.grid, f_start, spec)
                if r is not None and r.valid:
                    out.append(dataclasses.replace(r, idx=np.asarray(r.idx)))
                    break
    return out


def _rightmost(roots: list[cpm.LocalRoot]) -> cpm.LocalRoot | None:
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
    :func:`apsam.crossings.ambiguous_intervals`, and for the impedance form the correction
    by the winding of ``det(Y_DFIG + Y_grid)``. The same public functions, in the same order.

    Parameters
    ----------
    y : FrequencyResponse
        Device admittance (S), already completed by the mirror relation if one-sided.
    grid : SeriesRLC or similar
    form : {"admittance", "impedance"}
    noise_rel : float
        Relative noise of the device entries (1 sd).
    """
    from . import crossings as cr
    from . import idta
    from .assess import axis_pole_alphas, axis_pole_factor, d_noise_std, impedance_form_correction
    from .determinant import determinant_from_matrices

    f1 = y.f1_hz
    poles = tuple(float(p) for p in getattr(grid, "axis_poles_hz", lambda _: ())(f1))
    keep = np.ones(len(y), dtype=bool)
    for fp in poles:
        keep &= np.abs(y.freq_hz - fp) > FREQ_ATOL_HZ
    f, m = y.freq_hz[keep], np.asarray(y.matrix)[keep]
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
    noise = noise_rel * d_noise_std(z, m, form) * np.abs(factor) if noise_rel > 0 else None
    resolved = bool(wind.converged and not (types == 0).any() and not np.any(d == 0)
                    and not idta.level_skips(types).size
                    and not cr.ambiguous_intervals(f, d, noise))
    rhp = int(wind.rhp_zeros)
    if form == "impedance":
        zeros, _, _ = impedance_form_correction(f, z, m, f1, noise_rel)
        if zeros is None:
            resolved = False
        else:
            rhp = int(zeros)
    if rhp < 0:
        resolved = False
    return WindingCount(rhp, resolved, f, d, d_raw, cross, float(noise_rel))


def global_roots(prep: _Prepared, d_raw: np.ndarray, crossings) -> list[cpm.LocalRoot]:
    """Valid local roots started from every candidate of the trajectory (the ``"yfit"``
    estimator's search, :func:`apsam.critical_pole.local_fit_estimate`, without its
    uncertainty, which is computed at the boundaries only)."""
    spec = cpm.FitSpec()
    if len(prep.freq_hz) < spec.samples:
        return []
    out: list[cpm.LocalRoot] = []
    for i in cpm.candidate_indices(prep.freq_hz, d_raw, crossings):
        r = cpm.local_root(prep.freq_hz, prep.y, prep.grid, float(prep.freq_hz[i]), spec)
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
            from .assess import assess  # the full verdict (model route, GNC) at every p

            a = assess(y, grid, form=form, noise_rel=noise_rel)
            rhp = -1 if a.rhp_zeros is None else int(a.rhp_zeros)  # -1: not readable
            ok = bool(a.resolved)
        prep = _prepare(y, grid, form)
        roots = global_roots(prep, wc.d_raw, wc.crossings) + continued_roots(prep, seeds,
                                                                            y.f1_hz)
    best = _rightmost(roots)
    zero, window = complex(np.nan, np.nan), 0
    if best is not None:
        zero, window = complex(best.zero), len(best.idx)
    found = bool(np.isfinite(zero))
    consistent = found and (rhp < 0 or (zero.real > 0) == (rhp > 0))
    return _Point(float(p), zero, rhp, bool(ok and consistent), window, ok,
                  np.asarray(wc.freq_hz), np.asarray(wc.d), noise)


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


# --------------------------------------------------------------------------------------------
# Boundaries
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
    cache: dict[float, cpm.LocalRoot | None] = {}

    def root_at(p: float) -> cpm.LocalRoot | None:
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
    spec = cpm.FitSpec(samples=len(root.idx))
    with _warnings.catch_warnings():
        _warnings.simplefilter("ignore", RuntimeWarning)
        u = cpm.root_uncertainty(prep.freq_hz, prep.y, prep.grid, root, spec, noise_rel)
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


# --------------------------------------------------------------------------------------------
# The margin
# --------------------------------------------------------------------------------------------
def _continuous_imag(p: np.ndarray, zeros: np.ndarray, f1_hz: float) -> np.ndarray:
    """The member of each MSD zero pair that continues the previous value of p."""
    out = zeros.imag.copy()
    last = None
    for i in range(len(p)):
        if not np.isfinite(zeros[i]):
            continue
        if last is not None:
            m = 2.0 * TWO_PI * f1_hz - out[i]
            if abs(m - last) < abs(out[i] - last):
                out[i] = m
        last = out[i]
    return out


def margin(device: FrequencyResponse, family: GridFamily, lo: float, hi: float, *,
           form: str = "admittance", noise_rel: float = 0.0, counter: str = "winding",
           points: int = DEFAULT_POINTS,
           max_points: int = DEFAULT_MAX_POINTS, log: bool | None = None) -> MarginResult:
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
    noise_rel : float
        Declared relative noise of the scan (1 sd): widens the count's ambiguity bands and
        enters the boundaries' uncertainties (with the local fits' own residuals).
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

    Returns
    -------
    MarginResult

    Raises
    ------
    InputError
        Bad range (:meth:`GridFamily.check_range`), form, noise or point counts.
    """
    family.check_range(lo, hi)
    if form not in FORMS:
        raise InputError(f"form must be 'admittance' or 'impedance', got {form!r}")
    if counter not in COUNTERS:
        raise InputError(f"counter must be one of {', '.join(COUNTERS)}, got {counter!r}")
    if not (np.isfinite(noise_rel) and noise_rel >= 0):
        raise InputError(f"noise_rel must be a number >= 0, got {noise_rel!r}")
    if points < 3 or max_points < points:
        raise InputError(f"need 3 <= points <= max_points, got {points} and {max_points}")
    y = _device_admittance(device)
    f1 = y.f1_hz
    log = (lo > 0 and hi / lo >= 10) if log is None else bool(log)
    to_u, from_u = _coord(log)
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
        pts = [evaluated[k] for k in sorted(evaluated)]
        sig = np.array([q.zero.real for q in pts if np.isfinite(q.zero)])
        sigma_scale = float(np.ptp(sig)) if sig.size > 1 else 1.0
        sigma_scale = max(sigma_scale, 1e-3)
        todo = []
        for a, b in itertools.pairwise(pts):
            ua, ub = float(to_u(a.p)), float(to_u(b.p))
            prio = _needs_refinement(a, b, ub - ua, span_u, sigma_scale, f1)
            if prio:
                todo.append((prio, float(from_u(0.5 * (ua + ub)))))
        if not todo:
            break
        todo.sort(key=lambda t: -t[0])
        for _, p in todo[:max_points - len(evaluated)]:
            run(p)

    pts = [evaluated[k] for k in sorted(evaluated)]
    notes: list[str] = []
    boundaries: list[Boundary] = []
    span = hi - lo

    def count_near(i: int, step: int) -> int:
        """The count of the nearest point from ``i`` in direction ``step`` whose assessment
        is resolved (the count next to a boundary is where the winding is least sure)."""
        j = i
        while 0 <= j < len(pts):
            if pts[j].assessed_resolved:
                return pts[j].rhp
            j += step
        return pts[i].rhp

    for i, (a, b) in enumerate(itertools.pairwise(pts)):
        if np.isfinite(a.zero) and np.isfinite(b.zero) and (a.zero.real > 0) != (
                b.zero.real > 0):
            bd = _sigma_boundary(a, b, y, family, form, max(a.noise, b.noise), span, notes,
                                 count_near(i, -1), count_near(i + 1, 1))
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
    if len(evaluated) >= max_points and any(
            _needs_refinement(a, b, float(to_u(b.p) - to_u(a.p)), span_u, 1.0, f1) >= 2
            for a, b in itertools.pairwise(pts)):
        notes.append(f"the refinement stopped at {max_points} values of {family.name}: "
                     "raise the maximum for a finer locus")

    p_arr = np.array([q.p for q in pts])
    zeros = np.array([q.zero for q in pts], dtype=complex)
    real = zeros.real.copy()
    imag = _continuous_imag(p_arr, zeros, f1)
    resolved = np.array([q.resolved for q in pts], dtype=bool)
    rhp = np.array([q.rhp for q in pts], dtype=int)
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

    closest = None
    if not boundaries:
        finite = np.isfinite(real)
        if finite.any():
            unstable = bool(np.all(real[finite] > 0))
            k = int(np.nanargmin(real) if unstable else np.nanargmax(real))
            closest = {"value": float(p_arr[k]), "real": float(real[k]),
                       "imag": float(imag[k])}
            state = "unstable" if unstable else "stable"
            notes.insert(0, f"no stability boundary in {family.name} = {lo:g} .. {hi:g} "
                         f"{family.unit}: {state} throughout (RHP count "
                         f"{sorted(set(rhp.tolist()))}); closest approach sigma = "
                         f"{real[k]:.4g} 1/s at {family.name} = {p_arr[k]:.6g} {family.unit} "
                         f"({imag[k] / TWO_PI:.4g} Hz)")
        else:
            notes.insert(0, f"no stability boundary in {family.name} = {lo:g} .. {hi:g} "
                         f"{family.unit}: the RHP count stays {sorted(set(rhp.tolist()))} "
                         "and no critical zero was resolved anywhere, so no closest approach "
                         "can be given")

    trajectories = _pick_trajectories(pts, boundaries, family.operating)
    return MarginResult(parameter=family.name, unit=family.unit, range=(float(lo), float(hi)),
                        p=p_arr, real=real, imag=imag,
                        resolved=resolved,
                        rhp=rhp, window=np.array([q.window for q in pts], dtype=int),
                        boundaries=tuple(boundaries), operating=family.operating,
                        closest=closest, warnings=tuple(notes), trajectories=trajectories,
                        f1_hz=float(f1))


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


__all__ = ["Boundary", "EigenMargin", "GridFamily", "MarginResult", "compensation_capacitance",
           "compensation_level", "continued_roots", "eigen_margin", "margin",
           "series_family", "short_circuit_ratio"]
