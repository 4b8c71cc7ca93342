"""Benchmark of the network kernel (emt.farm): cost per device-second against the
single-device kernel, and the cost of the operating point and linearisation of the whole.

For N = 1, 10, 50 separate seed-type DFIGs (paper-hil, each behind its own unit transformer)
on one 35 kV collector bus (shunt C) fed by one branch from the infinite bus (0.1 pu on the
farm's rating), in one process:

* CPU seconds of a 1 s run at dt = 20 us (50000 RK4 steps; best of 3), after a warm-up run that
  loads or compiles the kernel; simulated seconds per CPU second; CPU cost per
  device-second, and its ratio to the single-device kernel (``emt.devices.dfig.kernel.
  run_grid``, the same turbine against an infinite bus, the same steps, same process);
* CPU seconds of the operating point (Newton with exact Jacobians), of the A matrix alone
  and of the whole linearisation (A, eigenvalues, participation factors: LAPACK's
  eigenvectors and their inverse dominate at 50 devices).

Run: ``python benchmarks/bench_farm.py`` (about a minute on the project's 2-core machine).
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from machine import cpu_name as _machine  # noqa: E402

from emt.devices.dfig import kernel  # noqa: E402
from emt.devices.dfig.packing import state_scales  # noqa: E402
from emt.farm import linear  # noqa: E402
from emt.farm.description import network_from_mapping  # noqa: E402
from emt.farm.equilibrium import operating_point  # noqa: E402
from emt.farm.packing import pack_network  # noqa: E402
from emt.farm.simulation import simulate  # noqa: E402
from emt.scenario import load_scenario  # noqa: E402

UNIT = {"grid": {"r_line_ohm": 0.0, "l_line_h": 0.0, "cs": 0.0}}
DT, T_SIM = 20e-6, 1.0
#: Repetitions of each timed run (the fastest counts: the machine is shared).
REPEAT = 3


def _network(n: int):
    z_b = 35.0**2 / (2.1 * n)                   # ohm, 35 kV on the farm's rating (MVA)
    return network_from_mapping({
        "scenario": {"network": f"bench-{n}"},
        "bus": [{"name": "inf", "v_kv": 35.0, "infinite": True},
                {"name": "col", "v_kv": 35.0, "c_shunt_f": 1e-6}],
        "branch": [{"from": "inf", "to": "col", "r_ohm": 0.01 * z_b,
                    "l_h": 0.1 * z_b / (2 * np.pi * 50)}],
        "device": [{"name": f"wt{k}", "bus": "col", "scenario": "paper-hil", "set": UNIT}
                   for k in range(n)]}, "bench")


def _cpu(fun, repeat: int = 1):
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.process_time()
        out = fun()
        best = min(best, time.process_time() - t0)
    return best, out


def _single_device() -> float:
    """CPU s of the single-device kernel for the same steps."""
    sc = load_scenario("paper-hil", [f"grid.{k}={v!r}" for k, v in UNIT["grid"].items()])
    op = sc.device.operating_point(sc.params)
    n_steps = round(T_SIM / DT)
    bounds = 50.0 * state_scales(sc.params)
    # record every 10th step, as the network runs below (a recorded step costs one more
    # right-hand side evaluation)
    args = (op.x0, op.p_grid, np.zeros((0, 3)), np.zeros((0, 3)), 0.0, DT, n_steps, 10, bounds)
    kernel.run_grid(*args, *kernel.allocate(n_steps, 10))      # load or compile
    cpu, _ = _cpu(lambda: kernel.run_grid(*args, *kernel.allocate(n_steps, 10)), REPEAT)
    return cpu


def main() -> None:
    print(f"machine: {_machine()} ({platform.system()}, Python {platform.python_version()})")
    base = _single_device()
    print(f"single-device kernel: {T_SIM / base:.1f} simulated s per CPU s "
          f"({base / T_SIM:.3f} CPU s per device-second)")
    for n in (1, 10, 50):
        fp = pack_network(_network(n))
        t_op, op = _cpu(lambda fp=fp: operating_point(fp))
        t_a, _ = _cpu(lambda fp=fp, op=op: linear.state_matrix(fp, op.x0, op.pdev))
        t_lin, e = _cpu(lambda fp=fp, op=op: linear.eigen(fp, op.x0, op.pdev))
        simulate(fp, op, 10 * DT, dt=DT)                           # load or compile
        t_run, run = _cpu(lambda fp=fp, op=op: simulate(fp, op, T_SIM, dt=DT, decimate=10),
                          REPEAT)
        assert not run.diverged
        per_dev = t_run / (n * T_SIM)
        print(f"N = {n:2d}: {e.a.shape[0]:4d} states; run {T_SIM / t_run:7.2f} simulated s per "
              f"CPU s, {per_dev:.3f} CPU s per device-second, "
              f"{per_dev / (base / T_SIM):.2f}x the single-device kernel; operating point "
              f"{t_op:.2f} CPU s ({op.iterations} Newton steps), A matrix {t_a:.2f} CPU s, "
              f"A + eigenvalues + participation {t_lin:.2f} CPU s")


if __name__ == "__main__":
    main()
