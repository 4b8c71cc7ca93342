"""The model route: a global rational model of the scan, closed with the grid, and the zeros
of D from its realisation, with their uncertainties.

The device scan is fitted in the dq frame by vector fitting with real coefficients
(:mod:`apsam.model.vector_fit`, order by :mod:`apsam.model.order`, proper or improper by
:mod:`apsam.model.improper`), moved to the MSD and realised with the grid
(:mod:`apsam.model.realisation`); the zeros of ``D = det(I + Z Y)`` are the finite
eigenvalues of the Rosenbrock pencil of ``Y + Y_grid``: a count from an eigenvalue problem,
independent of the samples' winding. Each zero carries an uncertainty from companion fits and
the fit's covariance (:mod:`apsam.model.covariance`). Derivation and measured cases:
``docs/method/global_model.md``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..determinant import d_noise_std, return_difference_det
from ..msd import msd_to_dq
from ..noise import d_noise_per_point, uncertainty_at
from .covariance import FitCovariance
from .improper import device_fit, per_point_inputs
from .order import SETTLE_ITERATIONS, WHITE_NOISE_MIN
from .realisation import (
    FAR_FACTOR,
    constant_term,
    grid_admittance_model,
    msd_model,
    negligible_direction,
    transmission_zeros,
)
from .vector_fit import StateSpace, fit_response

#: A stable zero within this fraction of a device pole's distance to the axis from that pole
#: is a doublet (:meth:`ModelRoute.is_doublet`): the pair nearly cancels in D.
DOUBLET_FRACTION = 0.25

TWO_PI = 2.0 * np.pi


@dataclasses.dataclass(frozen=True)
class ModelZero:
    """A zero of D from the model: ``zero`` (rad/s, stationary frame), its one-sigma
    ``uncertainty`` (real 1/s, imag rad/s) and whether its frequency lies in the data band."""

    zero: complex
    uncertainty: tuple[float, float]
    in_band: bool

    #: Significance of a zero's side of the axis, ``|sigma| > SIGNIFICANCE * uncertainty``:
    #: the verdict's one 3-sigma rule (:attr:`significant`;
    # :data:`apsam.verdict.evidence.SIGNIFICANCE`
    #: is to be this number, evidence importing this module and not the other way round).
    SIGNIFICANCE = 3.0  # no annotation: a class constant, not a dataclass field

    @property
    def freq_hz(self) -> float:
        return float(self.zero.imag / TWO_PI)

    @property
    def significant(self) -> bool:
        """Whether the zero's side of the axis is significant: ``|sigma| >``
        :data:`SIGNIFICANCE` times its real uncertainty."""
        return bool(abs(self.zero.real) > self.SIGNIFICANCE * self.uncertainty[0])

    @property
    def damping_ratio(self) -> float:
        """``-sigma / |z|`` (stationary frame): the share of the zero's distance from the
        origin that is damping; negative for an RHP zero."""
        return float(-self.zero.real / max(abs(self.zero), 1e-300))

    def to_json(self) -> dict:
        return {"real": float(self.zero.real), "imag": float(self.zero.imag),
                "freq_hz": self.freq_hz,
                "uncertainty": {"real": float(self.uncertainty[0]),
                                "imag": float(self.uncertainty[1])},
                "significant": self.significant}


@dataclasses.dataclass(frozen=True)
class ModelRoute:
    """Result of the model route.

    Attributes
    ----------
    order : int
        Poles of the device fit (per input column).
    fit_residual : float
        Relative RMS residual of that fit.
    noise_rel : float
        The noise level the fit was judged against.
    converged : bool
        The fit reached the noise level (:data:`apsam.model.order.RESIDUAL_TARGET`);
        otherwise the model is reported but not relied on.
    zeros : tuple of ModelZero
        Every finite zero of D, rightmost first.
    device_poles : ndarray
        Poles of the fitted device admittance in the MSD (rad/s).
    band_hz : tuple of float
        The data's frequency range.
    device : StateSpace
        The fitted device admittance, MSD (S).
    z_at : callable
        Grid MSD impedance at complex s (rad/s), ``(n,) -> (n, 2, 2)`` ohm.
    f1_hz : float
        Fundamental, Hz.
    higher_rhp_zeros : tuple of complex
        RHP zeros (rad/s) of a fit two poles richer than the accepted one, which fits the
        data as well: what the data do not exclude (:func:`apsam.verdict.evidence.beyond_range`
        looks at those past the data's ends).
    improper : bool
        The device model has the ``s E`` term (:func:`apsam.model.improper.device_fit`): ``Y`` grows
        like ``s``
        (a shunt capacitor at the terminals), and ``D ~ c s^4`` on an inductive grid.
    form_choice : str
        Why the model is proper or improper, in words (empty when the data do not grow).
    fitted : StateSpace or None
        The accepted fit itself in the MSD, every residue direction kept: what the data are
        compared with (:mod:`apsam.verdict.misfit`, :func:`apsam.verdict.evidence.end_misfit`).
        ``device``
        drops the directions below the noise (:func:`minimal_realisation`), each negligible
        at every sample but together a smooth offset that averaging over many samples sees.
    """

    order: int
    fit_residual: float
    noise_rel: float
    converged: bool
    zeros: tuple[ModelZero, ...]
    device_poles: np.ndarray
    band_hz: tuple[float, float]
    device: StateSpace
    z_at: object
    f1_hz: float = 50.0
    higher_rhp_zeros: tuple[complex, ...] = ()
    fitted: StateSpace | None = None
    improper: bool = False
    form_choice: str = ""
    noise_freq_hz: np.ndarray | None = None
    noise_sample_rel: np.ndarray | None = None

    @property
    def per_point(self) -> bool:
        """The fit was judged against per-point errors (:mod:`apsam.noise`)."""
        return self.noise_sample_rel is not None

    def noise_at(self, freq_hz) -> np.ndarray:
        """Relative noise level of the data at ``freq_hz`` (Hz): the per-sample level
        (:func:`apsam.response.sample_level`, linear between samples) where the data carry
        per-point errors, else ``noise_rel`` everywhere. Shape of ``freq_hz``."""
        f = np.asarray(freq_hz, dtype=float)
        if self.noise_sample_rel is None:
            return np.full(f.shape, float(self.noise_rel))
        return np.interp(f, self.noise_freq_hz, self.noise_sample_rel)

    def noise_scale(self, freq_hz) -> np.ndarray:
        """``noise_at(freq_hz) / noise_rel``: how much larger the noise is at each frequency
        than the one level (ones without per-point errors); a residual divided by it has
        the same noise everywhere."""
        if self.noise_sample_rel is None:
            return np.ones(np.shape(freq_hz))
        return self.noise_at(freq_hz) / max(float(self.noise_rel), 1e-300)

    def determinant(self, freq_hz: np.ndarray) -> np.ndarray:
        """The model's ``D(jw) = det(I + Z Y)`` at ``freq_hz`` (Hz)."""
        s = 1j * TWO_PI * np.asarray(freq_hz, dtype=float)
        return return_difference_det(self.z_at(s), self.device.transfer(s))

    @property
    def rhp_zeros(self) -> int:
        return int(sum(z.zero.real > 0 for z in self.zeros))

    @property
    def critical(self) -> ModelZero | None:
        """The rightmost zero in the data band, stable doublets left out: a stable zero next to
        a pole of the device model (:meth:`is_doublet`) is the device's own mode,
        which the grid hardly moves (and whose damping the fit places poorly), not the mode
        of the interaction the criterion is about."""
        return self.rightmost_zero(doublets=False)

    def rightmost_zero(self, *, doublets: bool) -> ModelZero | None:
        """The rightmost zero in the data band (the member of its MSD mirror pair above f1);
        with ``doublets``, a stable doublet counts when the fit reached its noise target and
        the doublet's side of the axis is significant (three of its uncertainties). A fit short
        of its target places its lightly damped poles and their doublets poorly (Z-tool's scan
        at 0 %: a pair -0.206 beside a fitted pole -0.192 at 53.6 Hz that the linearised VSC
        model does not have; its rightmost mode is -15.1 at 53.9 Hz)."""
        sure_doublets = doublets and self.converged
        best = next((z for z in self.zeros if z.in_band and (
            not self.is_doublet(z) or (sure_doublets and z.significant))), None)
        if best is None:
            return None
        # a real device's zeros come in MSD mirror pairs sigma + j w, sigma + j(2 w1 - w):
        # report the member above f1 (as the seed does), whichever rounding put first
        w_mirror = 2.0 * TWO_PI * self.f1_hz - best.zero.imag
        for z in self.zeros:
            if abs(z.zero.real - best.zero.real) <= 1e-6 * max(1.0, abs(best.zero.real)) \
                    and abs(z.zero.imag - w_mirror) <= 1e-6 * max(1.0, abs(w_mirror)) \
                    and z.zero.imag > best.zero.imag and z.in_band:
                return z
        return best

    def is_doublet(self, zero: ModelZero) -> bool:
        """A stable zero within ``DOUBLET_FRACTION`` of a device-model pole's distance to the
        axis from that pole: the pair nearly cancels in D and turns the path by much less than
        the zero alone."""
        if zero.zero.real > 0 or self.device_poles.size == 0:
            return False
        p = self.device_poles[np.argmin(np.abs(self.device_poles - zero.zero))]
        return bool(abs(p - zero.zero) < DOUBLET_FRACTION * abs(p.real))

    def to_json(self) -> dict:
        crit = self.critical
        return {"order": int(self.order), "fit_residual": float(self.fit_residual),
                "noise_rel": float(self.noise_rel), "converged": bool(self.converged),
                "rhp_zeros": self.rhp_zeros,
                "critical_pole": None if crit is None else crit.to_json(),
                "zeros_in_band": [z.to_json() for z in self.zeros
                                  if z.in_band and z.zero.real > -50.0],
                **({"improper": True, "form_choice": self.form_choice} if self.improper
                   else {}),
                **({"noise_model": "per-point"} if self.per_point else {})}


def _mutual_partner(zeros: np.ndarray, other: np.ndarray, i: int) -> complex | None:
    """The companion's zero matched to ``zeros[i]``: nearest to it and it nearest back."""
    if other.size == 0:
        return None
    j = int(np.argmin(np.abs(other - zeros[i])))
    if int(np.argmin(np.abs(zeros - other[j]))) != i:
        return None
    return complex(other[j])


def _zero_uncertainties(zeros, others, dev, z_at, level, cov, f1_hz, per_point=None):
    """(real, imag) one-sigma uncertainty per zero (module docstring). ``others`` are the
    zeros of the companion and of the richer fit; ``level`` is the larger of the noise and
    the fit residual (the model's own error acts as noise); ``cov`` the fit's
    :class:`apsam.model.covariance.FitCovariance`. ``per_point``: ``(freq_hz, u, inflate)``
    for data with per-point errors: D's noise at the zero's frequency is then from the
    entries' own levels there (:func:`apsam.noise.uncertainty_at`), times ``inflate`` (the
    fit residual over the noise, when above 1)."""
    out = []
    for i, z in enumerate(zeros):
        dz = 0j
        for other in others:
            partner = _mutual_partner(zeros, other, i)
            if partner is not None:
                d = partner - z
                dz = complex(max(abs(dz.real), abs(d.real)), max(abs(dz.imag), abs(d.imag)))
        s_axis = np.array([1j * z.imag])
        if per_point is None:
            std = level * d_noise_std(z_at(s_axis), dev.transfer(s_axis), "admittance")[0]
        else:
            f_u, u, inflate = per_point
            u_z = uncertainty_at(f_u, u, z.imag / TWO_PI)
            std = inflate * d_noise_per_point(z_at(s_axis), dev.transfer(s_axis),
                                              "admittance", u_z)[0]
        h = 1e-6 * max(abs(z), 1.0)
        dd = (_det_at(dev, z_at, z + h) - _det_at(dev, z_at, z - h)) / (2 * h)
        u_n = std / abs(dd) if dd != 0 and np.isfinite(dd) else np.inf
        c_re, c_im = cov.zero_std(complex(z), f1_hz, dev.transfer, z_at, dd)
        out.append((float(np.hypot(dz.real, max(u_n, c_re))),
                    float(np.hypot(dz.imag, max(u_n, c_im)))))
    return out


def _det_at(dev: StateSpace, z_at, s: complex) -> complex:
    at = np.array([s])
    return complex(return_difference_det(z_at(at), dev.transfer(at))[0])


def _finite_part(zeros: np.ndarray, f1_hz: float, far: float) -> np.ndarray:
    """The zeros within ``far`` (rad/s) of ``j w1``, the centre of the MSD band: farther ones
    are the zeros at infinity of a strictly proper ``Y + Y_grid`` (an inductive device on an
    inductive grid), made finite by the fit's small constant term, on either side of the
    axis. The winding treats infinity through its closure (``D ~ c s^k``); so does this."""
    return zeros[np.abs(zeros - 1j * TWO_PI * f1_hz) <= far]


def _distinct(values: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """``values`` without repeats (a pole with a rank-two residue has two states)."""
    out: list[complex] = []
    for v in values:
        if all(abs(v - w) > rtol * max(abs(v), 1.0) for w in out):
            out.append(complex(v))
    return np.array(out)


def _grid_impedance_at(grid, grid_y, f1_hz: float):
    """``s -> Z_grid(s)`` (MSD, ohm, complex stationary-frame ``s`` in rad/s): the grid's own
    ``impedance_at`` where it has one (exact), else the inverse of its fitted admittance
    model ``grid_y``."""
    exact = getattr(grid, "impedance_at", None)
    if exact is not None:
        def z_at(s):
            return exact(s, f1_hz)
    else:
        def z_at(s):
            return np.linalg.inv(grid_y.transfer(s))
    return z_at


def model_route(freq_hz: np.ndarray, y_msd: np.ndarray, f1_hz: float, grid,
                noise_rel: float, uncertainty: np.ndarray | None = None) -> ModelRoute:
    """Fit the device scan, close it with the grid and find the zeros of D.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Hz, strictly increasing (the mirror-completed data; not at the grid's axis poles).
    y_msd : ndarray, shape (n, 2, 2)
        Device MSD admittance, S.
    f1_hz : float
        Fundamental, Hz.
    grid : SeriesRLC, MeasuredGrid or similar
        ``r_ohm``, ``l_h``, ``c_f`` for the exact series branch; otherwise its
        ``impedance(freq_hz, f1_hz)`` samples are fitted.
    noise_rel : float
        Noise level of the scan (:mod:`apsam.noise`), the order target; with
        ``uncertainty``, its reference level (:func:`apsam.noise.reference_level`).
    uncertainty : ndarray, shape (n, 2, 2), optional
        Per-point relative errors of ``y_msd``: the fit is weighted by them
        (:func:`apsam.noise.fit_weights`), the residue directions below them dropped sample by
        sample, and the zeros' noise term taken from them at each zero's frequency.

    Returns
    -------
    ModelRoute
    """
    f = np.asarray(freq_hz, dtype=float)
    weight, rho, level = per_point_inputs(y_msd, uncertainty, noise_rel)
    (best, companion, converged), improper, choice = device_fit(f, y_msd, f1_hz, noise_rel,
                                                                weight=weight)
    s_dq = 1j * TWO_PI * (f - f1_hz)
    h_dq = msd_to_dq(np.asarray(y_msd, dtype=complex))
    negligible = negligible_direction(s_dq, h_dq, level)
    constant = constant_term(s_dq, h_dq, level)
    dev = msd_model(best, f1_hz, negligible, constant)
    grid_y = grid_admittance_model(grid, f, f1_hz, noise_rel)
    far = FAR_FACTOR * max(abs(f[0] - f1_hz), abs(f[-1] - f1_hz)) * TWO_PI

    def zeros_of(device):
        return _finite_part(transmission_zeros(device + grid_y), f1_hz, far)

    zeros = zeros_of(dev)
    other = zeros_of(msd_model(companion, f1_hz, negligible, constant))
    z_at = _grid_impedance_at(grid, grid_y, f1_hz)
    zeros = zeros[np.argsort(-zeros.real, kind="stable")]
    # settled on a noisy scan as the accepted fit is; not on exact data, whose two extra
    # poles have nothing to fit and wander the longer they relocate (an exact 6-state
    # device: its zero at f1 moved by 8 1/s in a settled 8-pole fit)
    settle = converged and noise_rel >= WHITE_NOISE_MIN
    richer = fit_response(s_dq, h_dq, best.n_poles + 2, improper=improper,
                          max_iterations=SETTLE_ITERATIONS if settle else None, weight=weight)
    higher = zeros_of(msd_model(richer, f1_hz, negligible, constant))
    per_point = None if uncertainty is None else (
        f, uncertainty, max(1.0, best.rms_rel / max(noise_rel, 1e-300)))
    unc = _zero_uncertainties(zeros, [other, higher], dev, z_at, max(noise_rel, best.rms_rel),
                              FitCovariance(s_dq, h_dq, best, noise_rel, weight),
                              float(f1_hz), per_point)
    lo, hi = float(f[0]), float(f[-1])
    items = tuple(ModelZero(complex(z), u, bool(lo <= z.imag / TWO_PI <= hi))
                  for z, u in zip(zeros, unc, strict=True))
    return ModelRoute(order=best.n_poles, fit_residual=best.rms_rel, noise_rel=float(noise_rel),
                      converged=converged, zeros=items,
                      device_poles=_distinct(np.linalg.eigvals(dev.a)) if dev.a.size
                      else np.zeros(0),
                      band_hz=(lo, hi), device=dev, z_at=z_at, f1_hz=float(f1_hz),
                      higher_rhp_zeros=tuple(complex(z) for z in higher if z.real > 0),
                      fitted=msd_model(best, f1_hz), improper=improper, form_choice=choice,
                      noise_freq_hz=None if rho is None else f, noise_sample_rel=rho)
