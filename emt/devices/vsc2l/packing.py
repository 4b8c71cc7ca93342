"""From the parameter groups to the kernel's packed vector, and the states' scales."""

from __future__ import annotations

import numpy as np

from emt.network import SeriesBranch

from . import model as m
from .params import Params, bases, grid_rlc


def network(params: Params) -> SeriesBranch:
    """The grid branch seen from the PCC (SI, 220 kV side): :func:`.params.grid_rlc`."""
    r, ell, c = grid_rlc(params)
    return SeriesBranch(r_ohm=r, l_h=ell, c_f=c)


def pack(params: Params, v_src: complex = 0j) -> np.ndarray:
    """The packed parameter vector (:mod:`.model` layout).

    Parameters
    ----------
    params : Params
    v_src : complex
        The rig's source in its dq frame, V (PCC side): the infinite bus when
        grid-connected, the ideal PCC source in the terminal rig.
    """
    b = bases(params)
    f, tr, pl, pw, cu = params.filter, params.transformer, params.pll, params.power, \
        params.current
    lb = b.z_ohm / b.w_rad
    rg, lg, cg = grid_rlc(params)
    n = b.ratio
    p = np.zeros(m.N_PARAMS)
    p[m.P_W1] = b.w_rad
    p[m.P_VB] = b.v_peak
    p[m.P_INV_VB] = 1.0 / b.v_peak
    p[m.P_INV_IB] = 1.0 / b.i_peak
    p[m.P_N] = n
    p[m.P_INV_N] = 1.0 / n
    p[m.P_RF] = f.r_pu * b.z_ohm
    p[m.P_LF] = f.l_pu * lb
    p[m.P_RTOT] = (f.r_pu + tr.r_pu) * b.z_ohm
    p[m.P_LTOT] = (f.l_pu + tr.x_pu) * lb
    p[m.P_INV_LTOT] = 1.0 / p[m.P_LTOT]
    p[m.P_RG] = rg
    p[m.P_LG] = lg
    p[m.P_RALL] = p[m.P_RTOT] + rg / n ** 2
    p[m.P_LALL] = p[m.P_LTOT] + lg / n ** 2
    p[m.P_INV_LALL] = 1.0 / p[m.P_LALL]
    p[m.P_INV_CS] = 0.0 if cg is None else 1.0 / cg
    p[m.P_VSRC_D] = complex(v_src).real
    p[m.P_VSRC_Q] = complex(v_src).imag
    p[m.P_VSCALE] = 1.0
    p[m.P_INV_HT] = 2.0 / params.converter.delay_s
    p[m.P_INV_TM] = 1.0 / params.measurement.t_filter_s
    p[m.P_INV_TPLL] = 1.0 / pl.t_filter_s
    p[m.P_KP_PLL] = pl.kp
    p[m.P_KI_PLL] = pl.ki
    p[m.P_P_REF] = pw.p_ref_pu
    p[m.P_Q_REF] = pw.q_ref_pu
    p[m.P_V_REF] = pw.v_ref_pu
    p[m.P_KP_P] = pw.kp_p
    p[m.P_KI_P] = pw.ki_p
    p[m.P_KP_Q] = pw.kp_q
    p[m.P_KI_Q] = pw.ki_q
    p[m.P_DROOP] = pw.droop
    p[m.P_INV_TDR] = 1.0 / pw.t_droop_s
    p[m.P_DROOP_MAX] = pw.droop_max_pu
    p[m.P_IMAX] = cu.i_max_pu
    p[m.P_KP_C] = cu.kp
    p[m.P_KI_C] = cu.ki
    p[m.P_LF_PU] = f.l_pu
    p[m.P_W_DELAY] = params.converter.delay_in_abc * b.w_rad
    return p


def state_scales(params: Params) -> np.ndarray:
    """A typical magnitude of every state (SI or pu as the state), for residuals, finite
    differences and divergence bounds."""
    b = bases(params)
    s = np.ones(m.N_STATES)
    s[[m.X_I_D, m.X_I_Q]] = b.i_peak
    s[[m.X_VC_D, m.X_VC_Q]] = b.v_pcc_peak
    s[[m.X_Z_D, m.X_Z_Q]] = b.v_peak
    s[m.X_DELTA] = np.pi
    return s
