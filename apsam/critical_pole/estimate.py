"""Estimation of the critical zero of D(s) from sampled frequency responses (seed II-C-2, V-B-2).

:func:`estimate_critical_pole` is the public entry: it prepares the samples (device
admittance, D, the grid side, the start candidates) and runs one of :data:`ESTIMATORS`, the
seed's ``"linear"``, ``"cubic"`` and ``"lagrange"`` (:mod:`apsam.critical_pole.seed`) or the
default ``"yfit"``, a local rational fit of the device with the exact grid
(:mod:`apsam.critical_pole.local_fit`, :mod:`apsam.critical_pole.yfit`). The derivation of the
seed's eq. ``damping``, the consistency of the seed's tables with it, and the estimators'
design are in ``docs/critical_pole.md``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from ..determinant import FORMS, determinant
from ..errors import InputError
from ..results import CriticalPole, Crossing
from .local_fit import (
    FitSpec,
    GridData,
    LocalModel,
    RationalFit,
    complex_derivative,
    fit_local_model,
    rational_fit,
)
from .seed import (
    SEED_HALF_WINDOW,
    SEED_STEP_HZ,
    TWO_PI,
    AnchorEstimate,
    damping_zero,
    linear_model_zero,
    local_minima,
    resample,
    seed_estimate,
    sign_change_intervals,
    slopes_ab,
)
from .yfit import (
    LocalRoot,
    axis_anchor,
    candidate_indices,
    local_fit_estimate,
    local_root,
    newton_root,
    root_jacobian,
    root_uncertainty,
    select_root,
    window_indices,
)

__all__ = [
    "DEFAULT", "ESTIMATORS", "SEED_HALF_WINDOW", "SEED_STEP_HZ", "TWO_PI", "AnchorEstimate",
    "EstimationData", "FitSpec", "GridData", "LocalModel", "LocalRoot", "RationalFit",
    "axis_anchor", "candidate_indices", "complex_derivative", "damping_zero",
    "estimate_critical_pole", "fit_local_model", "linear_model_zero", "local_fit_estimate",
    "local_minima", "local_root", "newton_root", "rational_fit", "resample", "root_jacobian",
    "root_uncertainty", "seed_estimate", "select_root", "sign_change_intervals", "slopes_ab",
    "window_indices",
]


@dataclasses.dataclass(frozen=True)
class EstimationData:
    """What every estimator receives (built by :func:`estimate_critical_pole`).

    Attributes
    ----------
    freq_hz : ndarray, shape (n,)
        Hz.
    y : ndarray, shape (n, 2, 2)
        Device MSD admittance, S.
    d : ndarray, shape (n,)
        D samples.
    grid : GridData
        Form of D and the grid side.
    noise_rel : float
        Relative noise on ``y``.
    candidates : ndarray of int
        Start sample indices for local root searches.
    uncertainty : ndarray, shape (n, 2, 2), or None
        Per-point relative errors of ``y`` (:mod:`apsam.noise`), used in place of
        ``noise_rel`` where given.
    """

    freq_hz: np.ndarray
    y: np.ndarray
    d: np.ndarray
    grid: GridData
    noise_rel: float
    candidates: np.ndarray
    uncertainty: np.ndarray | None = None


def _seed_method(method: str) -> Callable[[EstimationData], CriticalPole | None]:
    """The estimator running :func:`seed_estimate` with resampling ``method``."""

    def run(data: EstimationData) -> CriticalPole | None:
        est = seed_estimate(data.freq_hz, data.d, method)
        if est is None:
            return None
        return CriticalPole(est.zero.real, est.zero.imag, est.freq_hz, est.re_d, est.a, est.b,
                            method, None)
    return run


def _yfit(data: EstimationData) -> CriticalPole | None:
    """The ``"yfit"`` estimator: :func:`local_fit_estimate`, anchored on the local model's
    ``Im D = 0`` crossing (:func:`axis_anchor`)."""
    found = local_fit_estimate(data.freq_hz, data.y, data.d, grid=data.grid,
                               candidates=data.candidates, noise_rel=data.noise_rel,
                               uncertainty=data.uncertainty)
    if found is None:
        return None
    root, unc = found
    w, d_anchor, a, b = axis_anchor(root.model, root.zero.imag)
    return CriticalPole(float(root.zero.real), float(root.zero.imag), float(w / TWO_PI),
                        float(d_anchor.real), a, b, "yfit", unc)


#: Estimator name -> function of the prepared data (see :func:`estimate_critical_pole`).
ESTIMATORS: dict[str, Callable[[EstimationData], CriticalPole | None]] = {
    "linear": _seed_method("linear"),
    "cubic": _seed_method("cubic"),
    "lagrange": _seed_method("lagrange"),
    "yfit": _yfit,
}
DEFAULT = "yfit"


def estimate_critical_pole(device, grid, *, form: str = "admittance", estimator: str = DEFAULT,
                           d: np.ndarray | None = None, crossings: list[Crossing] | None = None,
                           noise_rel: float = 0.0, per_point: bool = False
                           ) -> CriticalPole | None:
    """Estimate the critical zero of D(s) (the closed loop's critical pole).

    Parameters
    ----------
    device : FrequencyResponse
        Device MSD response (an impedance is inverted), SI.
    grid : SeriesRLC, MeasuredGrid or similar
        Has ``impedance(freq_hz, f1_hz)``; ``impedance_at(s, f1_hz)`` (complex s, rad/s) is
        used when present, otherwise the grid's samples are fitted like the device's.
    form : {"admittance", "impedance"}
        Which D (see :mod:`apsam.determinant`).
    estimator : str
        A key of :data:`ESTIMATORS`.
    d : ndarray, shape (n,), optional
        D at ``device.freq_hz`` if already computed.
    crossings : list of Crossing, optional
        Axis crossings if already found (their intervals seed the "yfit" candidates).
    noise_rel : float
        Relative noise on the device entries, for the uncertainty (dimensionless, >= 0).
    per_point : bool
        Use the device's per-point errors (``device.uncertainty``, carried through the
        inversion of an impedance and the selection of finite samples) for the uncertainty
        in place of ``noise_rel``, when it has them.

    Returns
    -------
    CriticalPole or None
        None when no critical zero can be estimated.
    """
    _check_arguments(estimator, form, noise_rel)
    y = device if device.kind == "admittance" else device.inverted()
    if len(y) < 2:
        return None
    if d is None:
        d = determinant(y, grid, form)
    d = np.asarray(d, dtype=complex)
    if d.shape != y.freq_hz.shape:
        raise InputError(f"d has shape {d.shape}, expected {y.freq_hz.shape}")
    y, d, crossings = _finite_samples(y, d, crossings)
    if len(y) < 2:
        return None
    data = EstimationData(freq_hz=y.freq_hz, y=np.array(y.matrix), d=d,
                          grid=_grid_data(grid, y, form), noise_rel=float(noise_rel),
                          candidates=candidate_indices(y.freq_hz, d, crossings),
                          uncertainty=y.uncertainty if per_point else None)
    return ESTIMATORS[estimator](data)


def _check_arguments(estimator: str, form: str, noise_rel: float) -> None:
    """Raise :class:`InputError` for an unknown estimator or form, or a bad noise level."""
    if estimator not in ESTIMATORS:
        raise InputError(f"unknown critical-pole estimator {estimator!r}; choose from "
                         f"{', '.join(ESTIMATORS)}")
    if form not in FORMS:
        raise InputError(f"form must be 'admittance' or 'impedance', got {form!r}")
    if not (np.isfinite(noise_rel) and noise_rel >= 0):
        raise InputError(f"noise_rel must be a number >= 0, got {noise_rel!r}")


def _finite_samples(y, d: np.ndarray, crossings: list[Crossing] | None):
    """``(y, d, crossings)`` without the samples where D is not finite.

    A sample on an axis pole of D (infinite Z) is left out; the crossings then locate their
    interval by frequency (``interval = -1``), since the indices shift."""
    finite = np.isfinite(d)
    if finite.all():
        return y, d, crossings
    y, d = y.select(finite), d[finite]
    if crossings is not None:
        crossings = [dataclasses.replace(c, interval=-1) for c in crossings]
    return y, d, crossings


def _grid_data(grid, y, form: str) -> GridData:
    """The grid side of D at the device's samples: the exact impedance when the grid has
    ``impedance_at``, else its samples (fitted locally), and its known axis poles."""
    f1 = y.f1_hz
    exact = getattr(grid, "impedance_at", None)
    poles_hz = getattr(grid, "axis_poles_hz", lambda _: ())(f1)
    return GridData(
        form=form,
        z_at=None if exact is None else (lambda s: exact(s, f1)),
        z_samples=None if exact is not None else grid.impedance(y.freq_hz, f1),
        # Z's axis poles are poles of the admittance-form D only: in the impedance form
        # det(I + Z_DFIG Z^-1) tends to 1 there
        axis_poles_s=tuple(1j * TWO_PI * float(p) for p in poles_hz)
        if form == "admittance" else ())
