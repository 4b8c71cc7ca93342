"""Benchmark of the virtual multi-port sweep (sweep.multiport, ``apsam sweep --scenario
wind-farm --network-at``): the measured network admittance against the exact one.

For the wind-farm network over the full default plan (the seed plan, -1000 to 1000 Hz, 280
frequencies; the default injection: 0.01 pu, 3 s settling, mirror, multitone, adaptive
step), in one process:

* (a) seen from every device entry (the three feeder buses: 10 ports, the reduced network
  passive; 0 and 100 Hz left out, where Y_net is unbounded), and
* (b) seen from one device entry (wt08; the other nine DFIGs running inside),

CPU seconds of the measurement (after a warm-up run that loads or compiles the kernel), its
runs, simulated seconds and steps (the reduced network's step for the plan:
:func:`emt.farm.network_port.mode_step`), and the largest
``||Y_meas - Y_exact||_2 / ||Y_exact||_2`` over the plan (exact:
:meth:`emt.farm.network_port.NetworkPorts.admittance`), with the frequency where it is
reached.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_network_sweep.py`` (a few minutes on
the project's 2-core machine).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from machine import cpu_name as _machine  # noqa: E402  (the script's folder is on the path)

from emt.farm.network_port import network_ports, port_indices, reduced_network  # noqa: E402
from emt.farm.report import solve_network  # noqa: E402
from sweep.multiport import measure_network  # noqa: E402
from sweep.plan import explicit_plan, make_plan, seed_plan  # noqa: E402

#: ``cond(Y_net)`` above which a frequency is left out (as ``apsam sweep --network-at``).
SINGULAR_COND = 1e12
CASES = (("every device (3 feeder buses)", ["feeder-a", "feeder-b", "feeder-c"]),
         ("one device (wt08)", ["wt08"]))


def main() -> None:
    fp, op, _ = solve_network("wind-farm")
    # warm-up: load or compile the kernel with tones outside the timing
    measure_network(reduced_network(fp, op, [7]), explicit_plan("60", 50), settle_s=0.0)
    plan = seed_plan(50)
    print(f"machine: {_machine()}")
    print(f"plan: {plan.name}, {len(plan)} frequencies")
    print(f"{'ports':32s} {'p':>3s} {'freqs':>5s} {'runs':>5s} {'sim s':>7s} {'dt us':>11s} "
          f"{'CPU s':>7s} {'max err/||Y||':>13s} {'at Hz':>7s}")
    for label, names in CASES:
        ks = port_indices(fp, names)
        net = network_ports(fp, op, ks)
        sing = np.linalg.cond(net.admittance(plan.freq_hz)) > SINGULAR_COND
        kept = make_plan([f for f, s in zip(plan.freqs, sing, strict=True) if not s],
                         plan.f1_hz, plan.name)
        red = reduced_network(fp, op, ks, freq_hz=kept.freq_hz)
        cpu = time.process_time()
        res = measure_network(red, kept)
        cpu = time.process_time() - cpu
        y = net.admittance(res.freq_hz)
        err = np.array([np.linalg.norm(a - b, 2) / np.linalg.norm(b, 2)
                        for a, b in zip(res.matrix, y, strict=True)])
        k = int(np.argmax(err))
        runs = res.meta["runs"]
        dts = f"{runs['dt_s']['min'] * 1e6:.1f}-{runs['dt_s']['max'] * 1e6:.1f}"
        print(f"{label:32s} {len(ks):3d} {len(kept):5d} {runs['n_runs']:5d} "
              f"{runs['simulated_s']:7.0f} {dts:>11s} {cpu:7.1f} {err[k]:13.2e} "
              f"{res.freq_hz[k]:7g}")


if __name__ == "__main__":
    main()
