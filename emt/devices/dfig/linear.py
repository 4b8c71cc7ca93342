"""Linearisation of the DFIG at its operating point: A, B, C, D by central differences.

(a) Grid-connected closed loop: ``dx/dt = A x`` (dq frame). The capacitor states are
    dropped when there is no capacitor, the rotor speed when it is fixed, the outer P/Q
    loops' states when there are none (:func:`.packing.frozen_states`; each would add a
    spurious marginal eigenvalue).
(b) DFIG alone: input the terminal voltage (dq of the ideal source = bus frame, V), output
    the current into the DFIG (stator + GSC, A): ``Y_dq(s) = C (sI - A)^-1 B + D``.

Central differences with a step of 1e-6 of each state's per-unit scale: the model is smooth
(products, a rotation by the PLL angle, a division by V_dc), so the truncation error is
~1e-12 relative and rounding ~1e-10 relative to the entries.
"""

from __future__ import annotations

import numpy as np

from emt.seam import StateSpace

from . import model as m
from .equilibrium import OperatingPoint, operating_point
from .packing import frozen_states, state_scales
from .params import Params

#: Relative step of the central differences (of each state's scale).
FD_STEP = 1e-6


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


def grid_state_matrix(params: Params, op: OperatingPoint | None = None):
    """``(A, kept_state_names)`` of the grid-connected closed loop (dq frame, SI)."""
    op = operating_point(params) if op is None else op
    scales = state_scales(params)
    jx, _, _, _ = _fd_columns(m.rhs_grid, op.x0, op.p_grid, scales)
    frozen = frozen_states(op.p_grid)
    keep = [i for i in range(m.N_STATES)
            if (op.p_grid[m.P_INV_CS] > 0 or i not in (m.X_VC_D, m.X_VC_Q))
            and (op.p_grid[m.P_KMECH] > 0 or i != m.X_WR) and i not in frozen]
    return jx[np.ix_(keep, keep)], tuple(m.STATE_NAMES[i] for i in keep)


def device_state_space(params: Params, op: OperatingPoint | None = None) -> StateSpace:
    """The DFIG alone: u = terminal voltage (d, q; V), y = current into the DFIG (A)."""
    op = operating_point(params) if op is None else op
    scales = state_scales(params)
    vb = abs(op.v_terminal)
    jx, jxa, ju, jua = _fd_columns(m.rhs_device, op.x0, op.p_device, scales,
                                   inputs=((m.P_VSRC_D, vb), (m.P_VSRC_Q, vb)))
    frozen = frozen_states(op.p_device)
    keep = [i for i in range(m.N_STATES) if i not in (m.X_VC_D, m.X_VC_Q)
            and (op.p_device[m.P_KMECH] > 0 or i != m.X_WR) and i not in frozen]
    # current into the DFIG = -(current from the terminal into the network)
    c = -jxa[[m.A_IG_D, m.A_IG_Q]][:, keep]
    d = -jua[[m.A_IG_D, m.A_IG_Q]]
    return StateSpace(a=jx[np.ix_(keep, keep)], b=ju[keep], c=c, d=d,
                      states=tuple(m.STATE_NAMES[i] for i in keep))
