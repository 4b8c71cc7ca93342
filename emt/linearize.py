"""Linearisation of any device behind the seam, at its operating point.

(a) Device + network closed loop: eigenvalues (dq frame), damping ratios, participation
    factors (:func:`closed_loop_eigen`); the rightmost oscillatory mode is the one every
    caller means by "the critical mode" (:meth:`EigenResult.critical_oscillatory`).
(b) The device alone: ``Y_dq(s) = C (sI - A)^-1 B + D`` from the terminal voltage (d, q; V)
    to the current into the device (A) (:func:`device_state_space`). The modified-sequence
    form of the seed's eq. 7 is ``apsam``'s business (``apsam.msd.dq_to_msd``): this
    package stays in the dq frame.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .seam import StateSpace

#: Relative size of an imaginary part below which an eigenvalue counts as real.
REAL_TOL = 1e-6


@dataclasses.dataclass(frozen=True)
class Mode:
    """One closed-loop mode (one per conjugate pair), dq frame."""

    eigenvalue: complex
    damping_ratio: float
    participation: dict


@dataclasses.dataclass(frozen=True)
class EigenResult:
    """Closed-loop eigenanalysis of the grid-connected rig.

    Attributes
    ----------
    eigenvalues : ndarray, complex
        All eigenvalues (dq frame, 1/s and rad/s), sorted by decreasing real part.
    modes : tuple of Mode
        One entry per real eigenvalue or conjugate pair (positive imaginary part).
    participation : ndarray (n_states, n_eig)
        Normalised participation factors ``|v_ki w_ik|`` (each column sums to 1).
    states : tuple of str
    f1_hz : float
    a : ndarray
        The state matrix.
    """

    eigenvalues: np.ndarray
    modes: tuple
    participation: np.ndarray
    states: tuple
    f1_hz: float
    a: np.ndarray

    @property
    def stable(self) -> bool:
        return bool(np.all(self.eigenvalues.real < 0))

    def critical(self) -> Mode:
        """The rightmost mode (ties: the oscillatory one)."""
        return max(self.modes, key=lambda md: (md.eigenvalue.real, abs(md.eigenvalue.imag)))

    def critical_oscillatory(self) -> Mode | None:
        """The rightmost mode with a non-zero frequency (None if all are real)."""
        osc = [md for md in self.modes
               if abs(md.eigenvalue.imag) > REAL_TOL * abs(md.eigenvalue)]
        return max(osc, key=lambda md: md.eigenvalue.real) if osc else None


def device_state_space(scenario, op=None) -> StateSpace:
    """The device alone, linearised: u = terminal voltage (d, q; V), y = current into the
    device (d, q; A), in the rig's dq frame (:meth:`emt.seam.Device.terminal_state_space`)."""
    return scenario.device.terminal_state_space(scenario.params, op)


def participation_factors(a: np.ndarray):
    """Eigenvalues and normalised participation factors ``|v_ki w_ik|`` (columns sum to 1)."""
    lam, v = np.linalg.eig(a)
    w = np.linalg.inv(v)
    pf = np.abs(v * w.T)
    pf = pf / pf.sum(axis=0, keepdims=True)
    return lam, pf


def closed_loop_eigen(scenario, op=None) -> EigenResult:
    """Eigenvalues, damping ratios and participation factors of the closed loop (dq frame)."""
    a, names = scenario.device.closed_loop(scenario.params, op)
    lam, pf = participation_factors(a)
    order = np.lexsort((-np.abs(lam.imag), -lam.real))
    lam, pf = lam[order], pf[:, order]
    modes = []
    for k, ev in enumerate(lam):
        if ev.imag < -1e-9 * max(1.0, abs(ev)):
            continue
        part = {names[i]: float(pf[i, k]) for i in np.argsort(-pf[:, k])[:4]}
        zeta = float(-ev.real / abs(ev)) if abs(ev) > 0 else 1.0
        modes.append(Mode(eigenvalue=complex(ev.real, abs(ev.imag)), damping_ratio=zeta,
                          participation=part))
    f1 = scenario.device.rig_info(scenario.params).f1_hz
    return EigenResult(eigenvalues=lam, modes=tuple(modes), participation=pf, states=names,
                       f1_hz=f1, a=a)
