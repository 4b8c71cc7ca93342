"""``apsam simulate`` and ``apsam linearize`` (registered by :mod:`apsam.app.cli.dispatch`).

* ``apsam simulate --scenario NAME|FILE [--set K=V]... [--t-end S] [--event K=V@T]... [--dip
  DEPTH@T0:T1]... [--decimate N] [--record CH,...] [--memory-mb MB] [--out DIR] [--json]
  [--force] [--strict]``: waveforms to ``DIR/waveforms.npz``, ``.csv`` and a PNG (phase-A
  current, P, Q, V_dc, PLL frequency) when the record fits the memory budget; otherwise
  streamed to ``DIR/waveforms/`` in NPZ parts (:mod:`emt.recording`) with an envelope PNG
  and no CSV. The record's size is estimated first; a run the disk cannot hold, or of more
  than :data:`MAX_STEPS` steps, is refused (exit 2). SIGINT/SIGTERM stop the run at the end
  of a part; the record then says ``interrupted`` and where (exit 130). An event at or after
  ``--t-end`` is refused (exit 2); parameter steps that leave the equilibrium where it is (a
  gain multiplying errors that are zero there) get a one-line warning, since the run then
  starts and stays at the equilibrium and its waveforms are flat.
* ``linearize`` and ``simulate`` list the operating point's ratings warnings
  (:mod:`emt.checks`) under ``warnings``; ``--strict`` makes them errors (exit 2).
* ``apsam linearize --scenario ... [--set ...] [--json]``: eigenvalues (dq frame), the
  critical pole (stationary frame), modes with participation factors, the scenario's notes.
* ``apsam linearize ... --admittance --freqs SPEC --out FILE.csv [--force]``: the exact
  device admittance (MSD, siemens) at the frequencies of ``SPEC``
  (see :func:`emt.freqs.parse_freqs`).

Existing output files are never overwritten without ``--force``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from apsam.app.cli.common import (
    DIP_HELP,
    DIP_METAVAR,
    add_scenario,
    check_events_before_end,
    note_first_compile,
    parse_dip,
)
from apsam.app.simulate.streaming import MAX_STEPS, StopFlag, drop_other_layout, parse_record
from apsam.app.simulate.waveform_files import PLOTTED, save_plot, write_waveforms
from emt.checks import add_strict_option
from emt.errors import InputError
from emt.freqs import parse_freqs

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
                     metavar=DIP_METAVAR, help=DIP_HELP + " (repeatable)")
    sim.add_argument("--dt", type=float, default=None, metavar="S",
                     help="RK4 step, s (default: the scenario's solver.dt_s)")
    sim.add_argument("--out", default=None, metavar="DIR",
                     help="directory for the outputs (default: none, nothing is kept)")
    sim.add_argument("--decimate", type=int, default=None, metavar="N",
                     help="record every N-th step (default: the scenario's solver.decimate)")
    sim.add_argument("--record", default=None, metavar="CHANNELS",
                     help="record only these channels, e.g. i_a,p_w,v_dc (default all)")
    sim.add_argument("--memory-mb", type=float, default=None, metavar="MB",
                     help="memory budget of the record: larger records stream to DIR/waveforms/"
                     " in parts (default 64)")
    add_strict_option(sim)
    sim.set_defaults(func=run_simulate)

    lin = subparsers.add_parser("linearize", help="eigenvalues or exact admittance",
                                description="Linearise a scenario at its operating point.")
    _common(lin)
    lin.add_argument("--admittance", action="store_true",
                     help="write the device's exact admittance Y (MSD) instead of the "
                     "eigenanalysis")
    lin.add_argument("--freqs", default=None, metavar="SPEC",
                     help="frequencies in Hz: 5,55.5,-300 or start:stop:step (no default: "
                     "needed with --admittance)")
    lin.add_argument("--out", default=None, metavar="FILE.csv",
                     help="admittance file (no default: needed with --admittance)")
    add_strict_option(lin)
    lin.set_defaults(func=run_linearize)


def _scenario(args):
    from emt.scenario import load_scenario

    return load_scenario(args.scenario, args.sets)


def run_simulate(args) -> int:
    """``apsam simulate``."""
    from apsam.app.cli.farm import is_network, run_simulate_network

    if is_network(args):
        return run_simulate_network(args)
    from emt.checks import operating_report
    from emt.events import parse_event
    from emt.recording import MEMORY_BUDGET_BYTES
    from emt.runs import estimate_record, operating_point

    scenario = _scenario(args)
    events = ([parse_event(e, scenario) for e in args.events]
              + [parse_dip(d) for d in args.dips])
    if not (math.isfinite(args.t_end) and args.t_end > 0):
        raise InputError(f"--t-end must be a positive number of seconds, got {args.t_end}")
    check_events_before_end(zip(["--event"] * len(args.events) + ["--dip"] * len(args.dips),
                                args.events + args.dips, events, strict=True), args.t_end)
    unexcited = _unexcited_warning(scenario, args.events, events)
    if unexcited:
        print(f"apsam simulate: warning: {unexcited}", file=sys.stderr)
    if scenario.kind != "dfig":
        from ..simulate.device import run_in_memory

        _print_result(run_in_memory(args, scenario, events), as_json=args.json)
        return 0
    record = parse_record(args.record)
    if args.memory_mb is not None and not args.memory_mb > 0:
        raise InputError(f"--memory-mb must be > 0, got {args.memory_mb}")
    budget = MEMORY_BUDGET_BYTES if args.memory_mb is None else int(args.memory_mb * 2**20)
    est = estimate_record(scenario, args.t_end, dt=args.dt, decimate=args.decimate,
                          record=record)
    if est.n_steps > MAX_STEPS:
        raise InputError(f"the run would take {est.describe()}: more than {MAX_STEPS:.0e} "
                         "steps (days of computing); shorten --t-end or lengthen --dt")
    in_memory = est.work_bytes <= budget
    files, parts_dir = _output_files(args, est, in_memory)
    op = operating_point(scenario)
    op_checks, op_warnings = operating_report(scenario, op, strict=args.strict)
    for w in op_warnings:
        print(f"apsam simulate: warning: {w}", file=sys.stderr)
    if args.out and args.force:
        # an earlier run's record in the other layout would be the one read_waveforms finds
        drop_other_layout(Path(args.out), in_memory)
    where = (f" to {parts_dir} in parts" if parts_dir else
             f" to {files['npz']}" if files else " (nothing kept: no --out)")
    print(f"apsam simulate: {est.describe()}{where}", file=sys.stderr)
    note_first_compile("simulate", scenario.kind, ["grid"])
    meta = {**scenario.meta(), "dt_s": args.dt or scenario.params.solver.dt_s,
            "decimate": est.decimate, "events": [str(e) for e in args.events + args.dips],
            "t_end": args.t_end, "warnings": list(op_warnings)}
    summary, written = _run_and_record(args, scenario, op, events, record, est, meta, files,
                                       parts_dir, budget)
    run_warnings = list(summary.warnings)
    for w in run_warnings:
        print(f"apsam simulate: warning: {w}", file=sys.stderr)
    result = {"scenario": scenario.name, "overrides": list(scenario.overrides),
              "events": [str(e) for e in args.events + args.dips], "t_end": args.t_end,
              "status": summary.status, "diverged": summary.diverged_state is not None,
              "diverged_state": summary.diverged_state, "t_stop": summary.t_stop,
              "dc_energy_error": summary.dc_energy_error,
              "warnings": op_warnings + run_warnings, "ratings": op_checks,
              "extremes": dict(summary.extremes),
              "record": {"rows": summary.rows, "channels": len(est.channels) + 1,
                         "bytes": summary.rows * (len(est.channels) + 1) * 8,
                         "decimate": est.decimate,
                         "layout": "parts" if parts_dir else "npz" if files else None},
              "files": {k: str(v) for k, v in written.items()}}
    _print_result(result, as_json=args.json)
    if summary.status == "interrupted":
        kept = (f"the partial record in {parts_dir or files.get('npz')} is readable "
                "(emt.recording.read_waveforms)" if files else "nothing was recorded")
        print(f"apsam simulate: interrupted at t = {summary.t_stop:.6g} s of {args.t_end:g} "
              f"s; {kept}", file=sys.stderr)
        return 130
    if args.strict and run_warnings:
        raise InputError("--strict: " + "; ".join(run_warnings))
    return 0


#: Largest change of any equilibrium state, relative to the largest state magnitude (>= 1),
#: below which a parameter step leaves the equilibrium where it was: a gain step moves it by
#: round-off (1e-13 of 1150 V measured for rsc.kp 0.2 -> 0.1 on paper-sim, 1e-16 relative),
#: a set-point or grid step by percent (4.4e3 for grid.cs -> 800 uF).
SAME_EQUILIBRIUM_REL = 1e-9


def _unexcited_warning(scenario, texts, events) -> str | None:
    """Why the run will show flat waveforms, or None: it starts at the exact equilibrium, no
    dip comes, and after every parameter step the equilibrium is the same (a gain that
    multiplies errors that are zero there), so nothing leaves it, stable or not."""
    from emt.events import ParameterStep
    from emt.runs import operating_point

    if not events or not all(isinstance(e, ParameterStep) for e in events):
        return None
    try:
        x0 = np.asarray(operating_point(scenario).x0, dtype=float)
        overrides = []
        for e in sorted(events, key=lambda e: e.t):
            overrides.append(f"{e.key}={e.value!r}")
            x1 = np.asarray(operating_point(scenario.with_overrides(overrides)).x0, dtype=float)
            scale = max(1.0, float(np.max(np.abs(x0))))
            if x1.shape != x0.shape or np.max(np.abs(x1 - x0)) > SAME_EQUILIBRIUM_REL * scale:
                return None
    except Exception:  # no equilibrium to compare with: the run itself will say why
        return None
    t = min(e.t for e in events)
    return (f"the run starts at the exact equilibrium and {', '.join(texts)} leaves it an "
            "equilibrium (the stepped parameter multiplies errors that are zero there), so "
            "nothing is excited and the waveforms stay flat whether or not the system is "
            f"stable; add a small dip to excite the modes, e.g. --dip 0.02@{t:g}:{t + 0.01:g}")


def _output_files(args, est, in_memory: bool):
    """``(files, parts_dir)`` of ``--out``: the NPZ, CSV and PNG paths of an in-memory
    record, or the parts directory and the PNG of a streamed one (``({}, None)`` without
    ``--out``). InputError when a file exists without ``--force`` or the disk is too small."""
    from emt.recording import check_disk

    if not args.out:
        return {}, None
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a directory")
    existing = [out / f"waveforms.{k}" for k in ("npz", "csv", "png")]
    existing.append(out / "waveforms" / "manifest.json")
    for path in existing:
        if path.exists() and not args.force:
            raise InputError(f"{path}: file exists (use --force to overwrite)")
    check_disk(est, out)
    if in_memory:
        return {k: out / f"waveforms.{k}" for k in ("npz", "csv", "png")}, None
    parts_dir = out / "waveforms"
    return {"record": parts_dir, "png": out / "waveforms.png"}, parts_dir


def _print_result(result: dict, *, as_json: bool) -> None:
    """``apsam simulate``'s result: one JSON object, or one ``key: value`` line each."""
    from emt.checks import format_checks

    if as_json:
        print(json.dumps(result, allow_nan=True))
        return
    for key, value in result.items():
        if key == "warnings":
            print("warnings:" + ("" if value else " none"))
            for w in value:
                print(f"  - {w}")
        elif key == "ratings":
            print(f"ratings: {format_checks(value) or 'none declared'}")
        else:
            print(f"{key}: {value}")


def _run_and_record(args, scenario, op, events, record, est, meta, files, parts_dir, budget):
    from emt.devices.dfig.simulation import SimResult, simulate_stream
    from emt.recording import WORK_BYTES_PER_ROW, MemorySink, NullSink, PartsWriter

    if parts_dir is not None:
        sink = PartsWriter(parts_dir, est.channels, meta, force=args.force)
    elif files:
        sink = MemorySink(est.channels)
    else:
        sink = NullSink()
    rows = est.rows + 1 if isinstance(sink, MemorySink) else max(1, budget // WORK_BYTES_PER_ROW)
    with StopFlag() as flag:
        summary = simulate_stream(scenario, args.t_end, sink, dt=args.dt, events=events,
                                  decimate=est.decimate, op=op, record=record,
                                  rows_per_chunk=rows, should_stop=flag)
        info = {**meta, "status": summary.status, "t_stop": summary.t_stop,
                "warnings": meta["warnings"] + list(summary.warnings),
                "dc_energy_error": summary.dc_energy_error}
        sink.close(summary.status, summary.to_json())
        written = {}
        if isinstance(sink, MemorySink):
            files["npz"].parent.mkdir(parents=True, exist_ok=True)
            t, chans = sink.arrays()
            res = SimResult(t=t, channels=chans, diverged=summary.diverged_state is not None,
                            diverged_state=summary.diverged_state, t_stop=summary.t_stop,
                            dc_energy_error=summary.dc_energy_error, meta=info)
            written = write_waveforms(res, files)
        elif parts_dir is not None:
            written = {"record": parts_dir}
            png = _plot_parts(parts_dir, files["png"], info)
            if png is not None:
                written["png"] = png
    return summary, written


def _plot_parts(parts_dir, path, meta):
    """The plot of a parts record: min/max envelopes read part by part (bounded memory)."""
    from emt.devices.dfig.simulation import SimResult
    from emt.recording import envelope, read_meta

    if not all(k in read_meta(parts_dir)["channels"] for k in PLOTTED):
        return None
    t, chans = envelope(parts_dir, list(PLOTTED), n_bins=2000)
    res = SimResult(t=t, channels=chans, diverged=False, diverged_state=None,
                    t_stop=float(t[-1]) if t.size else 0.0, dc_energy_error=0.0,
                    meta={**meta, "scenario": f"{meta.get('scenario', '')} (min/max envelope)"})
    save_plot(res, path)
    return path


def _fmt_notes(notes) -> str:
    return "\n".join(f"  {k}: {v}" for k, v in notes.items())


def run_linearize(args) -> int:
    """``apsam linearize``."""
    from apsam.app.cli.farm import is_network, run_linearize_network

    if is_network(args):
        return run_linearize_network(args)
    from apsam.app.models import device_admittance, linearize_report
    from apsam.formats.native import write_csv
    from emt.checks import format_checks, operating_report

    scenario = _scenario(args)
    op_checks, op_warnings = operating_report(scenario, strict=args.strict)
    for w in op_warnings:
        print(f"apsam linearize: warning: {w}", file=sys.stderr)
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
                              "n_freqs": int(freqs.size), "warnings": op_warnings}))
        else:
            print(f"wrote {out} ({freqs.size} frequencies)")
        return 0
    report = linearize_report(scenario)
    report["warnings"] = op_warnings
    report["ratings"] = op_checks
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
    print(f"ratings: {format_checks(op_checks)}")
    print("warnings:" + ("" if op_warnings else " none"))
    for w in op_warnings:
        print(f"  - {w}")
    sys.stdout.flush()
    return 0
