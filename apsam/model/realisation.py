"""The realisation of a fit: a minimal state-space model of the device in the MSD (the
residue directions below the noise dropped), the grid's admittance as a state-space model
(exact for a series R-L(-C) branch, else fitted), and the zeros of ``det H(s)`` of their
interconnection from the Rosenbrock pencil (a descriptor pencil where the device fit is
improper). Used by :mod:`apsam.model.route`; the derivation is in
``docs/method/global_model.md``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from ..msd import A_MSD, A_MSD_INV, msd_to_dq
from .order import RESIDUAL_FLOOR, fit_device
from .vector_fit import StateSpace, VectorFit

TWO_PI = 2.0 * np.pi

#: Zeros farther than this many times the data's half-band from ``j w1`` are at infinity
#: (:func:`apsam.model.route._finite_part`).
FAR_FACTOR = 10.0


#: A residue direction whose singular value is below this fraction of the first is rounding
#: whatever the noise (:func:`minimal_realisation`).
RANK_ROUNDING = 1e-9


def negligible_direction(s_dq: np.ndarray, h_dq: np.ndarray, level: float):
    """``pole -> singular value``: the largest strength of a residue direction that changes the
    fit by less than ``level`` (relative) at every sample, ``level min_k |s_k - p| ||H_k||``
    (a direction ``sigma u v^H / (s - p)`` adds ``sigma / |s_k - p|`` at sample ``k``).
    ``level`` may be per sample, ``(k,)`` (per-point errors, :mod:`apsam.noise`): then
    ``min_k level_k |s_k - p| ||H_k||``."""
    s_dq = np.asarray(s_dq, dtype=complex)
    norms = np.linalg.norm(np.asarray(h_dq).reshape(s_dq.size, -1), axis=1)
    if np.ndim(level):
        norms = norms * np.asarray(level, dtype=float)
        level = 1.0

    def floor(pole: complex) -> float:
        return float(level * np.min(np.abs(s_dq - pole) * norms))
    return floor


def constant_term(s_dq: np.ndarray, h_dq: np.ndarray, level: float):
    """``pole -> singular value``: the largest residue strength for which a pole's term is a
    constant over the samples to ``level`` (relative): ``R / (s - p) = -R / p + R s / (p (s -
    p))``, and the second part is below ``level ||H_k||`` at every sample when ``||R|| <=
    level min_k |p| |s_k - p| ||H_k|| / |s_k|``. Such a pole is folded into ``D``
    (:func:`minimal_realisation`): exact data leave a fit's spare pole anywhere, measured at
    -6e19 rad/s on paper-hil's exact admittance, and a pencil with an entry that large has
    zeros good to ``eps 6e19`` rad/s only (the companion's zero 75 rad/s off the accepted
    fit's on an AMD EPYC, 1e-10 rad/s once the data carry 1e-12 relative noise: an uncertainty,
    and with it the verdict, decided by rounding).

    Only a pole beyond :data:`FAR_FACTOR` times the samples' largest ``|s|`` is folded (a zero
    that far is at infinity for :func:`_finite_part` too): a spurious pole just past the data
    with a negligible residue stays, with its doublet (:func:`apsam.verdict.evidence.beyond_range`).
    ``level`` may be per sample, as in :func:`negligible_direction`.
    """
    s_dq = np.asarray(s_dq, dtype=complex)
    norms = np.linalg.norm(np.asarray(h_dq).reshape(s_dq.size, -1), axis=1)
    if np.ndim(level):
        norms = norms * np.asarray(level, dtype=float)
        level = 1.0
    reach = np.maximum(np.abs(s_dq), 1e-300)
    far = FAR_FACTOR * float(np.max(reach))

    def floor(pole: complex) -> float:
        if abs(pole) <= far:
            return -1.0
        return float(level * np.min(abs(pole) * np.abs(s_dq - pole) * norms / reach))
    return floor


def minimal_realisation(fit: VectorFit, negligible=None, constant=None) -> StateSpace:
    """A minimal complex realisation of a dq-frame fit (Gilbert's, from the residues).

    The fit's own realisation keeps one copy of every pole per input column. A generic device
    has distinct poles with rank-one residues, so that realisation is not minimal, and the
    Rosenbrock pencil of a non-minimal realisation has its uncontrollable modes as zeros: a
    spurious zero of D on every pole of the fit. Here each pole ``p`` with residue
    ``R = U S V^H`` gets ``rank(R)`` states (``A = p I``, ``B = S V^H``, ``C = U``). The rank
    counts the directions that matter: singular values above :data:`RANK_ROUNDING` of the
    first and above ``negligible(p)`` (:func:`negligible_direction`: a direction that changes
    the model by less than the noise at every sample is the fit's noise, and left in it puts a
    zero next to the pole at a distance set by the noise, on either side of the axis when the
    pole is lightly damped). A direction above the noise stays: a fit of lower order than the
    device merges neighbouring poles into one with a residue of rank two (measured: a 4-pole
    fit of an 8-pole device at 1 % noise, whose second directions, 3-10 % of the first, carry
    1.3 % of the response; dropping them by a fixed 10 % ratio, as until 2026-12-15, left a
    realisation 1.7 times the noise off the data). A pole whose term is a constant over the
    samples to the same level (``constant``, :func:`constant_term`) gets no state: its
    ``-R / p`` goes into ``D``.
    """
    e = None if fit.model.e is None else fit.model.e.astype(complex)
    blocks_a, blocks_b, blocks_c = [], [], []
    d = fit.model.d.astype(complex)
    for p, r in zip(fit.poles, fit.residues, strict=True):
        members = [(p, r)] if abs(p.imag) == 0 else [(p, r), (np.conj(p), np.conj(r))]
        for pole, res in members:
            u, sv, vh = np.linalg.svd(res)
            if sv[0] == 0:
                continue
            if constant is not None and pole != 0 and sv[0] <= constant(pole):
                d = d - res / pole
                continue
            cut = RANK_ROUNDING * sv[0] if negligible is None else max(
                RANK_ROUNDING * sv[0], negligible(pole))
            rank = max(int(np.sum(sv > cut)), 1)
            blocks_a.append(np.full(rank, pole))
            blocks_b.append(sv[:rank, None] * vh[:rank])
            blocks_c.append(u[:, :rank])
    if not blocks_a:
        return StateSpace(np.zeros((0, 0), complex), np.zeros((0, d.shape[1]), complex),
                          np.zeros((d.shape[0], 0), complex), d, e)
    return StateSpace(np.diag(np.concatenate(blocks_a)), np.vstack(blocks_b),
                      np.hstack(blocks_c), d, e)


def msd_model(fit: VectorFit, f1_hz: float, negligible=None, constant=None) -> StateSpace:
    """The MSD model of a real dq-frame fit, ``A Y_dq(s - j w1) A^-1``, minimal
    (:func:`minimal_realisation`). An improper fit's ``(s - j w1) E`` gives the MSD
    ``s A E A^-1`` and ``-j w1 A E A^-1`` in the constant term."""
    m = minimal_realisation(fit, negligible, constant)
    n = m.a.shape[0]
    w1 = TWO_PI * f1_hz
    d_dq, e = m.d, None
    if m.e is not None:
        d_dq = m.d - 1j * w1 * m.e
        e = A_MSD @ m.e @ A_MSD_INV
    return StateSpace(m.a + 1j * w1 * np.eye(n), m.b @ A_MSD_INV,
                      A_MSD @ m.c, A_MSD @ d_dq @ A_MSD_INV, e)


def series_rlc_admittance(r_ohm: float, l_h: float, c_f: float | None,
                          f1_hz: float) -> StateSpace:
    """Exact MSD realisation of ``Z^-1 = diag(1/Z(s), 1/Z(s - 2 j w1))``, series R-L(-C)."""
    shift = 2j * TWO_PI * f1_hz
    if c_f is None:
        a = np.diag([-r_ohm / l_h, -r_ohm / l_h + shift]).astype(complex)
        return StateSpace(a, np.eye(2, dtype=complex), np.eye(2) / l_h,
                                 np.zeros((2, 2), dtype=complex))
    blk = np.array([[0.0, 1.0], [-1.0 / (l_h * c_f), -r_ohm / l_h]], dtype=complex)
    a = scipy.linalg.block_diag(blk, blk + shift * np.eye(2))
    b = np.zeros((4, 2), dtype=complex)
    b[1, 0] = b[3, 1] = 1.0
    c = np.zeros((2, 4), dtype=complex)
    c[0, 1] = c[1, 3] = 1.0 / l_h
    return StateSpace(a, b, c, np.zeros((2, 2), dtype=complex))


def transmission_zeros(sys: StateSpace) -> np.ndarray:
    """Finite zeros of ``det H(s)`` (rad/s): generalised eigenvalues of the Rosenbrock pencil
    (module docstring). With an ``s E`` term (an improper device on the grid: a descriptor
    system) the pencil is ``[[A - sI, B], [C, D + sE]]``, whose determinant is
    ``det(sI - A) det H(s)`` up to sign: its finite eigenvalues are the zeros of ``det H``,
    ``n + rank E`` of them (a shunt capacitor's voltage is a state of the closed loop)."""
    n = sys.a.shape[0]
    big = np.block([[sys.a, sys.b], [sys.c, sys.d]])
    e = np.zeros_like(big)
    e[:n, :n] = np.eye(n)
    if sys.e is not None:
        e[n:, n:] = -sys.e
    alpha, beta = scipy.linalg.eig(big, e, right=False, homogeneous_eigvals=True)
    scale = np.abs(alpha) + np.abs(beta)
    finite = np.abs(beta) > 1e-9 * np.where(scale > 0, scale, 1.0)
    return alpha[finite] / beta[finite]


def grid_admittance_model(grid, freq_hz: np.ndarray, f1_hz: float,
                          noise_rel: float) -> StateSpace:
    """``Z_grid^-1`` in the MSD: exact for a series R-L(-C) grid, else fitted to the grid's
    samples at ``freq_hz`` like the device."""
    r, l_h = getattr(grid, "r_ohm", None), getattr(grid, "l_h", None)
    if r is not None and l_h is not None:
        return series_rlc_admittance(float(r), float(l_h), getattr(grid, "c_f", None), f1_hz)
    z = np.asarray(grid.impedance(freq_hz, f1_hz), dtype=complex)
    yg = np.linalg.inv(z)
    fit, _, _ = fit_device(freq_hz, yg, f1_hz, noise_rel)
    s_dq = 1j * TWO_PI * (np.asarray(freq_hz, dtype=float) - f1_hz)
    h_dq, level = msd_to_dq(yg), max(noise_rel, RESIDUAL_FLOOR)
    return msd_model(fit, f1_hz, negligible_direction(s_dq, h_dq, level),
                     constant_term(s_dq, h_dq, level))
