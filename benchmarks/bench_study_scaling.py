"""Wall time of a parameter study (``apsam.app.study.run_study``) vs the number of workers.

Runs the same study with 1 and 2 local workers (one operating point per task, one adaptive
sweep per point) and optionally on a ``distributed.LocalCluster`` on loopback with 2
single-threaded worker processes; prints the wall times, the speed-up against 1 worker
measured in the same run, and checks that every run gives identical results (wall times
aside).

Run: ``python3 benchmarks/bench_study_scaling.py`` (8 points of paper-hil), or
``python3 benchmarks/bench_study_scaling.py --full --no-serial --dask`` for the 42-point
acceptance study (rsc.kp = 0.08:0.2:0.02 x grid.cs = 600..1200 uF) locally and on Dask.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

SMALL = (("rsc.kp", ("0.1", "0.2")), ("grid.cs", ("0.0006", "0.0008", "0.001", "0.0012")))
FULL = ("rsc.kp=0.08:0.2:0.02", "grid.cs=600e-6,700e-6,800e-6,900e-6,1000e-6,1200e-6")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--full", action="store_true", help="the 42-point acceptance grid")
    ap.add_argument("--no-serial", action="store_true", help="skip the 1-worker run")
    ap.add_argument("--dask", action="store_true", help="also on a LocalCluster")
    ap.add_argument("--out", default=None, help="keep the study directories here")
    args = ap.parse_args()
    from apsam.app.study import parse_grid_param, run_study, summary, without_timing

    axes = [parse_grid_param(g) for g in FULL] if args.full else list(SMALL)
    n = 1
    for _, v in axes:
        n *= len(v)
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python "
          f"{platform.python_version()}; study paper-hil, {n} points, --truth")
    base = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="study_"))
    runs = {}
    configs = [] if args.no_serial else [("local-1", {"workers": 1})]
    configs.append(("local-2", {"workers": 2}))
    cluster = None
    if args.dask:
        from distributed import LocalCluster

        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        configs.append(("dask-2", {"executor": "dask", "scheduler": cluster.scheduler_address}))
    try:
        for name, kw in configs:
            t0 = time.perf_counter()
            recs = run_study("paper-hil", axes, base / name, truth=True, **kw)
            wall = time.perf_counter() - t0
            runs[name] = (wall, recs)
            s = summary(recs)
            print(f"{name:8s} wall {wall:8.1f} s  ok {s['ok']}/{s['points']}  converged "
                  f"{s['converged']}  agreement {s.get('agree')}/{s['ok']}")
    finally:
        if cluster is not None:
            cluster.close()
    ref_name = "local-1" if "local-1" in runs else "local-2"
    ref_wall, ref = runs[ref_name]
    for name, (wall, recs) in runs.items():
        same = without_timing(recs) == without_timing(ref)
        print(f"{name:8s} speed-up vs {ref_name} {ref_wall / wall:5.2f}x; results identical "
              f"to {ref_name}: {same}")
    s = summary(ref)
    print(json.dumps({k: v for k, v in s.items() if k != "disagreements"}))
    for d in s.get("disagreements", []):
        print("disagreement:", d)
    print(f"results in {base}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
