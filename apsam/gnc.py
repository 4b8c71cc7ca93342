"""Generalized Nyquist criterion (GNC) cross-check on ``L = Z_grid Y_DFIG``.

``det(I + L) = (1 + l_1)(1 + l_2)`` with ``l_1, l_2`` the eigenvalues of L, so the net
clockwise encirclements of -1 by the two eigenloci add up to those of the origin by D. The
GNC gets them from the eigenvalues instead of from D's axis crossings: eigenvalues per
frequency, branch tracking (so the loci do not swap between samples), the unwrapped phase of
``1 + l`` along each locus, and the same closure of the curve outside the data as
:func:`apsam.idta.winding` (``k`` from the growth of ``|1 + l|`` at the ends, ``k/2`` turns on
the large arc).

Axis poles of a series capacitor (``Z_grid`` infinite at 0 Hz and ``2 f1``) make one
eigenvalue infinite there. As for D (see :mod:`apsam.assess`), the row of ``I + L`` that holds
the infinite grid channel is multiplied by ``phi_p = (s - j w_p) / (s - j w_p + alpha_p)``:
``det(Phi (I + L)) = D prod phi_p`` is exactly the treated D, and ``Phi (I + L)`` is finite on
the whole axis, so its two eigenloci (``1 + l`` away from the poles) can be tracked and their
turns counted without passing through infinity.
"""

from __future__ import annotations

import numpy as np

from .crossings import insert_interpolated, refine_intervals
from .determinant import det2
from .idta import CLOSURE_LIMIT_RAD, end_degree, wrap_angle
from .results import GNCResult


def eig2(m: np.ndarray) -> np.ndarray:
    """Eigenvalues of a stack of 2x2 matrices in closed form, ``(n, 2, 2) -> (n, 2)``."""
    m = np.asarray(m, dtype=complex)
    half_tr = 0.5 * (m[:, 0, 0] + m[:, 1, 1])
    det = m[:, 0, 0] * m[:, 1, 1] - m[:, 0, 1] * m[:, 1, 0]
    root = np.sqrt(half_tr**2 - det)
    return np.stack([half_tr + root, half_tr - root], axis=1)


def track_branches(eig: np.ndarray, by_magnitude: np.ndarray | None = None) -> np.ndarray:
    """Order the two eigenvalues at each frequency so that each column is a smooth locus.

    Step ``i -> i+1`` keeps or swaps the pair, whichever is closer to the linear prediction
    ``2 l(i) - l(i-1)``. Across intervals marked in ``by_magnitude`` the larger stays with
    the larger.

    Parameters
    ----------
    eig : ndarray, shape (n, 2)
        Unordered eigenvalues.
    by_magnitude : ndarray of bool, shape (n - 1,), optional

    Returns
    -------
    ndarray, shape (n, 2)
    """
    e = np.array(eig, dtype=complex)
    n = e.shape[0]
    for i in range(n - 1):
        cur = e[i]
        if by_magnitude is not None and by_magnitude[i]:
            big_now = np.abs(cur[0]) >= np.abs(cur[1])
            big_next = np.abs(e[i + 1, 0]) >= np.abs(e[i + 1, 1])
            swap = big_now != big_next
        else:
            pred = 2.0 * cur - e[i - 1] if i > 0 else cur
            keep = abs(e[i + 1, 0] - pred[0]) + abs(e[i + 1, 1] - pred[1])
            cross = abs(e[i + 1, 1] - pred[0]) + abs(e[i + 1, 0] - pred[1])
            swap = cross < keep
        if swap:
            e[i + 1] = e[i + 1, ::-1]
    return e


def _cw_phase(g: np.ndarray) -> float:
    """Clockwise phase (rad) along a sampled curve, step by step (each step < pi)."""
    return float(-np.sum(np.angle(g[1:] / g[:-1])))


def _closed_turns(freq_hz, g, f1_hz):
    """Clockwise turns of a sampled curve closed as in :func:`apsam.idta.winding`."""
    k, _ = end_degree(freq_hz, g, f1_hz)
    k_used = 0 if k is None else k
    gap = float(wrap_angle(np.angle(g[-1]) - np.angle(g[0]) - k_used * np.pi))
    turns = (_cw_phase(g) + k_used * np.pi + gap) / (2.0 * np.pi)
    return turns, k is not None and abs(gap) <= CLOSURE_LIMIT_RAD


def gnc(freq_hz: np.ndarray, z_grid: np.ndarray, y_dfig: np.ndarray, f1_hz: float,
        axis_poles_hz=(), alphas=()) -> tuple[GNCResult, bool]:
    """Eigenloci of ``L = Z_grid Y_DFIG`` and their net clockwise encirclements of -1.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Hz, without samples at the axis poles.
    z_grid, y_dfig : ndarray, shape (n, 2, 2)
        Grid impedance (ohm) and device admittance (S), MSD.
    f1_hz : float
        Fundamental frequency, Hz.
    axis_poles_hz : sequence of float
        Frequencies (Hz) where ``Z_grid`` is infinite.
    alphas : sequence of float
        Indentation constant of each pole, rad/s (as used for D).

    Returns
    -------
    result : GNCResult
        ``eigenloci`` are the tracked eigenvalues ``l`` of the treated ``L``
        (``1 + l`` are the eigenvalues of ``Phi (I + L)``; ``l`` = those of L away from the
        axis poles).
    converged : bool
        False where the curve's ends do not fix the closure (as for D).
    """
    f = np.asarray(freq_hz, dtype=float)
    z = np.asarray(z_grid, dtype=complex)
    m = np.eye(2)[None] + z @ np.asarray(y_dfig, dtype=complex)
    s = 2j * np.pi * f
    for fp, alpha in zip(axis_poles_hz, alphas, strict=True):
        i = int(np.clip(np.searchsorted(f, fp) - 1, 0, f.size - 2))
        # the grid channel that is infinite at fp (channel 1 at 0 Hz, 2 at 2 f1 for C)
        c = int(np.argmax(np.abs(z[i].diagonal()) + np.abs(z[i + 1].diagonal())))
        sp = 2j * np.pi * fp
        m[:, c, :] = m[:, c, :] * ((s - sp) / (s - sp + alpha))[:, None]
    # the same refinement as the D path (apsam.crossings.refine_path): where det(m) passes
    # the origin closer than its chord is long, the matrices' local cubic is inserted
    f, m = insert_interpolated(f, m, refine_intervals(f, det2(m)))
    g = track_branches(eig2(m))
    per_locus = []
    for j in range(2):
        turns, _ = _closed_turns(f, g[:, j], f1_hz)
        per_locus.append(int(np.round(turns)))
    # the total from the product: the loci may close onto each other (the mirror relation
    # maps locus 1 at +f onto locus 2 at 2 f1 - f), so only the pair is a closed curve
    total_cw = _cw_phase(g[:, 0]) + _cw_phase(g[:, 1])
    prod = g[:, 0] * g[:, 1]
    k, _ = end_degree(f, prod, f1_hz)
    k_used = 0 if k is None else k
    gap = float(wrap_angle(np.angle(prod[-1]) - np.angle(prod[0]) - k_used * np.pi))
    total = int(np.round((total_cw + k_used * np.pi + gap) / (2.0 * np.pi)))
    converged = k is not None and abs(gap) <= CLOSURE_LIMIT_RAD
    return GNCResult(f.copy(), g - 1.0, (per_locus[0], per_locus[1]), total), converged
