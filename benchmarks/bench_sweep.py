"""Wall time of the full seed-plan sweep of the EMT DFIG: plain vs each trick, and a scipy
``solve_ivp`` baseline, with the accuracy of each against the linearised admittance.

Run: ``python3 benchmarks/bench_sweep.py [--scenario paper-sim] [--set rsc.kp=0.15]
[--workers 2] [--ivp-runs 4]``

* "plain": one tone per run, fp and 2 f1 - fp swept separately, the scenario's step and the
  plan's 1 s window in every run (2 runs per plan frequency);
* "+mirror": one pair of runs serves fp and 2 f1 - fp;
* "+multitone": many fp per pair of runs;
* "+adaptive" (= the default): per-run step, window and decimation.

The baseline is the plain sweep with the same right-hand side (``emt.model.rhs_device``,
called from Python) integrated by ``solve_ivp`` (RK45, rtol 1e-6, max_step = the
scenario's step so that it resolves the same dynamics); it is timed on ``--ivp-runs``
single-tone runs of the plain sweep and extrapolated linearly to all of its runs (every
plain run has the same length). Errors are the max over the plan (f1 +- 1 Hz excluded) of
the largest element error relative to ||Y(fp)||_2.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import time

import numpy as np


def _machine() -> str:
    name = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    name = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{name}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


@dataclasses.dataclass(frozen=True)
class _Run:
    t: np.ndarray
    v_ab: np.ndarray
    i_ab: np.ndarray


def ivp_runner(scenario, t_end, *, dt, tones_hz, tone_phasors, t_record=0.0, decimate=1,
               op=None):
    """``emt.simulate_device`` written with ``scipy.integrate.solve_ivp`` (baseline)."""
    from scipy.integrate import solve_ivp

    import emt
    from emt import model as m

    op = emt.operating_point(scenario) if op is None else op
    p = np.ascontiguousarray(op.p_device, dtype=float)
    f = np.asarray(tones_hz, dtype=float)
    a = np.asarray(tone_phasors, dtype=complex)
    tones = np.column_stack([f, a.real, a.imag]) if f.size else m.empty_tones()
    n_aux = m.N_AUX + 16  # room for the kernel's scratch entries
    dx = np.empty(m.N_STATES)
    aux = np.empty(n_aux)

    def fun(t, x):
        m.rhs_device(t, np.ascontiguousarray(x), p, tones, dx, aux)
        return dx.copy()

    n_steps = round(t_end / dt)
    t_all = np.arange(n_steps + 1) * dt
    t_eval = t_all[t_all >= t_record - 1e-12][::decimate]
    sol = solve_ivp(fun, (0.0, t_all[-1]), np.asarray(op.x0, dtype=float), method="RK45",
                    t_eval=t_eval, rtol=1e-6, atol=1e-6 * np.abs(op.x0).max(), max_step=dt)
    v = np.empty(t_eval.size, dtype=complex)
    i = np.empty(t_eval.size, dtype=complex)
    for k, (t, x) in enumerate(zip(sol.t, sol.y.T, strict=True)):
        m.rhs_device(t, np.ascontiguousarray(x), p, tones, dx, aux)
        rot = np.exp(1j * p[m.P_W1] * t)
        v[k] = (aux[m.A_VT_D] + 1j * aux[m.A_VT_Q]) * rot
        i[k] = -(aux[m.A_IG_D] + 1j * aux[m.A_IG_Q]) * rot
    return _Run(sol.t, v, i)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scenario", default="paper-sim")
    ap.add_argument("--set", action="append", default=None, dest="overrides")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--ivp-runs", type=int, default=2)
    ap.add_argument("--skip-plain", action="store_true",
                    help="skip the slow plain and +mirror sweeps")
    args = ap.parse_args()
    overrides = args.overrides if args.overrides is not None else ["rsc.kp=0.15"]

    import emt
    from sweep import emt_rig, run_sweep, seed_plan
    from sweep.executor import default_workers
    from sweep.injection import InjectionDesign, design_sweep

    rig = emt_rig(args.scenario, overrides)
    t0 = time.perf_counter()
    rig.warm_up()
    warm = time.perf_counter() - t0
    plan = seed_plan(rig.f1_hz)
    f = plan.freq_hz
    keep = np.abs(f - rig.f1_hz) > 1.0 + 1e-9
    y_ref = emt.device_admittance(rig.device, f).matrix
    workers = args.workers or default_workers()
    print(f"machine: {_machine()}; workers {workers}")
    print(f"scenario {args.scenario} {' '.join(overrides)}; seed plan {len(plan)} "
          f"frequencies; numba warm-up (cache load or compile) {warm:.2f} s")

    configs = [
        ("plain", dict(mirror=False, multitone=False, adaptive_step=False)),
        ("+mirror", dict(mirror=True, multitone=False, adaptive_step=False)),
        ("+multitone", dict(mirror=True, multitone=True, adaptive_step=False)),
        ("+adaptive (default)", dict(mirror=True, multitone=True, adaptive_step=True)),
    ]
    if args.skip_plain:
        configs = configs[2:]
    rows = {}
    for name, kw in configs:
        t0 = time.perf_counter()
        r = run_sweep(rig, plan, workers=workers, **kw)
        wall = time.perf_counter() - t0
        err = np.abs(r.matrix - y_ref).max(axis=(1, 2)) / np.linalg.norm(y_ref, 2,
                                                                         axis=(1, 2))
        rows[name] = (wall, r.meta["runs"]["n_runs"], r.meta["runs"]["simulated_s"],
                      float(err[keep].max()))

    # baseline: the plain sweep's runs with solve_ivp, timed on a few, extrapolated
    plain = design_sweep(plan, InjectionDesign(settle_s=rig.settle_s, mirror=False,
                                               multitone=False, adaptive_step=False),
                         dt_s=rig.dt_s, dt_max_s=rig.dt_max_s)
    ivp_rig = dataclasses.replace(rig, runner=ivp_runner)
    sub = [plan.freqs[k] for k in np.linspace(0, len(plan) - 1, max(1, args.ivp_runs // 2),
                                               dtype=int)]
    t0 = time.perf_counter()
    rb = run_sweep(ivp_rig, sub, workers=1, mirror=False, multitone=False,
                   adaptive_step=False)
    per_run = (time.perf_counter() - t0) / rb.meta["runs"]["n_runs"]
    yb = emt.device_admittance(rig.device, rb.freq_hz).matrix
    err_b = float((np.abs(rb.matrix - yb).max(axis=(1, 2))
                   / np.linalg.norm(yb, 2, axis=(1, 2))).max())
    base = per_run * len(plain.runs) / workers
    rows["solve_ivp plain (extrapolated)"] = (base, len(plain.runs),
                                             sum(r.t_end_s for r in plain.runs), err_b)

    print(f"{'sweep':32s} {'wall s':>9s} {'runs':>5s} {'sim s':>7s} {'max err':>9s} "
          f"{'vs solve_ivp':>12s}")
    for name, (wall, n, sim, err) in rows.items():
        print(f"{name:32s} {wall:9.2f} {n:5d} {sim:7.1f} {err:9.2e} {base / wall:11.1f}x")
    print(f"(solve_ivp: {rb.meta['runs']['n_runs']} runs of {plain.runs[0].t_end_s:g} s timed,"
          f" {per_run:.1f} s each on one core, scaled to {len(plain.runs)} runs on "
          f"{workers} workers)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
