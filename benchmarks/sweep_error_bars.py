"""The sweep's per-point error bars against the true error, their cost, and the background
rejection (issue 30).

Run: ``python3 benchmarks/sweep_error_bars.py [--scenarios paper-sim,paper-hil,vsc-2l-scr2]
[--plan seed] [--skip-background]``

Printed, per scenario and check set (``default``, ``full``), on the plan (seed by default):
entries, the share of entries whose true relative error (against the exact admittance, the
device's linearisation ``models.device_admittance``, which the sweep never reads) is
<= 2x the bar ``u`` (acceptance >= 95 %), the median bar over the median true error
(acceptance <= 10), the medians of each check, and the simulated seconds (and integration
steps) the checks add relative to the sweep's (acceptance for the default: <= 60 %). Then
the background figure: the seed sweep with 1 % of the 5th and the 7th harmonic and of an
interharmonic, without and with the zero-injection baseline, against the clean sweep
(largest and median error relative to ||Y||_2). Then the CPU time of the sweep per check
set, and the amplitude design on a deliberately nonlinear case (a current limit).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

import numpy as np
from machine import machine as _machine

from apsam.app import models
from sweep import run_sweep, scenario_rig
from sweep.rig import background_phasors

#: The distorted grid of the background figure: (Hz, pu, deg); the 5th is negative
#: sequence, the 7th positive; 87.5 Hz is off every window's grid, 137 Hz on it.
BACKGROUNDS = {
    "5th+7th": ((-250.0, 0.01, 0.0), (350.0, 0.01, 30.0)),
    "5th+7th+137Hz": ((-250.0, 0.01, 0.0), (350.0, 0.01, 30.0), (137.0, 0.01, 60.0)),
    "5th+7th+87.5Hz": ((-250.0, 0.01, 0.0), (350.0, 0.01, 30.0), (87.5, 0.01, 60.0)),
}


def calibration(scenario: str, plan, checks: str) -> dict:
    rig = scenario_rig(scenario)
    t = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = run_sweep(rig, plan, workers=1, checks=checks)
    cpu = time.process_time() - t
    y = models.device_admittance(rig.device, r.freq_hz).matrix
    true = np.abs(r.matrix - y) / np.abs(y)
    u = r.uncertainty
    m = r.meta["uncertainty"]
    return {"n": true.size, "cover": float(np.mean(true <= 2 * u)),
            "ratio": float(np.median(u) / np.median(true)), "true": float(np.median(true)),
            "u": float(np.median(u)), "medians": m["median"], "cost": m["cost"], "cpu": cpu}


def cpu_ratios(scenario: str, plan, repeat: int = 3) -> dict:
    """CPU s of the sweep (in this process, warm) per check set, medians of ``repeat``."""
    import statistics

    rig = scenario_rig(scenario)
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        run_sweep(rig, plan, workers=1, checks="none")
        for checks in ("none", "default", "full"):
            ts = []
            for _ in range(repeat):
                t = time.process_time()
                run_sweep(rig, plan, workers=1, checks=checks)
                ts.append(time.process_time() - t)
            out[checks] = statistics.median(ts)
    return out


def background(scenario: str, plan) -> list[tuple]:
    rig = scenario_rig(scenario)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        clean = run_sweep(rig, plan, workers=1, checks="none")
        y = models.device_admittance(rig.device, clean.freq_hz).matrix
        nrm = np.linalg.norm(y, 2, axis=(1, 2))

        def err(r):
            e = np.abs(r.matrix - y).max(axis=(1, 2)) / nrm
            return float(e.max()), float(np.median(e))

        rows.append(("clean", *err(clean), ""))
        for name, bg in BACKGROUNDS.items():
            dist = dataclasses.replace(rig, background=background_phasors(bg, rig.f1_hz,
                                                                           rig.v_base_v))
            raw = run_sweep(dist, plan, workers=1, checks="none", baseline=False)
            fixed = run_sweep(dist, plan, workers=1, checks="none")
            b = fixed.meta["background"]
            rows.append((f"{name}, no baseline", *err(raw), ""))
            rows.append((f"{name}, baseline", *err(fixed),
                         f"{fixed.meta['runs']['n_runs']} runs (clean "
                         f"{clean.meta['runs']['n_runs']}), {fixed.meta['runs']['simulated_s']:.1f}"
                         f" sim s + baseline {b['baseline_simulated_s']:.1f} (clean "
                         f"{clean.meta['runs']['simulated_s']:.1f}), {b['n_large']} bins flagged"))
    return rows


def amplitude_design() -> list[str]:
    """The deliberately nonlinear case: vsc-2l-scr2 with its current limit at 1.02 pu (the
    operating point's reference is 1.005 pu), single tones of 5 %: the limit clips the
    response below ~120 Hz. Fixed 5 % against ``amplitude="auto"`` (from 5 %, target 1e-3).
    Error: largest column error ``||Y[:, j] - Y_exact[:, j]|| / ||Y_exact[:, j]||``."""
    from sweep.plan import explicit_plan

    rig = scenario_rig("vsc-2l-scr2", ["current.i_max_pu=1.02"])
    plan = explicit_plan("5,20,35,45,55,65,80,120,300,700", 50)
    y = models.device_admittance(rig.device, [float(f) for f in plan.freqs]).matrix
    out = [f"  freq Hz:        {' '.join(f'{float(f):8.0f}' for f in plan.freqs)}"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for name, kw in (("fixed 5 %", dict(amplitude=0.05)), ("auto", dict(amplitude="auto"))):
            r = run_sweep(rig, plan, workers=1, checks="full", multitone=False, **kw)
            e = (np.linalg.norm(r.matrix - y, axis=1) / np.linalg.norm(y, axis=1)).max(axis=1)
            u = r.uncertainty.max(axis=(1, 2))
            out.append(f"  {name:9s} true:  {' '.join(f'{x:8.1e}' for x in e)}")
            out.append(f"  {name:9s} u max: {' '.join(f'{x:8.1e}' for x in u)}")
            if "amplitude_design" in r.meta:
                d = r.meta["amplitude_design"]
                amps = [d["amplitude_pu"][str(r_)] for r_ in range(len(d["amplitude_pu"]))]
                out.append(f"  auto: run amplitudes pu {', '.join(f'{a:.3g}' for a in amps)}; "
                           f"{len(d['rounds'])} rounds, design {d['relative']:.0%} of the "
                           "main runs' simulated s")
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenarios", default="paper-sim,paper-hil,vsc-2l-scr2")
    ap.add_argument("--plan", default="seed")
    ap.add_argument("--skip-background", action="store_true")
    args = ap.parse_args()
    print(f"machine: {_machine()}")
    print(f"plan: {args.plan}")
    print(f"{'scenario':12s} {'checks':8s} {'n':>5s} {'cover':>6s} {'u/true':>7s} "
          f"{'true med':>9s} {'u med':>9s} {'+sim s':>7s} {'+steps':>7s} {'CPU s':>6s}  "
          "per-check medians")
    for sc in args.scenarios.split(","):
        for checks in ("default", "budget", "full"):
            c = calibration(sc, args.plan, checks)
            med = ", ".join(f"{k} {v:.2e}" for k, v in c["medians"].items())
            print(f"{sc:12s} {checks:8s} {c['n']:5d} {c['cover']:6.3f} {c['ratio']:7.2f} "
                  f"{c['true']:9.2e} {c['u']:9.2e} {c['cost']['relative']:7.0%} "
                  f"{c['cost']['steps_relative']:7.0%} {c['cpu']:6.1f}  {med}")
    print("\nCPU s of the sweep, warm, in-process (median of 3): none / default / full")
    for sc in args.scenarios.split(","):
        c = cpu_ratios(sc, args.plan)
        print(f"  {sc:12s} {c['none']:.3f} / {c['default']:.3f} ({c['default'] / c['none']:.2f}x)"
              f" / {c['full']:.3f} ({c['full'] / c['none']:.2f}x)")
    print("\namplitude design, vsc-2l-scr2 with current.i_max_pu=1.02 (column error)")
    for line in amplitude_design():
        print(line)
    if args.skip_background:
        return
    for sc in args.scenarios.split(","):
        print(f"\nbackground, {sc} (error relative to ||Y||_2: max, median)")
        for name, mx, md, note in background(sc, args.plan):
            print(f"  {name:28s} {mx:9.3g} {md:9.3g}  {note}")


if __name__ == "__main__":
    main()
