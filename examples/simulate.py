"""Tour 2: simulate the EMT model (paper-sim) through the seed's Krp step.

Loads the built-in scenario, solves its operating point, runs it for ``--t-end`` seconds
with Krp stepped from 0.2 to ``--krp`` at 0.2 s plus a short 1 % voltage dip (a gain step
alone does not move the equilibrium), and prints the grid-current envelope before and at
the end. Compare ``apsam simulate``.

Run: ``python3 examples/simulate.py [--krp 0.1] [--t-end 1.5]``
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import emt


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--krp", type=float, default=0.1, help="Krp after the step (pu)")
    ap.add_argument("--t-end", type=float, default=1.5, help="end of the run, s")
    args = ap.parse_args(argv)

    sc = emt.load_scenario("paper-sim", overrides=["rsc.kp=0.2"])
    op = emt.operating_point(sc)
    res = emt.simulate(sc, args.t_end, op=op, events=[f"rsc.kp={args.krp}@0.2",
                                                      emt.VoltageDip(0.01, 0.2, 0.21)])
    i = np.abs(res.channels["i_g_d"] + 1j * res.channels["i_g_q"])
    before = res.t < 0.2
    last = res.t > res.t[-1] - 0.2
    print(f"{res.t.size} samples to {res.t[-1]:.3f} s, diverged: {bool(res.diverged)}")
    print(f"|i_g| before the step: {i[before].min():.2f}-{i[before].max():.2f} A")
    print(f"|i_g| in the last 0.2 s: {i[last].min():.2f}-{i[last].max():.2f} A")
    ev = emt.closed_loop_eigen(sc.with_overrides([f"rsc.kp={args.krp}"]))
    md = ev.critical_oscillatory()
    print(f"eigenvalue after the step (dq frame): {md.eigenvalue.real:.4f} "
          f"{md.eigenvalue.imag:+.4f}j 1/s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
