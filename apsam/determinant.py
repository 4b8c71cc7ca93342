"""The determinant of the return difference matrix, D(jw) (seed eq. for D and Appendix B).

* admittance form: ``D = det(I + Z_grid Y_DFIG)`` (the seed's main form);
* impedance form:  ``D = det(I + Z_DFIG Y_grid)`` with ``Z_DFIG = Y_DFIG^-1``,
  ``Y_grid = Z_grid^-1`` (seed Appendix B).

The two differ by the factor ``det(Z_grid Y_DFIG)``, which has no RHP zeros or poles for a
passive grid and a self-stable, minimum-phase device, so they have the same RHP zeros.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .response import FrequencyResponse, invert_matrix

FORMS = ("admittance", "impedance")


def det2(m: np.ndarray) -> np.ndarray:
    """Determinants of a stack of 2x2 matrices, ``(..., 2, 2) -> (...)``."""
    return m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]


def return_difference_det(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """``det(I + first @ second)`` for stacks of 2x2 matrices, ``(n, 2, 2) -> (n,)``.

    The four entries of ``I + first @ second`` written out: the same sums as the matrix
    product, without its per-call set-up (the critical-pole search evaluates D at one to
    three points at a time, ~1e5 times per noisy scan)."""
    a = np.asarray(first)
    b = np.asarray(second)
    a00, a01, a10, a11 = a[..., 0, 0], a[..., 0, 1], a[..., 1, 0], a[..., 1, 1]
    b00, b01, b10, b11 = b[..., 0, 0], b[..., 0, 1], b[..., 1, 0], b[..., 1, 1]
    m00 = 1.0 + (a00 * b00 + a01 * b10)
    m01 = a00 * b01 + a01 * b11
    m10 = a10 * b00 + a11 * b10
    m11 = 1.0 + (a10 * b01 + a11 * b11)
    return m00 * m11 - m01 * m10


def determinant_from_matrices(z_grid: np.ndarray, y_dfig: np.ndarray,
                              form: str = "admittance") -> np.ndarray:
    """D(jw) from sampled MSD matrices of the grid impedance and the device admittance.

    Parameters
    ----------
    z_grid : ndarray, shape (n, 2, 2)
        Grid impedance, ohm.
    y_dfig : ndarray, shape (n, 2, 2)
        Device admittance, S (current into the device).
    form : {"admittance", "impedance"}
    """
    if form == "admittance":
        return return_difference_det(z_grid, y_dfig)
    if form == "impedance":
        return return_difference_det(invert_matrix(y_dfig), invert_matrix(z_grid))
    raise InputError(f"form must be 'admittance' or 'impedance', got {form!r}")


def determinant(device: FrequencyResponse, grid, form: str = "admittance") -> np.ndarray:
    """D(jw) at the device's frequencies.

    Parameters
    ----------
    device : FrequencyResponse
        The device's admittance (an impedance is inverted first).
    grid : object with ``impedance(freq_hz, f1_hz) -> (n, 2, 2)``
        E.g. :class:`apsam.grid.SeriesRLC` or :class:`apsam.grid.MeasuredGrid`.
    form : {"admittance", "impedance"}
    """
    y = device if device.kind == "admittance" else device.inverted()
    z = grid.impedance(y.freq_hz, y.f1_hz)
    return determinant_from_matrices(z, y.matrix, form)


def axis_pole_factor(freq_hz: np.ndarray, poles_hz, alphas) -> np.ndarray:
    """``prod_p (jw - j w_p) / (jw - j w_p + alpha_p)`` at ``freq_hz`` (Hz), dimensionless."""
    s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
    out = np.ones(s.shape, dtype=complex)
    for fp, alpha in zip(poles_hz, alphas, strict=True):
        sp = 2j * np.pi * fp
        out = out * (s - sp) / (s - sp + alpha)
    return out


def adj2(m: np.ndarray) -> np.ndarray:
    """Adjugate of a stack of 2x2 matrices (``adj(M) = det(M) M^-1``, also when singular)."""
    out = np.empty_like(m)
    out[:, 0, 0], out[:, 1, 1] = m[:, 1, 1], m[:, 0, 0]
    out[:, 0, 1], out[:, 1, 0] = -m[:, 0, 1], -m[:, 1, 0]
    return out


def d_noise_std(z_grid: np.ndarray, y_dfig: np.ndarray, form: str,
                uncertainty: np.ndarray | None = None) -> np.ndarray:
    """Standard deviation of D per unit relative noise on the device admittance (first order).

    With independent circular noise of relative standard deviation 1 on each entry of
    ``Y_DFIG``, ``dD = sum_ij G_ij Y_ij eps_ij`` and ``std(D) = sqrt(sum_ij |G_ij Y_ij|^2)``,
    ``G = dD/dY``:

    * admittance form, ``F = I + Z Y``: ``dD = tr(adj(F) Z dY)``, ``G = (adj(F) Z)^T``;
    * impedance form, ``F = I + Y^-1 Z^-1``: ``d(Y^-1) = -Y^-1 dY Y^-1`` gives
      ``G = -(Y^-1 Z^-1 adj(F) Y^-1)^T``.

    Parameters
    ----------
    z_grid, y_dfig : ndarray, shape (n, 2, 2)
        Ohm and siemens.
    form : {"admittance", "impedance"}
    uncertainty : ndarray, shape (n, 2, 2), optional
        Per-entry relative error levels ``u_ij`` (the data's own bars); each entry's term is
        weighted by its level, ``sqrt(sum_ij |G_ij Y_ij u_ij|^2)`` (independent entries),
        which is then D's standard deviation itself rather than per unit noise.
    """
    z, y = np.asarray(z_grid), np.asarray(y_dfig)
    if form == "admittance":
        g = np.swapaxes(adj2(np.eye(2)[None] + z @ y) @ z, 1, 2)
    else:
        zd, yg = invert_matrix(y), invert_matrix(z)
        g = -np.swapaxes(zd @ yg @ adj2(np.eye(2)[None] + zd @ yg) @ zd, 1, 2)
    gy = g * y if uncertainty is None else g * y * uncertainty
    return np.sqrt(np.sum(np.abs(gy) ** 2, axis=(1, 2)))
