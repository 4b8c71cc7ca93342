"""Adaptive sweep vs a uniform 0.5 Hz sweep of the same range (-1000, 1000) Hz.

For paper-sim at Krp = 0.15 and 0.1 and paper-hil at Cs = 800 uF: the critical pole of
APSAM on each sweep against the eigenvalue of the linearised closed loop (the reference:
the stationary image ``sigma + j(w1 +- w_d)`` of a dq mode, whichever is nearest the
estimate), the number of frequency points (measured or mirrored, as written to the file),
the number of EMT runs and the wall time. Both sweeps run on the same rig in the same
process with the same number of workers.

Acceptance (issue 7): the adaptive sweep's |d sigma|, |d omega| are no worse than the
uniform sweep's (or within the tolerances asked of it) with at most a third of its points.

Run: ``python3 benchmarks/bench_adaptive.py [--workers N] [--tol-sigma 1/s --tol-omega rad/s]``
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import time
import warnings

import numpy as np

from apsam.app import models

CASES = (("paper-sim", ("rsc.kp=0.15",)), ("paper-sim", ("rsc.kp=0.1",)),
         ("paper-hil", ("grid.cs=800e-6",)))


def reference_pole(eig, f1_hz: float, sigma: float, omega: float) -> tuple[float, float]:
    """Stationary image of an oscillatory closed-loop eigenvalue nearest an estimate."""
    w1 = 2 * math.pi * f1_hz
    cands = [(lam.real, w1 + s * abs(lam.imag)) for lam in np.asarray(eig.eigenvalues)
             if lam.imag > 1e-6 for s in (1, -1)]
    return min(cands, key=lambda c: abs(c[0] - sigma) + abs(c[1] - omega))


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--tol-sigma", type=float, default=0.01, help="1/s")
    ap.add_argument("--tol-omega", type=float, default=0.2, help="rad/s")
    args = ap.parse_args()
    import emt
    from apsam.app.adaptive import adaptive_sweep
    from apsam.assess import assess
    from sweep import run_sweep, scenario_rig, uniform_plan

    print(f"adaptive tolerances: {args.tol_sigma} 1/s, {args.tol_omega} rad/s")
    print(f"machine: {platform.machine()} {platform.processor() or ''}, "
          f"{os.cpu_count()} cores, python {platform.python_version()}")
    hdr = (f"{'case':28s} {'sweep':9s} {'points':>6s} {'runs':>5s} {'wall s':>7s} "
           f"{'stable':>6s} {'res':>5s} {'sigma':>9s} {'omega':>9s} {'|ds|':>8s} {'|dw|':>8s}")
    print(hdr)
    ok_all = True
    for scen, ov in CASES:
        rig = scenario_rig(scen, ov)
        rig.warm_up()
        eig = emt.closed_loop_eigen(rig.device)
        grid = models.grid_impedance(rig.device)
        rows = {}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            yu = run_sweep(rig, uniform_plan("0.5", "-1000", "1000", rig.f1_hz),
                           workers=args.workers)
            wu = time.perf_counter() - t0
            au = assess(yu, grid)
            t0 = time.perf_counter()
            ya = adaptive_sweep(rig, workers=args.workers, tol_sigma=args.tol_sigma,
                                tol_omega=args.tol_omega)
            wa = time.perf_counter() - t0
            aa = assess(ya, grid)
        for name, y, a, wall in (("uniform", yu, au, wu), ("adaptive", ya, aa, wa)):
            cp = a.critical_pole
            ref = reference_pole(eig, rig.f1_hz, cp.real, cp.imag)
            ds, dw = abs(cp.real - ref[0]), abs(cp.imag - ref[1])
            rows[name] = (len(y), ds, dw)
            print(f"{scen + ' ' + ' '.join(ov):28s} {name:9s} {len(y):6d} "
                  f"{y.meta['runs']['n_runs']:5d} {wall:7.2f} {a.stable!s:>6s} "
                  f"{a.resolved!s:>5s} {cp.real:9.4f} {cp.imag:9.3f} {ds:8.4f} {dw:8.4f}")
        print(f"{'':28s} reference {ref[0]:.4f} + j{ref[1]:.3f} (eigenvalue); adaptive "
              f"converged: {ya.meta['adaptive']['converged']} "
              f"({len(ya.meta['adaptive']['history'])} rounds)")
        nu, dsu, dwu = rows["uniform"]
        na, dsa, dwa = rows["adaptive"]
        # "as accurate": no worse than the uniform sweep, or within the tolerances asked
        ok = (na * 3 <= nu and dsa <= max(dsu, args.tol_sigma)
              and dwa <= max(dwu, args.tol_omega))
        ok_all &= ok
        print(f"{'':28s} points ratio adaptive/uniform {na / nu:.3f}; accuracy "
              f"{'as good' if ok else 'NOT as good (or too many points)'}")
    print("acceptance:", "PASS" if ok_all else "FAIL")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
