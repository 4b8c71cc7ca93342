"""Benchmark of the EMT kernel (issue 3, acceptance): speed, baseline, compile time.

Prints, for the paper-sim scenario on one core:

* simulated seconds per wall second of the numba RK4 kernel at dt = 20 us and 50 us
  (CPU time of the process is printed too: the machine may be shared);
* the same right-hand side under ``scipy.integrate.solve_ivp`` (RK45) at ``max_step = dt``
  and at the loosest tolerance whose error is no larger than the kernel's at 20 us (the
  error of each run against a DOP853 reference at rtol 1e-13), as ratios to the kernel;
* numba compile time, cold (empty cache directory) and warm (cache populated), measured in
  fresh subprocesses.

Run: ``python benchmarks/bench_emt.py`` (about a minute).
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import emt  # noqa: E402
from emt.devices.dfig import kernel  # noqa: E402
from emt.devices.dfig import model as m  # noqa: E402
from emt.devices.dfig.packing import state_scales  # noqa: E402


def _kernel_speed(sc, op, dt, t_sim):
    n = round(t_sim / dt)
    out = kernel.allocate(n, 50)
    bounds = 1e3 * state_scales(sc.params)
    args = (op.x0, op.p_grid, np.zeros((0, 3)), m.empty_tones(), 0.0, dt, n, 50, bounds, *out)
    kernel.run_grid(*args)  # warm
    w0, c0 = time.perf_counter(), time.process_time()
    kernel.run_grid(*args)
    return t_sim / (time.perf_counter() - w0), t_sim / (time.process_time() - c0)


def _kernel_final(op, x_start, dt, t_end):
    n = round(t_end / dt)
    out = kernel.allocate(n, n)
    kernel.run_grid(x_start, op.p_grid, np.zeros((0, 3)), m.empty_tones(), 0.0, dt, n, n,
                    np.full(m.N_STATES, np.inf), *out)
    return out[1][1]


def _compile_times():
    code = textwrap.dedent("""
        import time, numpy as np
        t0 = time.perf_counter()
        import emt
        from emt import kernel, model as m
        sc = emt.load_scenario("paper-sim"); op = emt.operating_point(sc)
        out = kernel.allocate(10, 1)
        kernel.run_grid(op.x0, op.p_grid, np.zeros((0, 3)), m.empty_tones(), 0.0, 2e-5, 10,
                        1, np.full(18, np.inf), *out)
        print(time.perf_counter() - t0)
    """)
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(REPO))
        times = []
        for _ in range(2):
            r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                               text=True, check=True)
            times.append(float(r.stdout.split()[-1]))
    return times


def main():
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    print(f"machine: {platform.platform()}, {platform.processor() or platform.machine()}, "
          f"python {platform.python_version()}, {os.cpu_count()} cpus "
          f"(load average {os.getloadavg()[0]:.2f})")
    sc = emt.load_scenario("paper-sim")
    op = emt.operating_point(sc)
    for dt in (20e-6, 50e-6):
        wall, cpu = _kernel_speed(sc, op, dt, 20.0)
        print(f"kernel RK4 dt = {dt * 1e6:.0f} us: {wall:8.1f} simulated s / wall s "
              f"({cpu:.1f} per CPU s)")

    # accuracy comparison on a perturbed start (all modes excited), 0.2 s
    scales = state_scales(sc.params)
    rng = np.random.default_rng(1)
    x_start = op.x0 + 1e-3 * scales * rng.standard_normal(m.N_STATES)
    x_start[[m.X_VC_D, m.X_VC_Q]] = 0.0
    t_end = 0.2
    dx = np.empty(m.N_STATES)
    aux = np.empty(m.N_AUX)
    tones = m.empty_tones()
    p = op.p_grid

    def f(t, x):
        m.rhs_grid(t, x, p, tones, dx, aux)
        return dx.copy()

    ref = solve_ivp(f, (0, t_end), x_start, method="DOP853", rtol=1e-13,
                    atol=1e-13 * scales).y[:, -1]

    def err(x):
        return float(np.max(np.abs(x - ref) / scales))

    dt = 20e-6
    w0 = time.perf_counter()
    x_rk4 = _kernel_final(op, x_start, dt, t_end)
    t_rk4 = time.perf_counter() - w0
    e_rk4 = err(x_rk4)
    print(f"kernel RK4 20 us over {t_end} s: error {e_rk4:.2e} (pu), {t_rk4 * 1e3:.2f} ms")
    w0 = time.perf_counter()
    sol = solve_ivp(f, (0, t_end), x_start, method="RK45", max_step=dt, rtol=1e-3,
                    atol=1e-6 * scales)
    t_ms = time.perf_counter() - w0
    print(f"solve_ivp RK45 max_step = dt: error {err(sol.y[:, -1]):.2e}, {t_ms * 1e3:.1f} ms "
          f"= {t_ms / t_rk4:.0f} x the kernel")
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13):
        w0 = time.perf_counter()
        sol = solve_ivp(f, (0, t_end), x_start, method="RK45", rtol=rtol, atol=rtol * scales)
        t_tol = time.perf_counter() - w0
        e = err(sol.y[:, -1])
        print(f"  solve_ivp RK45 rtol = {rtol:g}: error {e:.2e}, {t_tol * 1e3:.1f} ms")
        if e <= e_rk4:
            print(f"solve_ivp RK45 rtol = {rtol:g} (error {e:.2e} <= kernel's): "
                  f"{t_tol * 1e3:.1f} ms = {t_tol / t_rk4:.0f} x the kernel "
                  f"({sol.nfev} evaluations)")
            break
    else:
        print(f"solve_ivp RK45 never reached the kernel's error; at rtol 1e-13 (error "
              f"{e:.2e}) it takes {t_tol / t_rk4:.0f} x the kernel's time")
    cold, warm = _compile_times()
    print(f"numba import + compile + first run: cold {cold:.1f} s, warm (cached) {warm:.1f} s")


if __name__ == "__main__":
    main()
