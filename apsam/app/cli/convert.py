"""``apsam convert``: a scan from another tool, as it is, into our CSV / NPZ / MAT.

::

    apsam convert IN OUT [--format F] [input options] [--to msd|dq|dq-lag|pn] [--force]

``IN`` is read with the input options of every scan-reading command
(:mod:`apsam.app.cli.scan_input`: ``--format``, ``--frame``, ``--kind``, ``--sign``, ``--f1``,
``--units``/``--base-mva``/``--base-kv``, ``--columns``/``--mag``/``--phase``), mapped onto
the MSD in SI units with the current into the subsystem, and written to ``OUT`` in the frame
``--to`` (default ``msd``). ``OUT``'s extension picks CSV, NPZ or MAT; the CSV names its frame
in a ``# frame = ...`` line. Every check comes before anything is written; an existing
``OUT`` is kept unless ``--force``.

A scan of several AC ports (Z-tool's ``.txt`` of ``p >= 2`` blocks, e.g. its 4x4 two-port line
admittances, or our multi-port CSV/NPZ) is read by :func:`apsam.network.files.read_multiport`
(its port layout from the file; Z-tool's f1 from ``--f1``, else 50 Hz with a warning) and
written as the multi-port CSV or NPZ in the MSD (``docs/formats.md``), for ``apsam
assess-network --network-scan``.
"""

from __future__ import annotations

from pathlib import Path

from apsam.errors import InputError
from apsam.frames import FRAMES

from .scan_input import add_scan_input_arguments, read_scan

__all__ = ["register", "run"]

_EXTENSIONS = (".csv", ".npz", ".mat")


def register(subparsers):
    """Add the ``convert`` subcommand."""
    p = subparsers.add_parser(
        "convert", help="convert a scan from another tool (dq, dq-lag, pn; per unit; "
        "dB/degrees) into our MSD CSV/NPZ/MAT",
        description="Read a frequency scan as another tool wrote it (Z-tool text, IMTB tables, "
        "spreadsheets, any CSV by column mapping, or ours), map it exactly onto the modified "
        "sequence domain (SI, current into the subsystem) and write it in the frame --to.")
    p.add_argument("input", metavar="IN",
                   help="the scan file, or 'example' for the bundled example data set")
    p.add_argument("output", metavar="OUT", help="file to write (.csv, .npz or .mat)")
    p.add_argument("--to", choices=FRAMES, default="msd",
                   help="frame of OUT (default msd; dq frames are written for dq frequencies "
                   ">= 0, pn for injection frequencies >= 0)")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    p.add_argument("--json", action="store_true", help="print a one-line JSON summary")
    add_scan_input_arguments(p, what="IN")
    p.set_defaults(func=run)
    return p


def _input_path(text: str) -> Path:
    """``IN`` as a path; the word ``example`` (when no such file exists) is the bundled
    example data set, as for ``apsam assess example``."""
    from .assess import EXAMPLE_NAME, example_path

    if text == EXAMPLE_NAME and not Path(text).exists():
        return example_path()
    return Path(text)


def run(args) -> int:
    """Read, convert, write; returns 0 (errors raise :class:`InputError`)."""
    import json

    from apsam.formats.native import write_response

    out = Path(args.output)
    if out.suffix.lower() not in _EXTENSIONS:
        raise InputError(f"{out}: unknown extension '{out.suffix}' (use .csv, .npz or .mat)")
    if out.exists() and not args.force:
        raise InputError(f"{out}: file exists (refusing to overwrite it; use --force)")
    src = _input_path(args.input)
    if out.exists() and src.exists() and out.resolve() == src.resolve():
        raise InputError(f"{out}: is the input file")
    notes: list[str] = []
    multi = _multiport(src, args, notes)
    if multi is not None:
        return _write_multiport(multi, src, out, args, notes)
    response = read_scan(src, args, notes=notes)
    # how this read was done becomes where the written file came from (a later read of OUT
    # records its own input_* keys)
    meta = {(f"source_{k[6:]}" if k.startswith("input_") else k): v
            for k, v in response.meta.items()}
    meta["converted_from"] = str(src)
    response = response.replace(meta=meta)
    write_response(response, out, overwrite=args.force, frame=args.to)
    summary = {"input": str(src), "output": str(out), "frame": args.to,
               "input_format": meta.get("source_format"), "input_frame": meta.get(
                   "source_frame", "msd"), "kind": response.kind, "f1_hz": response.f1_hz,
               "msd_points": len(response), "warnings": notes}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"wrote {out} ({args.to}, {response.kind}; {len(response)} MSD points "
              f"{response.freq_hz[0]:g} .. {response.freq_hz[-1]:g} Hz, f1 = "
              f"{response.f1_hz:g} Hz, from {summary['input_format']} "
              f"{summary['input_frame']})")
        for n in notes:
            print(f"warning: {n}")
    return 0


def _multiport(src: Path, args, notes: list[str]):
    """The file as a multi-port response when it is one of ``p >= 2`` AC ports (Z-tool's
    ``.txt`` blocks or our multi-port CSV/NPZ), else None (the one-port readers take it)."""
    from apsam.network.files import read_multiport

    if src.suffix.lower() not in (".txt", ".csv", ".npz") or not src.is_file():
        return None
    f1 = getattr(args, "f1", None)
    try:
        mp = read_multiport(src, f1_hz=f1 if f1 is not None else 50.0)
    except InputError:
        return None  # not a multi-port layout: the one-port readers say what it is
    if len(mp.ports) < 2:
        return None
    if src.suffix.lower() == ".txt" and f1 is None:
        notes.append("Z-tool's files do not record f1: 50 Hz (its default) taken; give --f1")
    return mp


def _write_multiport(mp, src: Path, out: Path, args, notes: list[str]) -> int:
    """Write a multi-port response as our multi-port CSV/NPZ (MSD only)."""
    import json

    from apsam.network.files import write_multiport

    if out.suffix.lower() not in (".csv", ".npz"):
        raise InputError(f"{out}: a multi-port scan ({len(mp.ports)} ports) is written as "
                         "CSV or NPZ (the multi-port layout of docs/formats.md)")
    if args.to != "msd":
        raise InputError(f"--to {args.to}: a multi-port scan is written in the MSD (--to msd)")
    import dataclasses

    mp = dataclasses.replace(mp, meta={**mp.meta, "converted_from": str(src)})
    write_multiport(out, mp, overwrite=args.force)
    summary = {"input": str(src), "output": str(out), "frame": "msd", "kind": mp.kind,
               "f1_hz": mp.f1_hz, "ports": list(mp.ports), "msd_points": len(mp.freq_hz),
               "warnings": notes}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"wrote {out} (msd, {mp.kind}, {len(mp.ports)} ports {', '.join(mp.ports)}; "
              f"{len(mp.freq_hz)} MSD points, f1 = {mp.f1_hz:g} Hz)")
        for n in notes:
            print(f"warning: {n}")
    return 0
