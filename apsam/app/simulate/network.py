"""``apsam simulate --scenario NETWORK``: one RK4 run of a network with devices from its
operating point, recorded and streamed as a single DFIG's run is (:mod:`emt.recording`).

Channels: :func:`emt.farm.simulation.record_channels` (every device's current into its
branch, one unit, its side, A, and DC-link voltage, V; each bus voltage, V; dq frame of the
infinite bus); ``--record`` picks some, ``--decimate`` keeps every N-th step. With ``--out
DIR`` a record within the memory budget (``--memory-mb``, default 64) is
``DIR/waveforms.npz``; a larger one streams to ``DIR/waveforms/`` in NPZ parts, memory
bounded by one chunk (:func:`emt.farm.simulation.simulate_stream`). SIGINT/SIGTERM end the
run after its current chunk, the record complete to there (exit 130).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from emt.errors import InputError

from .streaming import MAX_STEPS, StopFlag, drop_other_layout, parse_record

#: Step and decimation of a network run without ``--dt`` / ``--decimate``: 20 us resolves
#: the wind farm's fastest network mode (|lambda| dt = 0.46, RK4 stable to 2.78).
DEFAULT_DT_S, DEFAULT_DECIMATE = 20e-6, 5


def _settings(args):
    """``(dt, decimate, budget bytes, out dir or None)``; InputError for a bad option or an
    existing record without ``--force``."""
    from emt.recording import MEMORY_BUDGET_BYTES

    for flag, given in (("--set", args.sets), ("--event", args.events), ("--dip", args.dips)):
        if given:
            raise InputError(f"{flag} does not apply to a network scenario yet")
    if not (math.isfinite(args.t_end) and args.t_end > 0):
        raise InputError(f"--t-end must be a positive number of seconds, got {args.t_end}")
    dt = DEFAULT_DT_S if args.dt is None else float(args.dt)
    decimate = DEFAULT_DECIMATE if args.decimate is None else int(args.decimate)
    if not (dt > 0 and decimate >= 1):
        raise InputError(f"--dt ({dt!r}) must be > 0 s and --decimate ({decimate!r}) >= 1")
    if args.memory_mb is not None and not args.memory_mb > 0:
        raise InputError(f"--memory-mb must be > 0, got {args.memory_mb}")
    budget = MEMORY_BUDGET_BYTES if args.memory_mb is None else int(args.memory_mb * 2**20)
    out = Path(args.out) if args.out else None
    if out is not None:
        if out.exists() and not out.is_dir():
            raise InputError(f"{out}: exists and is not a directory")
        for path in (out / "waveforms.npz", out / "waveforms" / "manifest.json"):
            if path.exists() and not args.force:
                raise InputError(f"{path}: file exists (use --force to overwrite)")
    return dt, decimate, budget, out


def _channels(args, fp) -> tuple[str, ...]:
    from emt.farm.simulation import record_channels

    record = parse_record(args.record)
    channels = record_channels(fp)
    for c in record or ():
        if c not in channels:
            raise InputError(f"--record: network {fp.network.name!r} records no channel "
                             f"{c!r} (channels: {', '.join(channels)})")
    return tuple(record) if record else channels


def run(args) -> int:
    """``apsam simulate --scenario NETWORK`` (module docstring); exit 0, or 130 when
    interrupted."""
    from emt.farm.report import solve_network
    from emt.farm.simulation import bytes_per_row, fastest_mode, simulate_stream
    from emt.recording import MemorySink, NullSink, PartsWriter, RecordEstimate, check_disk

    dt, decimate, budget, out = _settings(args)
    fp, op, e = solve_network(str(args.scenario))
    lam_dt = fastest_mode(e.a) * dt
    if lam_dt > 2.5:     # RK4's stability limit on the imaginary axis is 2.83
        raise InputError(f"--dt {dt:g} s: the network's fastest mode times dt is "
                         f"{lam_dt:.2f}, beyond RK4's stability (< 2.5); use --dt "
                         f"{2.0 / fastest_mode(e.a):.2g} or less")
    channels = _channels(args, fp)
    n_steps = round(args.t_end / dt)
    if n_steps > MAX_STEPS:
        raise InputError(f"the run would take {n_steps:.3g} steps: more than "
                         f"{MAX_STEPS:.0e}; shorten --t-end or lengthen --dt")
    est = RecordEstimate(n_steps=n_steps, decimate=decimate, rows=n_steps // decimate + 1,
                         channels=channels)
    per_row = bytes_per_row(fp, len(channels))
    in_memory = est.rows * per_row <= budget
    meta = {"network": fp.network.name, "dt_s": dt, "decimate": decimate,
            "t_end": args.t_end, "frame": "dq of the infinite bus"}
    sink = NullSink()
    if out is not None:
        check_disk(est, out)
        out.mkdir(parents=True, exist_ok=True)
        sink = (MemorySink(channels) if in_memory else
                PartsWriter(out / "waveforms", channels, meta, force=args.force))
    rows = est.rows + 1 if isinstance(sink, MemorySink) else max(2, budget // per_row)
    with StopFlag() as flag:
        summary = simulate_stream(fp, op, args.t_end, sink, dt=dt, decimate=decimate,
                                  channels=channels, rows_per_chunk=rows, should_stop=flag)
    sink.close(summary.status, summary.to_json())
    written = None
    if out is not None:
        drop_other_layout(out, in_memory)
        written = out / "waveforms.npz" if in_memory else out / "waveforms"
    result = _result(fp, summary, meta, len(channels), out, in_memory, written)
    if isinstance(sink, MemorySink):
        t, chans = sink.arrays()
        np.savez(written, t=t, **chans, meta=np.array(json.dumps(result)))
    _print(result, summary, args)
    return 130 if summary.status == "interrupted" else 0


def _result(fp, summary, meta, n_channels, out, in_memory, written) -> dict:
    peaks = {u.name: summary.peak_i_g[k] / u.i_base_a for k, u in enumerate(fp.units)}
    return {"network": fp.network.name, "t_stop": summary.t_stop,
            "diverged": summary.status == "diverged",
            "diverged_state": summary.diverged_state, "status": summary.status,
            "dt_s": meta["dt_s"], "decimate": meta["decimate"], "peak_current_pu": peaks,
            "record": {"rows": summary.rows, "channels": n_channels + 1,
                       "layout": None if out is None else ("npz" if in_memory else "parts")},
            "file": str(written) if written else None}


def _print(result: dict, summary, args) -> None:
    if summary.status == "interrupted":
        print(f"apsam simulate: interrupted at t = {summary.t_stop:.6g} s of {args.t_end:g} "
              "s; the record is complete to there", file=sys.stderr)
    if args.json:
        print(json.dumps(result))
        return
    bad = result["diverged"]
    print(f"network {result['network']}: ran to {summary.t_stop:g} s"
          f"{' (DIVERGED: ' + str(summary.diverged_state) + ')' if bad else ''}; "
          "peak current per device (pu): "
          + ", ".join(f"{k} {v:.3f}" for k, v in result["peak_current_pu"].items())
          + (f"; wrote {result['file']}" if result["file"] else ""))
