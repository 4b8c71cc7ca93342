"""The sweep kernel's rotating tone phasors against the direct cos/sin source.

Reference: an RK4 loop written here in Python around the DFIG's ``rhs_device``, whose
source evaluates every tone as ``a exp(j w t)`` with a cos and a sin at each stage time (the
formulation the kernel had before it rotated phasors). The kernel must agree with it to
round-off: the rotations drift by ~1e-16 per multiply and are re-evaluated exactly every
``RENORM_STEPS`` steps, so over a run crossing two re-evaluations the states may differ by a
few 1e-13 of their scale; 1e-9 relative leaves room for the different summation order and
still fails on any wrong stage time (a half-step phase error of a 1 kHz tone moves the
currents by ~1e-2 of the tone's response).
"""

import numpy as np
import pytest

import emt
from emt.devices.dfig import kernel
from emt.devices.dfig import model as m
from emt.devices.dfig.packing import state_scales


@pytest.fixture(scope="module")
def dev():
    sc = emt.load_scenario("paper-sim", overrides=("rsc.kp=0.15",))
    return sc, emt.operating_point(sc)


def _python_rk4(x0, p, tones, dt, n_steps):
    x = np.array(x0, dtype=float)
    dx = np.empty(m.N_STATES)
    aux = np.empty(m.N_AUX)

    def f(t, y):
        m.rhs_device(t, np.ascontiguousarray(y), p, tones, dx, aux)
        return dx.copy()

    for k in range(n_steps):
        t = k * dt
        k1 = f(t, x)
        k2 = f(t + 0.5 * dt, x + 0.5 * dt * k1)
        k3 = f(t + 0.5 * dt, x + 0.5 * dt * k2)
        k4 = f(t + dt, x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    m.rhs_device(n_steps * dt, np.ascontiguousarray(x), p, tones, dx, aux)
    return x, aux.copy()


def test_rotating_phasors_equal_direct_tones(dev):
    sc, op = dev
    p = np.ascontiguousarray(op.p_device, dtype=float)
    # 20 tones over the seed's range, both signs, phases of every quadrant; 0.02 pu each
    f = np.linspace(-980.0, 1000.0, 20) + 0.25
    a = 0.02 * emt.devices.dfig.packing.bases(sc.params).v_peak * np.exp(1j * np.arange(20) * 2.1)
    tones = np.column_stack([f, a.real, a.imag])
    dt = 20e-6
    n = 2 * kernel.RENORM_STEPS + 123  # two exact re-evaluations inside the run
    out_t, out_x, out_aux, status = kernel.allocate(n, n)
    bounds = sc.params.solver.bound_pu * state_scales(sc.params)
    rows = kernel.run_device(op.x0, p, np.zeros((0, 3)), tones, 0.0, dt, n, n, bounds,
                             out_t, out_x, out_aux, status)
    assert rows == 2 and status[1] == -1
    x_ref, aux_ref = _python_rk4(op.x0, p, tones, dt, n)
    scale = state_scales(sc.params)
    # the tones moved the state well away from the operating point (the test can fail)
    assert np.max(np.abs(x_ref - op.x0) / scale) > 1e-4
    assert np.max(np.abs(out_x[1] - x_ref) / scale) < 1e-9
    # the recorded terminal voltage is the source with its tones at the last step
    vt = out_aux[1, m.A_VT_D] + 1j * out_aux[1, m.A_VT_Q]
    vt_ref = aux_ref[m.A_VT_D] + 1j * aux_ref[m.A_VT_Q]
    assert abs(vt - vt_ref) < 1e-9 * abs(vt_ref)
