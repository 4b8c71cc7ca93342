"""Operating point of the VSC from its P/Q/V setpoints.

In steady state every dq quantity is constant and the PLL frame sits on the measured
(converter-side) voltage, so the controllers' equations become algebra: with ``V`` the
measured voltage magnitude (pu), ``i_d = p_ref / V`` and
``i_q = -(q_ref + clip(droop (v_ref - V))) / V`` (pu, current out of the converter). The
infinite bus follows from the series branch; ``V`` is the root of ``|v_bus(V)| = v_source``
(Brent's method on the highest sign change of a 0.01 pu scan of 0.3..2 pu: the
high-voltage branch). The frame is then turned so that the PCC voltage lies on the d axis (the
PSCAD scan's phase reference), the converter voltage is carried back through the Pade
delay's steady-state rotation, and Newton iterations (``scipy.optimize.root``) on the full
right-hand side polish the state to a scaled residual ``max |f_i| / (w1 scale_i) <= 1e-10``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy import optimize

from emt.errors import InputError

from . import model as m
from .packing import pack, state_scales
from .params import Params, bases, grid_rlc

#: Required scaled residual of the polished equilibrium.
RESIDUAL_TOL = 1e-10


@dataclasses.dataclass(frozen=True)
class OperatingPoint:
    """Solved equilibrium (both rigs share the frame: PCC voltage on the d axis).

    Attributes
    ----------
    x0 : ndarray (N_STATES,)
        Equilibrium state of the grid-connected rig.
    p_grid, p_terminal : ndarray (N_PARAMS,)
        Packed parameters: source = infinite bus, resp. = the PCC voltage.
    v_terminal : complex
        PCC voltage (real, > 0), V peak, PCC side.
    i_terminal : complex
        Current at the PCC into the device, A peak.
    v_bus : complex
        Infinite-bus voltage in the same frame, V peak.
    p_w, q_var : float
        Active and reactive power from the PCC into the grid, W, var.
    v_meas_pu, p_meas_pu, q_meas_pu : float
        Measured voltage magnitude and powers at the converter-side measurement point, pu.
    residual : float
        Scaled residual of ``x0`` (module docstring).
    """

    x0: np.ndarray
    p_grid: np.ndarray
    p_terminal: np.ndarray
    v_terminal: complex
    i_terminal: complex
    v_bus: complex
    p_w: float
    q_var: float
    v_meas_pu: float
    p_meas_pu: float
    q_meas_pu: float
    residual: float

    def summary(self) -> dict:
        """JSON-ready summary (SI; the PCC voltage also as line-line rms kV)."""
        return {"v_pcc_abs_v": abs(self.v_terminal),
                "v_pcc_ll_rms_kv": abs(self.v_terminal) * math.sqrt(1.5) / 1e3,
                "v_bus_abs_v": abs(self.v_bus),
                "v_bus_angle_deg": math.degrees(np.angle(self.v_bus)),
                "p_w": self.p_w, "q_var": self.q_var, "v_meas_pu": self.v_meas_pu,
                "p_meas_pu": self.p_meas_pu, "q_meas_pu": self.q_meas_pu,
                "residual": self.residual}


def _currents(params: Params, v: float) -> complex:
    """Current out of the converter (pu, PLL frame) at measured voltage ``v`` (pu)."""
    pw = params.power
    lim = pw.droop_max_pu
    q = pw.q_ref_pu + min(max(pw.droop * (pw.v_ref_pu - v), -lim), lim)
    return complex(pw.p_ref_pu / v, -q / v)


def phasor_solution(params: Params) -> tuple[np.ndarray, complex]:
    """Closed-form steady state ``(x0, v_bus)`` (rig frame, PCC voltage on d)."""
    b = bases(params)
    p = pack(params)
    w1, n = b.w_rad, b.ratio
    rg, lg, cg = grid_rlc(params)
    z_t = p[m.P_RTOT] - p[m.P_RF] + 1j * w1 * (p[m.P_LTOT] - p[m.P_LF])
    z_g = (rg + 1j * w1 * lg + (1.0 / (1j * w1 * cg) if cg else 0.0)) / n ** 2
    target = params.grid.v_source_pu * b.v_pcc_peak

    def bus(v):  # infinite bus (converter-side referred, PLL frame) at measured v (pu)
        return v * b.v_peak - (z_t + z_g) * _currents(params, v) * b.i_peak

    def mismatch(v):
        return abs(bus(v)) * n - target

    # the high-voltage solution (the other root is the unstable low-voltage branch)
    grid_v = np.linspace(2.0, 0.3, 171)
    vals = [mismatch(v) for v in grid_v]
    hits = [k for k in range(len(vals) - 1) if vals[k] * vals[k + 1] <= 0.0]
    if not hits:
        raise InputError("operating point: no converter-side voltage in 0.3..2 pu transfers "
                         "power.p_ref_pu over this grid (check grid.scr, grid.v_source_pu)")
    v = optimize.brentq(mismatch, grid_v[hits[0] + 1], grid_v[hits[0]], xtol=1e-15)
    i = _currents(params, v) * b.i_peak
    v_lv = v * b.v_peak + 0j
    v_pcc = (v_lv - z_t * i) * n
    rot = np.exp(-1j * np.angle(v_pcc))          # PLL frame -> rig frame
    e = v_lv + (p[m.P_RF] + 1j * w1 * p[m.P_LF]) * i
    ht = 0.5 * w1 * params.converter.delay_s * params.converter.delay_in_abc
    u = e * (1 + 1j * ht) / (1 - 1j * ht)         # Pade: e = u (1 - j k w1 T/2)/(1 + ...)
    z = u / (1 + 1j * ht)
    i_pu = i / b.i_peak
    x_c = u / b.v_peak - v - 1j * params.filter.l_pu * i_pu
    x = np.zeros(m.N_STATES)
    for (kd, kq), val in (((m.X_I_D, m.X_I_Q), i * rot),
                          ((m.X_Z_D, m.X_Z_Q), z * rot),
                          ((m.X_VF_D, m.X_VF_Q), v + 0j),
                          ((m.X_IF_D, m.X_IF_Q), i_pu),
                          ((m.X_XC_D, m.X_XC_Q), x_c)):
        x[kd], x[kq] = val.real, val.imag
    if cg:
        vc = (i / n) * rot / (1j * w1 * cg)
        x[m.X_VC_D], x[m.X_VC_Q] = vc.real, vc.imag
    x[m.X_DELTA] = -np.angle(v_pcc)
    x[m.X_XP] = i_pu.real
    x[m.X_XQ] = -i_pu.imag
    x[m.X_DROOP] = params.power.droop * (params.power.v_ref_pu - v)
    return x, complex(bus(v) * n * rot)


def scaled_residual(fun, x, p, scales) -> tuple[np.ndarray, np.ndarray]:
    """``f(x) / (w1 scale)`` (dimensionless) and the algebraic outputs."""
    dx = np.empty(m.N_STATES)
    aux = np.empty(m.N_AUX)
    fun(0.0, x, p, m.empty_tones(), dx, aux)
    return dx / (p[m.P_W1] * scales), aux


def operating_point(params: Params) -> OperatingPoint:
    """Solve the equilibrium (module docstring).

    Raises
    ------
    InputError
        If the power cannot be transferred or the residual stays above 1e-10.
    """
    x_guess, v_bus = phasor_solution(params)
    p = pack(params, v_src=v_bus)
    scales = state_scales(params)

    def f(zv):
        return scaled_residual(m.rhs_grid, zv * scales, p, scales)[0]

    sol = optimize.root(f, x_guess / scales, method="hybr", options={"xtol": 1e-14})
    zv = sol.x if np.max(np.abs(f(sol.x))) < np.max(np.abs(f(x_guess / scales))) \
        else x_guess / scales
    x0 = zv * scales
    res, aux = scaled_residual(m.rhs_grid, x0, p, scales)
    residual = float(np.max(np.abs(res)))
    if not residual <= RESIDUAL_TOL:
        raise InputError(f"operating point: no equilibrium found (scaled residual "
                         f"{residual:.3g} > {RESIDUAL_TOL:g}); check power.* and grid.*")
    vt = complex(aux[m.A_VPCC_D], aux[m.A_VPCC_Q])
    it = complex(aux[m.A_IPCC_D], aux[m.A_IPCC_Q])
    s = -1.5 * vt * np.conj(it)
    p_term = p.copy()
    p_term[m.P_VSRC_D], p_term[m.P_VSRC_Q] = vt.real, vt.imag
    return OperatingPoint(x0=x0, p_grid=p, p_terminal=p_term, v_terminal=vt,
                          i_terminal=it, v_bus=v_bus, p_w=float(s.real), q_var=float(s.imag),
                          v_meas_pu=float(math.hypot(x0[m.X_VF_D], x0[m.X_VF_Q])),
                          p_meas_pu=float(aux[m.A_P_PU]), q_meas_pu=float(aux[m.A_Q_PU]),
                          residual=residual)
