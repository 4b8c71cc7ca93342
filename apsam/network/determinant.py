"""The n-port return difference determinant ``D = det(I + Z_net Y_dev)``.

``Y_dev = blockdiag(count_i Y_i)``, ``Y_i`` the 2x2 MSD admittance of one unit of port
``i`` (S, current into the device), ``Z_net`` the network's MSD impedance at the ports
(ohm, layout ``[p1+, p1-, ...]``, :mod:`.description`). For one port this is
:func:`apsam.determinant.determinant_from_matrices`' admittance form, bit for bit (the same
function is called). Its first-order noise (:func:`network_noise_std`) is that of
:func:`apsam.determinant.d_noise_std` on every device block.
"""

from __future__ import annotations

import numpy as np

from ..determinant import return_difference_det
from ..errors import InputError


def device_blocks(admittances, counts) -> np.ndarray:
    """``blockdiag(count_i Y_i)`` over frequencies, ``(n, 2p, 2p)`` S.

    Parameters
    ----------
    admittances : sequence of ndarray, each (n, 2, 2)
        One unit's MSD admittance per port, S.
    counts : sequence of int
        Units per port.
    """
    ys = [np.asarray(y, dtype=complex) for y in admittances]
    if len(ys) != len(counts) or not ys:
        raise InputError(f"{len(ys)} device admittances for {len(counts)} ports")
    n = ys[0].shape[0]
    if any(y.shape != (n, 2, 2) for y in ys):
        raise InputError("every device admittance must be (n, 2, 2) on the same frequencies")
    out = np.zeros((n, 2 * len(ys), 2 * len(ys)), dtype=complex)
    for k, (y, c) in enumerate(zip(ys, counts, strict=True)):
        out[:, 2 * k:2 * k + 2, 2 * k:2 * k + 2] = y if c == 1 else c * y
    return out


def network_determinant(z_net: np.ndarray, admittances, counts) -> np.ndarray:
    """``D = det(I + Z_net blockdiag(count_i Y_i))`` per frequency, ``(n,)``.

    Parameters
    ----------
    z_net : ndarray, shape (n, 2p, 2p)
        Network MSD impedance at the ports, ohm.
    admittances, counts : as :func:`device_blocks`
    """
    z = np.asarray(z_net, dtype=complex)
    y = device_blocks(admittances, counts)
    if z.shape != y.shape:
        raise InputError(f"Z_net has shape {z.shape}, the devices {y.shape}")
    if z.shape[1] == 2:
        # one port: the single-port function itself (bit for bit)
        return return_difference_det(z, y)
    return np.linalg.det(np.eye(z.shape[1])[None] + z @ y)


def network_noise_std(z_net: np.ndarray, admittances, counts, levels=None) -> np.ndarray:
    """Standard deviation of D for relative noise ``levels[i]`` (default 1) on every entry
    of port ``i``'s admittance (first order, independent circular noise per entry of each
    scan), ``(n,)``; a port's level is one number or per sample and entry, ``(n, 2, 2)``
    (a scan's per-point errors).

    ``dD = tr(adj(F) Z dY)``, ``F = I + Z Y``; with ``dY_i = count_i Y_i * eps`` per entry,
    ``std(D) = sqrt(sum over the device blocks |G_jk Y_jk|^2)``, ``G = (adj(F) Z)^T``
    (:func:`apsam.determinant.d_noise_std` for one port). ``adj(F) = det(F) F^-1`` is taken
    from the SVD so that it stays finite where ``F`` is singular (D through the origin).
    """
    z = np.asarray(z_net, dtype=complex)
    y = device_blocks(admittances, counts)
    f = np.eye(z.shape[1])[None] + z @ y
    u, sv, vh = np.linalg.svd(f)
    # adj(F) = det(F) V diag(1/sv) U^H = det(U) det(V^H) prod(sv) V diag(1/sv) U^H: the
    # product over the other singular values, finite when one vanishes
    phase = np.linalg.det(u) * np.linalg.det(vh)
    m = sv.shape[1]
    others = np.empty_like(sv)
    for k in range(m):
        others[:, k] = np.prod(np.delete(sv, k, axis=1), axis=1)
    adj = phase[:, None, None] * (np.conj(np.swapaxes(vh, 1, 2)) * others[:, None, :]) \
        @ np.conj(np.swapaxes(u, 1, 2))
    g = np.swapaxes(adj @ z, 1, 2)
    total = np.zeros(z.shape[0])
    levels = [1.0] * (m // 2) if levels is None else list(levels)
    for k in range(m // 2):
        blk = slice(2 * k, 2 * k + 2)
        # a port's level: one number, or per sample and entry (n, 2, 2) (per-point errors)
        lv = np.asarray(levels[k], dtype=float)
        total += np.sum(np.abs(g[:, blk, blk] * y[:, blk, blk] * lv) ** 2, axis=(1, 2))
    return np.sqrt(total)
