"""``apsam simulate`` and ``apsam linearize`` (registered by :mod:`apsam.cli`).

* ``apsam simulate --scenario NAME|FILE [--set k=v]... [--t-end S] [--event k=v@t]...
  [--out DIR] [--json] [--force]``: waveforms to ``DIR/waveforms.npz``, ``.csv`` and a PNG
  (phase-A current, P, Q, V_dc, PLL frequency).
* ``apsam linearize --scenario ... [--set ...] [--json]``: eigenvalues (dq frame), the
  critical pole (stationary frame), modes with participation factors, the scenario's notes.
* ``apsam linearize ... --admittance --freqs SPEC --out FILE.csv [--force]``: the exact
  Y_DFIG (MSD, siemens) at the frequencies of ``SPEC`` (see :func:`emt.freqs.parse_freqs`).

Existing output files are never overwritten without ``--force``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from apsam.cli_common import add_scenario
from apsam.errors import InputError

from .freqs import parse_freqs

__all__ = ["parse_freqs", "register"]


def _common(parser):
    add_scenario(parser, set_help="override a parameter, e.g. --set rsc.kp=0.1 (repeatable)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--force", action="store_true", help="overwrite existing outputs")


def register(subparsers):
    """Add the ``simulate`` and ``linearize`` subcommands."""
    sim = subparsers.add_parser("simulate", help="time-domain EMT run of a scenario",
                                description="Time-domain EMT run of a scenario from its "
                                "operating point; waveforms (NPZ, CSV) and a PNG plot go to "
                                "--out DIR.")
    _common(sim)
    sim.add_argument("--t-end", type=float, default=1.0, metavar="S", help="end time, s")
    sim.add_argument("--event", dest="events", action="append", default=[],
                     metavar="K=V@T", help="parameter step, e.g. rsc.kp=0.1@0.2")
    sim.add_argument("--dip", dest="dips", action="append", default=[],
                     metavar="DEPTH@T0:T1", help="bus-voltage dip, e.g. 0.2@0.2:0.5")
    sim.add_argument("--dt", type=float, default=None, metavar="S", help="RK4 step, s")
    sim.add_argument("--out", default=None, metavar="DIR", help="directory for the outputs")
    sim.set_defaults(func=run_simulate)

    lin = subparsers.add_parser("linearize", help="eigenvalues or exact admittance",
                                description="Linearise a scenario at its operating point.")
    _common(lin)
    lin.add_argument("--admittance", action="store_true",
                     help="write the exact Y_DFIG (MSD) instead of the eigenanalysis")
    lin.add_argument("--freqs", default=None, metavar="SPEC",
                     help="frequencies in Hz: 5,55.5,-300 or start:stop:step")
    lin.add_argument("--out", default=None, metavar="FILE.csv", help="admittance file")
    lin.set_defaults(func=run_linearize)


def _scenario(args):
    from .scenario import load_scenario

    return load_scenario(args.scenario, args.sets)


def _parse_dip(text: str):
    from .events import VoltageDip

    depth, sep, window = text.partition("@")
    t0, sep2, t1 = window.partition(":")
    if not (sep and sep2):
        raise InputError(f"dip {text!r} must look like DEPTH@T0:T1")
    try:
        return VoltageDip(float(depth), float(t0), float(t1))
    except ValueError:
        raise InputError(f"dip {text!r}: not numbers") from None


def run_simulate(args) -> int:
    """``apsam simulate``."""
    from .events import parse_event
    from .simulation import simulate

    scenario = _scenario(args)
    events = [parse_event(e) for e in args.events] + [_parse_dip(d) for d in args.dips]
    files = {}
    if args.out:
        out = Path(args.out)
        if out.exists() and not out.is_dir():
            raise InputError(f"{out}: exists and is not a directory")
        files = {k: out / f"waveforms.{k}" for k in ("npz", "csv", "png")}
        for path in files.values():
            if path.exists() and not args.force:
                raise InputError(f"{path}: file exists (use --force to overwrite)")
    res = simulate(scenario, args.t_end, dt=args.dt, events=events)
    if files:
        files["npz"].parent.mkdir(parents=True, exist_ok=True)
        _write_waveforms(res, files)
    summary = {"scenario": scenario.name, "overrides": list(scenario.overrides),
               "events": [str(e) for e in args.events + args.dips], "t_end": args.t_end,
               "diverged": res.diverged, "diverged_state": res.diverged_state,
               "t_stop": res.t_stop, "dc_energy_error": res.dc_energy_error,
               "files": {k: str(v) for k, v in files.items()}}
    if args.json:
        print(json.dumps(summary))
    else:
        for key, value in summary.items():
            print(f"{key}: {value}")
    return 0


def _write_waveforms(res, files):
    names = ["t", *res.channels.keys()]
    data = np.column_stack([res.t, *res.channels.values()])
    meta = json.dumps(dict(res.meta))
    np.savez(files["npz"], t=res.t, meta=np.array(meta),
             **{k: np.asarray(v) for k, v in res.channels.items()})
    header = f"meta = {meta}\n" + ",".join(names)
    np.savetxt(files["csv"], data, delimiter=",", header=header, comments="# ", fmt="%.10g")
    import matplotlib

    matplotlib.use("Agg")
    from .plot import plot_waveforms

    fig = plot_waveforms(res)
    fig.savefig(files["png"], dpi=110)


def _fmt_notes(notes) -> str:
    return "\n".join(f"  {k}: {v}" for k, v in notes.items())


def run_linearize(args) -> int:
    """``apsam linearize``."""
    from apsam.io import write_csv

    from .linearize import device_admittance, linearize_report

    scenario = _scenario(args)
    if args.admittance:
        if not args.freqs or not args.out:
            raise InputError("--admittance needs --freqs SPEC and --out FILE.csv")
        out = Path(args.out)
        if out.exists() and not args.force:
            raise InputError(f"{out}: file exists (use --force to overwrite)")
        freqs = np.sort(parse_freqs(args.freqs))
        resp = device_admittance(scenario, freqs)
        write_csv(resp, out, overwrite=args.force)
        if args.json:
            print(json.dumps({"scenario": scenario.name, "file": str(out),
                              "n_freqs": int(freqs.size)}))
        else:
            print(f"wrote {out} ({freqs.size} frequencies)")
        return 0
    report = linearize_report(scenario)
    if args.json:
        print(json.dumps(report))
        return 0
    cp = report["critical_pole"]
    print(f"scenario {report['scenario']} {' '.join(report['overrides'])}")
    print(f"stable: {report['stable']}")
    print(f"critical pole (stationary): {cp['real']:.4f} + j{cp['imag']:.3f} rad/s "
          f"({cp['freq_hz']:.3f} Hz; mirror {cp['freq_mirror_hz']:.3f} Hz; "
          f"dq {cp['freq_dq_hz']:.3f} Hz), damping ratio {cp['damping_ratio']:.5f}")
    co = report["critical_oscillatory_pole"]
    if co is not None and co != cp:
        print(f"rightmost oscillatory pole: {co['real']:.4f} + j{co['imag']:.3f} rad/s "
              f"({co['freq_hz']:.3f} Hz; mirror {co['freq_mirror_hz']:.3f} Hz)")
    print("modes (dq frame):")
    for md in report["modes"][:12]:
        top = ", ".join(f"{k} {v:.2f}" for k, v in list(md["participation"].items())[:3])
        print(f"  {md['real']:10.4f} +- j{2 * math.pi * md['freq_dq_hz']:9.3f}  "
              f"zeta {md['damping_ratio']:8.5f}  [{top}]")
    print("assumptions:")
    print(_fmt_notes(report["notes"]))
    sys.stdout.flush()
    return 0
