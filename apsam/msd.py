"""The modified sequence domain (MSD): plain array functions.

Conventions (the README's "Conventions"; seed eq. 7 for the MSD):

* space vector ``x_ab = (2/3)(x_a + a x_b + a^2 x_c)``; synchronous frame
  ``x_dq = x_ab exp(-j w1 t)``, q leading d;
* the 2x2 frequency-coupled model at perturbation frequency ``fp`` acts on
  ``[X(fp), conj(X(2 f1 - fp))]``, so ``Y_msd(s) = A Y_dq(s - j w1) A^-1`` with
  ``A = [[1, j], [1, -j]] / sqrt(2)``;
* arrays are frequency-first, ``(n, 2, 2)``.

A real (three-phase, balanced) system obeys the *mirror relation*
``Y(2 f1 - fp) = P conj(Y(fp)) P`` with ``P = [[0, 1], [1, 0]]``: swapping the two MSD
components and conjugating maps the model at ``fp`` onto the model at its mirror frequency.
"""

from __future__ import annotations

import numpy as np

#: dq -> MSD transform, ``[X(fp), conj(X(2f1-fp))] = A [D(fp-f1), Q(fp-f1)]``.
A_MSD = np.array([[1.0, 1.0j], [1.0, -1.0j]]) / np.sqrt(2.0)
A_MSD_INV = np.linalg.inv(A_MSD)
#: Component swap used by the mirror relation.
P_SWAP = np.array([[0.0, 1.0], [1.0, 0.0]])


def dq_to_msd(matrix_dq: np.ndarray) -> np.ndarray:
    """Convert dq-frame 2x2 responses to the MSD: ``A M A^-1``.

    Parameters
    ----------
    matrix_dq : ndarray, shape (..., 2, 2)
        dq-frame response evaluated at ``s_dq = s - j w1`` (the caller shifts the frequency:
        the MSD response at ``fp`` Hz is the dq response at ``fp - f1`` Hz).

    Returns
    -------
    ndarray, shape (..., 2, 2), complex
    """
    return A_MSD @ np.asarray(matrix_dq) @ A_MSD_INV


def msd_to_dq(matrix_msd: np.ndarray) -> np.ndarray:
    """Inverse of :func:`dq_to_msd`: ``A^-1 M A``."""
    return A_MSD_INV @ np.asarray(matrix_msd) @ A_MSD


def mirror_freq(freq_hz: np.ndarray, f1_hz: float) -> np.ndarray:
    """Mirror frequency ``2 f1 - fp`` in Hz."""
    return 2.0 * f1_hz - np.asarray(freq_hz, dtype=float)


def mirror_matrix(matrix: np.ndarray) -> np.ndarray:
    """The response at the mirror frequency from the response at ``fp``: ``P conj(M) P``.

    Parameters
    ----------
    matrix : ndarray, shape (..., 2, 2)
        MSD response at ``fp``.

    Returns
    -------
    ndarray, shape (..., 2, 2)
        MSD response at ``2 f1 - fp`` (for a real three-phase system).
    """
    m = np.conj(np.asarray(matrix))
    return m[..., ::-1, ::-1]


def rotate_frame(matrix_msd: np.ndarray, angle_rad: float) -> np.ndarray:
    """Express an MSD response in a dq frame rotated by ``angle_rad`` (radians, leading).

    A frame shift multiplies the MSD vector by ``diag(e^{-j th}, e^{+j th})``; the diagonal
    entries are unchanged and the off-diagonal ones turn by ``e^{-+ 2j th}``. ``det(I + Z Y)``
    with a diagonal grid does not depend on the angle.
    """
    t = np.array([np.exp(-1j * angle_rad), np.exp(1j * angle_rad)])
    return t[:, None] * np.asarray(matrix_msd) * np.conj(t)[None, :]
