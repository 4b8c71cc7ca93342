"""The seed's FS-interval study (its table ``Table_f_jiange``) on our EMT model.

For paper-sim at Krp = 0.15 and 0.1, sweep with the (0, 100) Hz band at 2, 1 and 0.5 Hz
(the rest of the seed plan unchanged), assess with APSAM on the scenario's grid, and print
the critical pole beside the eigenvalue of the linearised closed loop (the reference; we
compare with the dq-frame oscillatory mode nearest the estimate, in the stationary frame:
the mirror frequency ``w1 - w_d`` or ``w1 + w_d``, whichever the estimate sits at) and the
seed's printed values (cited, not used). Each pole has its 1-sigma bars ``u sigma``, ``u
omega`` (1/s, rad/s) from the sweep's per-point bars (the rig's own checks, no model), and
``vs 0.5`` says whether its difference from the 0.5 Hz pole exceeds the combined bars
``sqrt(u^2 + u_0.5^2)`` per part (:func:`apsam.app.reproduce.rows.versus_finest`; these
sweeps are independent runs, so the bars add in quadrature).

Run: ``python3 benchmarks/bench_sweep_interval.py``
"""

from __future__ import annotations

import json
import math
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

from apsam.app import models

SEED_TABLES = Path(__file__).resolve().parents[2] / "shared" / "reference" / "seed_tables.json"


def plan_with_band(df: str, f1: Fraction):
    from sweep.plan import SEED_BANDS, make_plan, parse_freqs

    freqs = []
    for start, stop, step in SEED_BANDS:
        if (start, stop) == ("0", "100"):
            step = df
        freqs.extend(parse_freqs(f"{start}:{stop}:{step}"))
    return make_plan(freqs, f1, f"seed with (0, 100) Hz at {df} Hz")


def verdict_of(a) -> str:
    """``stable``, ``unstable`` or ``unresolved`` (its own outcome, never a verdict)."""
    return "unresolved" if not a.resolved else "stable" if a.stable else "unstable"


def main() -> int:
    import emt
    from apsam.assess import assess
    from sweep import run_sweep, scenario_rig

    seed = {}
    if SEED_TABLES.exists():
        rows = json.loads(SEED_TABLES.read_text())["Table_f_jiange"]["rows"]
        seed = {str(r[0]): (r[1], r[2]) for r in rows}
    from apsam.app.reproduce.burden import cpu_name
    from apsam.app.reproduce.rows import versus_finest

    print(f"CPU: {cpu_name()}")
    print(f"{'Krp':>5s} {'df Hz':>6s} {'runs':>5s} {'wall s':>7s} {'verdict':>10s} "
          f"{'sigma':>9s} {'u sigma':>8s} {'omega':>9s} {'u omega':>8s} {'ref sigma':>9s} "
          f"{'ref omega':>9s} {'seed':>20s}")
    for col, kp in enumerate(("0.15", "0.1")):
        rig = scenario_rig("paper-sim", [f"rsc.kp={kp}"])
        rig.warm_up()
        eig = emt.closed_loop_eigen(rig.device)
        w1 = 2 * math.pi * rig.f1_hz
        modes = [complex(lam) for lam in np.asarray(eig.eigenvalues) if lam.imag > 0]
        grid = models.grid_impedance(rig.device)
        lines, rows = [], []
        for df in ("2", "1", "0.5"):
            plan = plan_with_band(df, Fraction(repr(rig.f1_hz)))
            t0 = time.perf_counter()
            y = run_sweep(rig, plan)
            wall = time.perf_counter() - t0
            a = assess(y, grid)
            cp = a.critical_pole
            # reference: the oscillatory eigenvalue whose stationary image is nearest
            cands = [(lam.real, w1 + s * abs(lam.imag)) for lam in modes for s in (1, -1)
                     if abs(lam.imag) > 1e-6]
            ref = min(cands, key=lambda c: abs(c[0] - cp.real) + abs(c[1] - cp.imag))
            s = seed.get(df, (None, None))[col]
            seed_txt = f"{s[0]:+.3f}{s[1]:+.3f}j" if s else "-"
            u = cp.uncertainty if cp.uncertainty is not None else (math.nan, math.nan)
            rows.append({"step_hz": float(df), "assessed": {
                "z_o": [cp.real, cp.imag],
                "uncertainty": None if cp.uncertainty is None else list(u)}})
            lines.append(f"{kp:>5s} {df:>6s} {y.meta['runs']['n_runs']:5d} {wall:7.2f} "
                         f"{verdict_of(a):>10s} {cp.real:9.4f} {u[0]:8.2g} {cp.imag:9.3f} "
                         f"{u[1]:8.2g} {ref[0]:9.4f} {ref[1]:9.3f} {seed_txt:>20s}")
        versus_finest(rows)
        for line, r in zip(lines, rows, strict=True):
            v = r["assessed"]["vs_finest"]
            verdict = ("no bars" if v is None else "finest" if v["finest"] else
                       "real " + ",".join(n for n, k in zip(("sigma", "omega"), v["real"],
                                                            strict=True) if k)
                       if any(v["real"]) else "within bars")
            print(f"{line}  vs 0.5: {verdict}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
