"""Linearisation of the model at its operating point: A, B, C, D by central differences.

(a) Grid-connected closed loop: ``dx/dt = A x`` -> eigenvalues (dq frame), damping ratios,
    participation factors. The capacitor states are dropped when there is no capacitor, the
    rotor speed when it is fixed (each would add a spurious marginal eigenvalue).
(b) DFIG alone: input the terminal voltage (dq of the ideal source = bus frame, V), output
    the current into the DFIG (stator + GSC, A) -> ``Y_dq(s) = C (sI - A)^-1 B + D`` and the
    MSD admittance ``Y_msd(j w) = A_MSD Y_dq(j w - j w1) A_MSD^-1`` (design.md item 2), in S.

Central differences with a step of 1e-6 of each state's per-unit scale: the model is smooth
(products, a rotation by the PLL angle, a division by V_dc), so the truncation error is
~1e-12 relative and rounding ~1e-10 relative to the entries.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from apsam.grid import SeriesRLC
from apsam.msd import dq_to_msd
from apsam.response import FrequencyResponse

from . import model as m
from .equilibrium import OperatingPoint, operating_point
from .packing import network_rlc, state_scales
from .scenario import Scenario

#: Relative step of the central differences (of each state's scale).
FD_STEP = 1e-6


@dataclasses.dataclass(frozen=True)
class StateSpace:
    """A linear model ``dx = A x + B u``, ``y = C x + D u`` (SI; ``states`` names x)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    states: tuple[str, ...]

    def transfer(self, s: np.ndarray) -> np.ndarray:
        """``C (sI - A)^-1 B + D`` at complex ``s`` (rad/s), shape ``(n, ny, nu)``."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        eye = np.eye(self.a.shape[0])
        out = np.empty((s.size, self.c.shape[0], self.b.shape[1]), dtype=complex)
        for k, sk in enumerate(s):
            out[k] = self.c @ np.linalg.solve(sk * eye - self.a, self.b) + self.d
        return out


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
        osc = [md for md in self.modes if abs(md.eigenvalue.imag) > 1e-6 * abs(md.eigenvalue)]
        return max(osc, key=lambda md: md.eigenvalue.real) if osc else None


def _fd_columns(fun, x0, p, scales, inputs=()):
    """Central-difference Jacobians of ``(dx, aux)`` w.r.t. states and packed inputs."""
    n = x0.size
    tones = m.empty_tones()
    dx = np.empty(m.N_STATES)
    aux = np.empty(m.N_AUX)

    def ev(x, pp):
        fun(0.0, x, pp, tones, dx, aux)
        return dx.copy(), aux.copy()

    jx, jxa = np.zeros((n, n)), np.zeros((m.N_AUX, n))
    for i in range(n):
        h = FD_STEP * scales[i]
        e = np.zeros(n)
        e[i] = h
        fp, ap = ev(x0 + e, p)
        fm, am = ev(x0 - e, p)
        jx[:, i] = (fp - fm) / (2 * h)
        jxa[:, i] = (ap - am) / (2 * h)
    ju, jua = np.zeros((n, len(inputs))), np.zeros((m.N_AUX, len(inputs)))
    for k, (idx, scale) in enumerate(inputs):
        h = FD_STEP * scale
        pp, pm = p.copy(), p.copy()
        pp[idx] += h
        pm[idx] -= h
        fp, ap = ev(x0, pp)
        fm, am = ev(x0, pm)
        ju[:, k] = (fp - fm) / (2 * h)
        jua[:, k] = (ap - am) / (2 * h)
    return jx, jxa, ju, jua


def _op(scenario: Scenario, op):
    return operating_point(scenario.params) if op is None else op


def grid_state_matrix(scenario: Scenario, op: OperatingPoint | None = None):
    """``(A, kept_state_names)`` of the grid-connected closed loop (dq frame, SI)."""
    op = _op(scenario, op)
    scales = state_scales(scenario.params)
    jx, _, _, _ = _fd_columns(m.rhs_grid, op.x0, op.p_grid, scales)
    keep = [i for i in range(m.N_STATES)
            if (op.p_grid[m.P_INV_CS] > 0 or i not in (m.X_VC_D, m.X_VC_Q))
            and (op.p_grid[m.P_KMECH] > 0 or i != m.X_WR)]
    return jx[np.ix_(keep, keep)], tuple(m.STATE_NAMES[i] for i in keep)


def device_state_space(scenario: Scenario, op: OperatingPoint | None = None) -> StateSpace:
    """The DFIG alone: u = terminal voltage (d, q; V), y = current into the DFIG (A)."""
    op = _op(scenario, op)
    scales = state_scales(scenario.params)
    vb = abs(op.v_terminal)
    jx, jxa, ju, jua = _fd_columns(m.rhs_device, op.x0, op.p_device, scales,
                                   inputs=((m.P_VSRC_D, vb), (m.P_VSRC_Q, vb)))
    keep = [i for i in range(m.N_STATES) if i not in (m.X_VC_D, m.X_VC_Q)
            and (op.p_device[m.P_KMECH] > 0 or i != m.X_WR)]
    # current into the DFIG = -(current from the terminal into the network)
    c = -jxa[[m.A_IG_D, m.A_IG_Q]][:, keep]
    d = -jua[[m.A_IG_D, m.A_IG_Q]]
    return StateSpace(a=jx[np.ix_(keep, keep)], b=ju[keep], c=c, d=d,
                      states=tuple(m.STATE_NAMES[i] for i in keep))


def admittance_msd_at(ss: StateSpace, s: np.ndarray, f1_hz: float) -> np.ndarray:
    """MSD admittance at complex stationary-frame ``s`` (rad/s): ``A Y_dq(s - j w1) A^-1``."""
    s = np.atleast_1d(np.asarray(s, dtype=complex))
    return dq_to_msd(ss.transfer(s - 2j * math.pi * f1_hz))


def device_admittance(scenario: Scenario, freq_hz, op: OperatingPoint | None = None
                      ) -> FrequencyResponse:
    """The exact (linearised) Y_DFIG in the MSD at ``freq_hz`` (Hz), siemens.

    Returns
    -------
    FrequencyResponse
        kind "admittance" (current into the DFIG), SI, ``meta`` naming the scenario.
    """
    f1 = scenario.params.machine.f_rated_hz
    ss = device_state_space(scenario, op)
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    y = admittance_msd_at(ss, 2j * math.pi * f, f1)
    return FrequencyResponse(f, y, f1_hz=f1, kind="admittance",
                             meta={**scenario.meta(), "source": "emt.linearize (exact)"})


def grid_impedance(scenario: Scenario) -> SeriesRLC:
    """Series R-L(-C) of the network seen from the DFIG terminal (SI, machine side)."""
    r, ell, c = network_rlc(scenario.params)
    return SeriesRLC(r_ohm=r, l_h=ell, c_f=c if c > 0 else None)


def participation_factors(a: np.ndarray):
    """Eigenvalues and normalised participation factors ``|v_ki w_ik|`` (columns sum to 1)."""
    lam, v = np.linalg.eig(a)
    w = np.linalg.inv(v)
    pf = np.abs(v * w.T)
    pf = pf / pf.sum(axis=0, keepdims=True)
    return lam, pf


def closed_loop_eigen(scenario: Scenario, op: OperatingPoint | None = None) -> EigenResult:
    """Eigenvalues, damping ratios and participation factors of the closed loop (dq frame)."""
    a, names = grid_state_matrix(scenario, op)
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
    return EigenResult(eigenvalues=lam, modes=tuple(modes), participation=pf, states=names,
                       f1_hz=scenario.params.machine.f_rated_hz, a=a)


def stationary_pole(mode: Mode, f1_hz: float) -> dict:
    """A dq mode ``sigma +- j w_d`` as the stationary-frame pole ``sigma + j(w1 + |w_d|)``
    (and its mirror ``sigma + j|w1 - |w_d||``, the MSD zero pair of design.md item 5)."""
    w1 = 2 * math.pi * f1_hz
    sigma = mode.eigenvalue.real
    wd = abs(mode.eigenvalue.imag)
    hi, lo = w1 + wd, abs(w1 - wd)
    return {"real": sigma, "imag": hi, "freq_hz": hi / (2 * math.pi),
            "damping_ratio": -sigma / math.hypot(sigma, hi),
            "imag_mirror": lo, "freq_mirror_hz": lo / (2 * math.pi),
            "freq_dq_hz": wd / (2 * math.pi), "damping_ratio_dq": mode.damping_ratio}


def linearize_report(scenario: Scenario, op: OperatingPoint | None = None) -> dict:
    """The JSON object of ``apsam linearize`` (see the issue's contract)."""
    op = _op(scenario, op)
    res = closed_loop_eigen(scenario, op)
    f1 = res.f1_hz
    osc = res.critical_oscillatory()
    modes = []
    for md in res.modes:
        pole = stationary_pole(md, f1)
        modes.append({"real": md.eigenvalue.real, "imag_dq": md.eigenvalue.imag,
                      "freq_dq_hz": pole["freq_dq_hz"], "freq_hz": pole["freq_hz"],
                      "freq_mirror_hz": pole["freq_mirror_hz"],
                      "damping_ratio": md.damping_ratio, "participation": md.participation})
    return {"scenario": scenario.name, "overrides": list(scenario.overrides),
            "stable": res.stable,
            "eigenvalues_dq": [[float(e.real), float(e.imag)] for e in res.eigenvalues],
            "critical_pole": stationary_pole(res.critical(), f1),
            "critical_oscillatory_pole": (stationary_pole(osc, f1) if osc is not None
                                          else None),
            "modes": modes,
            "operating_point": op.summary(), "notes": dict(scenario.notes)}
