"""How well the data determine a fitted model's zeros: the least-squares covariance of the
fit, carried to the zeros of D to first order.

:class:`FitCovariance` holds ``s^2 (J^T J)^-1`` of the vector fit's parameters (poles,
residues, ``D`` and ``E`` entries) at the samples, ``s`` the larger of the fit's residual and
the noise; :meth:`FitCovariance.zero_std` carries it to a zero of ``det(I + Z Y)``. Unlike
the noise of D at the zero's frequency, it knows where the samples are (a zero between
samples, in the gap at f1 or past the data's ends is fixed only through the model's shape at
the samples around it). Derivation and measured cases: ``docs/method/global_model.md``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..msd import A_MSD, A_MSD_INV
from .vector_fit import VectorFit

#: Diagonal entries of the Jacobian's triangular factor below this fraction of the largest
#: are raised to it (a direction the data do not determine: a very large, finite variance).
RCOND = 1e-13


def model_derivatives(s: np.ndarray, fit: VectorFit) -> np.ndarray:
    """``dH/dtheta`` of a real dq-frame fit at complex ``s`` (rad/s), shape
    ``(len(s), n_theta, p * m)`` (module docstring for ``theta``)."""
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    ne = fit.residues[0].size if len(fit.residues) else fit.model.d.size
    eye = np.eye(ne)
    cols = []
    for p, r in zip(fit.poles, fit.residues, strict=True):
        r = np.asarray(r).reshape(-1)
        if p.imag == 0:
            g = 1.0 / (s - p.real)
            cols.append(g[:, None] ** 2 * r[None, :])
            cols.extend(g[:, None] * eye[e][None, :] for e in range(ne))
            continue
        g1, g2 = 1.0 / (s - p), 1.0 / (s - np.conj(p))
        a1, a2 = g1[:, None] ** 2 * r[None, :], g2[:, None] ** 2 * np.conj(r)[None, :]
        cols.append(a1 + a2)
        cols.append(1j * (a1 - a2))
        cols.extend((g1 + g2)[:, None] * eye[e][None, :] for e in range(ne))
        cols.extend((1j * (g1 - g2))[:, None] * eye[e][None, :] for e in range(ne))
    cols.extend(np.ones((s.size, 1)) * eye[e][None, :] for e in range(ne))
    if fit.model.e is not None:
        # an improper fit's s E term: its entries are parameters too
        cols.extend(s[:, None] * eye[e][None, :] for e in range(ne))
    return np.stack(cols, axis=1).astype(complex)


def _model_values(s: np.ndarray, fit: VectorFit) -> np.ndarray:
    """``H(s)`` of the fit from its poles and residues, shape ``(len(s), p * m)``."""
    out = np.broadcast_to(fit.model.d.reshape(-1), (s.size, fit.model.d.size)).astype(complex)
    if fit.model.e is not None:
        out = out + s[:, None] * fit.model.e.reshape(-1)[None, :]
    for p, r in zip(fit.poles, fit.residues, strict=True):
        r = np.asarray(r).reshape(-1)
        out = out + (1.0 / (s - p))[:, None] * r[None, :]
        if p.imag != 0:
            out = out + (1.0 / (s - np.conj(p)))[:, None] * np.conj(r)[None, :]
    return out


def _mirror_share(s: np.ndarray, h: np.ndarray) -> float:
    """Fraction of the samples that are exact mirror images of others (module docstring)."""
    w = s.imag
    order = np.argsort(w)
    ws = w[order]
    j = np.clip(np.searchsorted(ws, -w), 0, w.size - 1)
    partner = order[j]
    same_f = np.abs(ws[j] + w) <= 1e-9 * np.maximum(np.abs(w), 1.0)
    same_h = np.all(np.abs(h[partner] - np.conj(h)) <= 1e-12 * np.maximum(
        np.abs(h), 1e-300), axis=1)
    dup = same_f & same_h & (np.abs(w) > 0)
    return float(dup.mean()) / 2.0


class FitCovariance:
    """The parameter covariance of a fit to given samples (module docstring).

    Parameters
    ----------
    s : ndarray, shape (k,)
        dq-frame ``j w`` of the samples (rad/s).
    h : ndarray, shape (k, p, m)
        The samples fitted.
    fit : VectorFit
        The fit (default relative weights ``1 / ||h_k||``, as :func:`fit_response` uses).
    noise_rel : float
        Declared or estimated relative noise (:mod:`apsam.noise`); with ``weight``, the size
        of every sample's weighted error.
    weight : ndarray, shape (k,), optional
        The fit's weights (default relative ``1 / ||h_k||``); :func:`apsam.noise.fit_weights`
        for per-point errors, which make the weighted error ``noise_rel`` at every sample.
    """

    def __init__(self, s: np.ndarray, h: np.ndarray, fit: VectorFit, noise_rel: float,
                 weight: np.ndarray | None = None):
        s = np.asarray(s, dtype=complex)
        flat = np.asarray(h, dtype=complex).reshape(s.size, -1)
        if weight is None:
            weight = 1.0 / np.maximum(np.linalg.norm(flat, axis=1), 1e-300)
        self.fit = fit
        jac = model_derivatives(s, fit) * weight[:, None, None]
        jac = np.swapaxes(jac, 1, 2).reshape(-1, jac.shape[1])
        jac = np.concatenate([jac.real, jac.imag], axis=0)
        resid = (_model_values(s, fit) - flat) * weight[:, None]
        n_obs, n_par = jac.shape
        s2_fit = float(np.sum(np.abs(resid) ** 2)) / max(n_obs - n_par, 1)
        # relative noise of RMS noise_rel per entry: a weighted sample's error vector has the
        # norm noise_rel, spread over its 2 p m real components
        s2_noise = noise_rel ** 2 / (2 * flat.shape[1])
        inflate = 1.0 / max(1.0 - _mirror_share(s, flat), 0.5)
        self.sigma = float(np.sqrt(max(s2_fit, s2_noise) * inflate))
        self.scale = np.linalg.norm(jac, axis=0)
        self.scale[self.scale == 0] = 1.0
        r = scipy.linalg.qr(jac / self.scale, mode="r")[0][:n_par]
        diag = np.abs(np.diag(r))
        floor = RCOND * max(float(diag.max()), 1e-300)
        fix = diag < floor
        r[np.flatnonzero(fix), np.flatnonzero(fix)] = floor
        self.r = r

    def std(self, grad: np.ndarray) -> float:
        """Standard deviation of ``grad . dtheta`` (``grad`` real, ``(n_theta,)``)."""
        v = scipy.linalg.solve_triangular(self.r, grad / self.scale, trans="T")
        return float(self.sigma * np.linalg.norm(v))

    def zero_gradient(self, z: complex, f1_hz: float, y_msd_at, z_at, d_prime: complex
                      ) -> np.ndarray | None:
        """``dz/dtheta`` (complex, ``(n_theta,)``) of a zero ``z`` (rad/s, MSD) of
        ``F = det(I + Z Y)``; ``y_msd_at`` and ``z_at`` give the device model's MSD
        admittance and the grid's impedance at complex ``s``, ``d_prime = F'(z)``. None when
        ``F'(z)`` is zero or not finite."""
        if d_prime == 0 or not np.isfinite(d_prime):
            return None
        s = np.array([complex(z)])
        s_dq = s - 2j * np.pi * f1_hz
        dh = model_derivatives(s_dq, self.fit)[0]                  # (n_theta, 4)
        dy = A_MSD[None] @ dh.reshape(-1, 2, 2) @ A_MSD_INV[None]  # (n_theta, 2, 2)
        zz = z_at(s)[0]
        m = np.eye(2) + zz @ y_msd_at(s)[0]
        adj = np.array([[m[1, 1], -m[0, 1]], [-m[1, 0], m[0, 0]]])
        df = np.einsum("ij,tji->t", adj @ zz, dy)                  # tr(adj(M) Z dY)
        return -df / d_prime

    def zero_std(self, z: complex, f1_hz: float, y_msd_at, z_at, d_prime: complex
                 ) -> tuple[float, float]:
        """(real, imag) standard deviation of a zero ``z`` (arguments as
        :meth:`zero_gradient`)."""
        dz = self.zero_gradient(z, f1_hz, y_msd_at, z_at, d_prime)
        if dz is None:
            return np.inf, np.inf
        return self.std(dz.real), self.std(dz.imag)
