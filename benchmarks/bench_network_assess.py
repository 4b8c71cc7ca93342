"""What the n-port assessment costs (issue 29's bound: 10 devices x 320 frequencies <= 2 s CPU).

Ten seed-type synthetic devices (``tests/test_network_assess.py``'s ``_devices``, seed 3) on
R-L feeders (its ``_mapping(10)``), exact scans on 320 frequencies over +-1000 Hz: the CPU time
(``time.process_time``, median of 3, after a warm-up) of :func:`apsam.network.assess_network`,
against the baseline measured in the same run: the single-port :func:`apsam.assess.assess` of
one of the devices on the same frequencies behind the same feeder's R-L (the one-port work the
n-port assessment repeats per device), and the ratio per device.

Run: ``OPENBLAS_NUM_THREADS=1 python3 benchmarks/bench_network_assess.py`` (about 10 s).
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

from machine import machine  # noqa: E402
from test_network_assess import F1, _devices, _mapping  # noqa: E402

from apsam.assess import assess  # noqa: E402
from apsam.grid import SeriesRLC  # noqa: E402
from apsam.network.assess import assess_network  # noqa: E402
from apsam.network.description import network_from_mapping  # noqa: E402
from apsam.synthetic import devices as sy  # noqa: E402


def _cpu(fun, repeat: int = 3):
    fun()
    times = []
    for _ in range(repeat):
        t = time.process_time()
        out = fun()
        times.append(time.process_time() - t)
    return statistics.median(times), out


def main() -> None:
    print(f"machine: {machine()}")
    devs = _devices(np.random.default_rng(3), 10)
    net = network_from_mapping(_mapping(10))
    f = np.linspace(-1000.0, 1000.0, 321)[:320] + 0.5
    scans = [sy.admittance_response(d, f, F1) for d in devs]
    t_net, a = _cpu(lambda: assess_network(scans, net))
    t_one, b = _cpu(lambda: assess(scans[0], SeriesRLC(0.02 + 0.01, 1e-3 + 0.2e-3)))
    print(f"10 devices x {f.size} frequencies: assess_network {t_net:.2f} CPU s (bound 2 s; "
          f"resolved {a.resolved}, {a.rhp_zeros} RHP zeros)")
    print(f"baseline, one device single-port assess: {t_one:.2f} CPU s (resolved "
          f"{b.resolved}); per device the n-port costs {t_net / 10 / t_one:.2f}x it")


if __name__ == "__main__":
    main()
