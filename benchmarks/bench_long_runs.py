"""Long runs: time and peak memory of chunked runs against the one-piece in-memory run.

Each configuration runs in its own process (``ru_maxrss`` is a per-process high-water mark):

* ``memory``  — :func:`emt.simulate` (the record kept in memory; the baseline);
* ``null``    — `simulate_stream` (DFIG) into a sink that keeps nothing (the
  cost of chunking and of the run-time checks alone);
* ``parts``   — :func:`emt.devices.dfig.simulation.simulate_stream` into NPZ parts on disk (all 47
  channels), as ``apsam simulate --out`` does for records above the memory budget.

Reported: CPU (``time.process_time``) and wall seconds of the run, peak RSS (MiB), and the
CPU ratio against ``memory`` at the same length. Memory of the chunked runs must not grow
with the length; the in-memory run's grows linearly.

Usage: ``python3 benchmarks/bench_long_runs.py [--lengths 10,60]`` (about a minute).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile

CHILD = r"""
import json, resource, sys, tempfile, time
import emt
from emt.recording import NullSink, PartsWriter
from emt.devices.dfig.simulation import channel_names, simulate_stream
kind, t_end = sys.argv[1], float(sys.argv[2])
sc = emt.load_scenario("paper-sim")
op = emt.operating_point(sc)
emt.simulate(sc, 0.01, op=op)                      # compile / load the cached kernel
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
c0, w0 = time.process_time(), time.perf_counter()
if kind == "memory":
    emt.simulate(sc, t_end, op=op)
elif kind == "null":
    simulate_stream(sc, t_end, NullSink(), op=op)
else:
    with tempfile.TemporaryDirectory() as d:
        w = PartsWriter(d + "/rec", channel_names(), {})
        s = simulate_stream(sc, t_end, w, op=op)
        w.close(s.status)
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"cpu_s": cpu, "wall_s": wall, "peak_mib": peak / 1024,
                  "before_run_mib": base / 1024}))
"""


def run(kind: str, t_end: float) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, kind, str(t_end)], check=True,
                         capture_output=True, text=True, cwd=tempfile.gettempdir())
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lengths", default="10,60", help="simulated seconds, comma-separated")
    args = ap.parse_args(argv)
    lengths = [float(x) for x in args.lengths.split(",")]
    print(f"machine: {platform.node()} {platform.machine()} {platform.processor() or ''}, "
          f"python {platform.python_version()}; paper-sim, dt 20 us, decimate 5")
    print(f"{'t_end s':>8} {'kind':>7} {'cpu s':>7} {'wall s':>7} {'peak MiB':>9} "
          f"{'cpu/memory':>10}")
    for t_end in lengths:
        res = {k: run(k, t_end) for k in ("memory", "null", "parts")}
        for k, r in res.items():
            print(f"{t_end:8g} {k:>7} {r['cpu_s']:7.2f} {r['wall_s']:7.2f} "
                  f"{r['peak_mib']:9.0f} {r['cpu_s'] / res['memory']['cpu_s']:10.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
