"""Operating point, kernel, events, divergence and the pure-Python path of emt/."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import emt
from emt.devices.dfig import kernel
from emt.devices.dfig import model as m
from emt.devices.dfig.equilibrium import phasor_solution, scaled_rhs
from emt.devices.dfig.events import ParameterStep, VoltageDip, event_table, parse_event
from emt.devices.dfig.packing import bases, state_scales
from emt.errors import InputError

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def sim():
    sc = emt.load_scenario("paper-sim")
    return sc, emt.operating_point(sc)


@pytest.fixture(scope="module")
def hil():
    sc = emt.load_scenario("paper-hil")
    return sc, emt.operating_point(sc)


@pytest.mark.parametrize("name", ["sim", "hil"])
def test_operating_point_residual_and_power(name, request):
    sc, op = request.getfixturevalue(name)
    b = bases(sc.params)
    dx = np.empty(m.N_STATES)
    aux = np.empty(m.N_AUX)
    m.rhs_grid(0.0, op.x0, op.p_grid, m.empty_tones(), dx, aux)
    # issue item 7: scaled residual <= 1e-10, recomputed here from the RHS itself
    assert np.max(np.abs(dx / (b.w_rad * state_scales(sc.params)))) <= 1e-10
    # the requested stator power and terminal voltage (relative 1e-9: root tolerance)
    assert op.p_stator_w == pytest.approx(sc.params.operating.p_pu * b.s_va, rel=1e-9)
    assert abs(op.q_stator_var) <= 1e-9 * b.s_va
    assert abs(op.v_terminal) == pytest.approx(b.v_peak, rel=1e-9)
    # the bus is the frame's reference: real voltage
    assert op.v_bus.imag == 0.0
    # power flow across the network: P_terminal - P_bus = R |i|^2 (lossless C, L)
    r, _, _ = emt.devices.dfig.packing.network_rlc(sc.params)
    i_g = -op.i_terminal
    p_bus = 1.5 * (op.v_bus * np.conj(i_g)).real
    assert op.p_w - p_bus == pytest.approx(1.5 * r * abs(i_g) ** 2, rel=1e-8)


@pytest.mark.parametrize("name", ["sim", "hil"])
def test_phasor_steady_state_solves_the_ode(name, request):
    # the closed-form phasor solution (complex algebra of the steady state) is derived
    # independently of the time-domain right-hand side: it must be its equilibrium
    sc, op = request.getfixturevalue(name)
    x, _, _ = phasor_solution(sc.params)
    res, _ = scaled_rhs(m.rhs_grid, x, op.p_grid, state_scales(sc.params), op.p_grid[m.P_W1])
    assert np.max(np.abs(res)) < 1e-12  # rounding of ~100 operations on O(1) numbers


@pytest.mark.parametrize("name", ["sim", "hil"])
def test_unperturbed_run_stays_put(name, request):
    sc, op = request.getfixturevalue(name)
    res = emt.simulate(sc, 0.2, op=op)
    scale = state_scales(sc.params)
    dev = max(np.max(np.abs(res.channels[n] - op.x0[k]) / scale[k])
              for k, n in enumerate(m.STATE_NAMES))
    # residual 1e-10 per second of drift at most, integrated over 0.2 s: < 1e-9 (pu)
    assert dev < 1e-9
    assert not res.diverged


def test_device_rig_stays_put(sim):
    sc, op = sim
    run = emt.simulate_device(sc, 0.1, dt=20e-6, op=op)
    i_dq = run.i_ab * np.exp(-1j * 2 * np.pi * 50.0 * run.t)
    # the device's equilibrium against the op's terminal voltage is the grid-connected one
    assert np.max(np.abs(i_dq - op.i_terminal)) < 1e-8 * bases(sc.params).i_peak
    assert np.allclose(run.v_ab * np.exp(-1j * 2 * np.pi * 50.0 * run.t), op.v_terminal,
                       rtol=0, atol=1e-9)


def test_abc_reconstruction_balanced(sim):
    sc, op = sim
    res = emt.simulate(sc, 0.04, op=op, decimate=1)
    ch = res.channels
    # balanced three-wire: i_a + i_b + i_c = 0 and the peak equals |i_g|
    assert np.max(np.abs(ch["i_a"] + ch["i_b"] + ch["i_c"])) < 1e-9 * np.max(np.abs(ch["i_a"]))
    assert np.max(ch["i_a"]) == pytest.approx(abs(op.i_terminal), rel=1e-3)


def test_events_compile_and_dc_energy_balance(sim):
    sc, op = sim
    p = op.p_grid
    tab = event_table(sc.params, [parse_event("rsc.kp=0.1@0.05"), VoltageDip(0.2, 0.02, 0.04),
                                  ParameterStep("grid.cs", 1e-3, 0.06)],
                      ir_ref=complex(p[m.P_IRD_REF], p[m.P_IRQ_REF]), icq_ref=0.0,
                      v_src=op.v_bus)
    zb = bases(sc.params).z_ohm
    rows = {(round(t, 9), int(i)): v for t, i, v in tab}
    assert rows[(0.05, m.P_KRP_D)] == pytest.approx(0.1 * zb)
    assert rows[(0.05, m.P_KRP_Q)] == pytest.approx(0.1 * zb)
    assert rows[(0.02, m.P_VSCALE)] == 0.8 and rows[(0.04, m.P_VSCALE)] == 1.0
    assert rows[(0.06, m.P_INV_CS)] == pytest.approx(1e3)
    res = emt.simulate(sc, 0.1, op=op, events=[VoltageDip(0.2, 0.02, 0.04)], decimate=1)
    # the dip moves the DC link; its stored energy must match the integrated power
    assert np.ptp(res.channels["v_dc"]) > 1.0
    assert res.dc_energy_error < 1e-4  # trapezoid on 20 us samples, smooth power: << 1e-4


@pytest.mark.parametrize("text", ["operating.speed_pu=0.9@0.1", "solver.dt_s=1e-5@0.1",
                                  "rsc.kp=0.1@-1", "rsc.kp=0.1@x"])
def test_bad_events(text):
    with pytest.raises(InputError, match="event"):
        parse_event(text)


def test_divergence_stops_and_names_state(sim):
    sc, op = sim
    tight = sc.with_overrides(["solver.bound_pu=1.5"])
    with pytest.warns(RuntimeWarning, match="diverged"):
        res = emt.simulate(tight, 0.3, op=op, events=[VoltageDip(0.9, 0.05, 0.25)])
    assert res.diverged and res.diverged_state in m.STATE_NAMES
    assert 0.05 < res.t_stop < 0.3 and res.t[-1] == pytest.approx(res.t_stop)
    assert np.isfinite(res.channels["i_a"]).all()
    # kernel level: a state past its bound (or NaN) stops at the first step; the first
    # offending index is named and the last row holds the offending state
    bounds = state_scales(sc.params) * 50
    for bad in (1e9, np.nan):
        x0 = op.x0.copy()
        x0[m.X_VDC] = bad
        out = kernel.allocate(10, 1)
        rows = kernel.run_grid(x0, op.p_grid, np.zeros((0, 3)), m.empty_tones(), 0.0, 2e-5,
                               10, 1, bounds, *out)
        assert rows == 2 and out[3][0] == 1
        k = int(out[3][1])
        last = out[1][1]
        assert not abs(last[k]) <= bounds[k]
        assert all(abs(last[i]) <= bounds[i] for i in range(k))


SCRIPT = textwrap.dedent("""
    import sys
    import numpy as np
    import emt
    sc = emt.load_scenario("paper-sim")
    res = emt.simulate(sc, 2e-3, events=["rsc.kp=0.1@0.0005", emt.VoltageDip(0.1, 1e-3, 2e-3)],
                       decimate=1)
    dev = emt.simulate_device(sc, 2e-3, dt=2e-5, tones_hz=[30.0, -70.0],
                              tone_phasors=[5.0, 3j])
    x = np.column_stack([res.channels[n] for n in emt.devices.dfig.model.STATE_NAMES])
    np.savez(sys.argv[1], x=x, i=dev.i_ab)
""")


def test_pure_python_path_matches_jit(tmp_path):
    env = dict(os.environ, NUMBA_DISABLE_JIT="1", PYTHONPATH=str(REPO))
    out_py = tmp_path / "py.npz"
    out_jit = tmp_path / "jit.npz"
    subprocess.run([sys.executable, "-c", SCRIPT, str(out_py)], check=True, env=env,
                   timeout=300)
    env["NUMBA_DISABLE_JIT"] = "0"
    subprocess.run([sys.executable, "-c", SCRIPT, str(out_jit)], check=True, env=env,
                   timeout=300)
    a, b = np.load(out_py), np.load(out_jit)
    scale = state_scales(emt.load_scenario("paper-sim").params)
    # same arithmetic; LLVM vs CPython libm may differ by an ulp (~1e-16) per operation,
    # which 100 steps of a non-stiff, (at these gains) slowly growing system keep << 1e-10
    assert np.max(np.abs(a["x"] - b["x"]) / scale) < 1e-10
    assert np.max(np.abs(a["i"] - b["i"])) < 1e-8 * np.max(np.abs(a["i"]))


def test_one_mass_shaft_option(sim):
    sc, op_fixed = sim
    heavy = sc.with_overrides(["machine.inertia_h_s=3.0"])
    op = emt.operating_point(heavy)
    # same equilibrium as with the speed fixed (the shaft torque balances it exactly)
    np.testing.assert_allclose(op.x0, op_fixed.x0, rtol=0, atol=1e-9 * np.max(np.abs(op.x0)))
    res = emt.simulate(heavy, 0.2, op=op)
    assert np.ptp(res.channels["w_r"]) < 1e-9 * op.x0[m.X_WR]
    # a dip slows or speeds the rotor: the torque imbalance integrates into the speed
    res = emt.simulate(heavy, 0.2, op=op, events=[VoltageDip(0.3, 0.05, 0.1)])
    assert np.ptp(res.channels["w_r"]) > 1e-4 * op.x0[m.X_WR]
    # with a huge inertia the shaft decouples: the other eigenvalues tend to fixed speed
    fixed = np.sort_complex(emt.closed_loop_eigen(sc, op_fixed).eigenvalues)
    ev = emt.closed_loop_eigen(sc.with_overrides(["machine.inertia_h_s=1e6"])).eigenvalues
    assert ev.size == fixed.size + 1
    ev = np.sort_complex(np.delete(ev, np.argmin(np.abs(ev))))
    np.testing.assert_allclose(ev, fixed, rtol=0, atol=1e-3 * np.max(np.abs(fixed)))
