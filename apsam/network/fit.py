"""Each device scan's global model, as the single-port model route makes it.

The scan is fitted in the dq frame by :func:`apsam.model.improper.device_fit` (order by
the noise, proper or with ``s E``) and realised minimally in the MSD by
:func:`apsam.model.realisation.msd_model`, with the residue directions below the noise and
the far poles' constant terms handled as in :func:`apsam.model.route.model_route`. The
companion fit (same order, other start) is realised the same way: the zeros' spread
between the two is part of their uncertainty (:mod:`.assess`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..model.improper import device_fit, per_point_inputs
from ..model.realisation import constant_term, msd_model, negligible_direction
from ..model.vector_fit import StateSpace
from ..msd import msd_to_dq

TWO_PI = 2.0 * np.pi


@dataclasses.dataclass(frozen=True)
class DeviceModel:
    """One scan's model: ``model`` and ``companion`` (MSD state spaces of one unit, S),
    ``order`` (poles), ``fit_residual`` (relative RMS), ``converged`` (reached the noise
    target), ``improper`` (has ``s E``), ``poles`` (of ``model``, rad/s)."""

    model: StateSpace
    companion: StateSpace
    order: int
    fit_residual: float
    converged: bool
    improper: bool
    poles: np.ndarray

    def to_json(self) -> dict:
        return {"order": int(self.order), "fit_residual": float(self.fit_residual),
                "converged": bool(self.converged), "improper": bool(self.improper)}


def _distinct(values: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    out: list[complex] = []
    for v in values:
        if all(abs(v - w) > rtol * max(abs(v), 1.0) for w in out):
            out.append(complex(v))
    return np.array(out, dtype=complex)


def fit_device_model(freq_hz: np.ndarray, y_msd: np.ndarray, f1_hz: float,
                     noise_rel: float, uncertainty: np.ndarray | None = None) -> DeviceModel:
    """The global model of one scan (module docstring).

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Hz, strictly increasing (mirror-completed).
    y_msd : ndarray, shape (n, 2, 2)
        One unit's MSD admittance, S.
    f1_hz : float
        Fundamental, Hz.
    noise_rel : float
        The scan's relative noise level (:mod:`apsam.noise`), the order's target; with
        ``uncertainty``, its reference level (:func:`apsam.noise.reference_level`).
    uncertainty : ndarray, shape (n, 2, 2), optional
        Per-point relative errors of ``y_msd``: the fit weighted by them and the residue
        directions below them dropped sample by sample, as the single port's model route
        (:func:`apsam.model.route.model_route`).
    """
    f = np.asarray(freq_hz, dtype=float)
    weight, _, level = per_point_inputs(y_msd, uncertainty, noise_rel)
    (best, companion, converged), improper, _ = device_fit(f, y_msd, f1_hz, noise_rel,
                                                           weight=weight)
    s_dq = 1j * TWO_PI * (f - f1_hz)
    h_dq = msd_to_dq(np.asarray(y_msd, dtype=complex))
    negligible = negligible_direction(s_dq, h_dq, level)
    constant = constant_term(s_dq, h_dq, level)
    dev = msd_model(best, f1_hz, negligible, constant)
    comp = msd_model(companion, f1_hz, negligible, constant)
    poles = _distinct(np.linalg.eigvals(dev.a)) if dev.a.size else np.zeros(0, dtype=complex)
    return DeviceModel(dev, comp, int(best.n_poles), float(best.rms_rel), bool(converged),
                       bool(improper), poles)
