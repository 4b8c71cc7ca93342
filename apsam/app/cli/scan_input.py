"""The input options of every ``apsam`` command that reads a scan, spelled once.

``add_scan_input_arguments(parser)`` adds::

    --format apsam|ztool|imtb|columns   --frame msd|dq|dq-lag|pn
    --kind admittance|impedance         --sign into|out-of       --f1 HZ
    --units si|pu  --base-mva MVA  --base-kv KV
    --columns MAP  --mag linear|db  --phase deg|rad  --sheet NAME|INDEX

and :func:`read_scan` reads a file with them into our MSD response
(:func:`apsam.formats.detect.read_scan_file`). With ``prefix="grid-"`` the same options are
added for a second file (``--grid-format``, ``--grid-frame``, ...). They do not inherit the
un-prefixed values (a device scan from one tool and a grid file from another are common, and
a guessed frame or sign is a silent error); only ``--f1`` is shared, and a grid file without
a fundamental frequency takes the device data's. A grid file that is an IMTB table of both
sides gives its network side (``Znet_*``; the device file, ``Zdut_*``).
"""

from __future__ import annotations

import dataclasses
import re
import warnings

from apsam.formats.detect import (
    FORMATS,
    MAG_UNITS,
    PHASE_UNITS,
    SIGNS,
    UNITS,
    ScanOptions,
    read_scan_file,
)
from apsam.frames import FRAMES
from apsam.response import KINDS

__all__ = ["add_scan_input_arguments", "read_scan", "scan_options"]

#: (option name, choices or None, metavar, type, help)
_OPTIONS = (
    ("format", FORMATS, None, str,
     "input format (default: detected from the content; 'columns' needs --columns)"),
    ("frame", FRAMES, None, str,
     "frame of the data: msd (ours), dq (q leads d), dq-lag (q lags d) or pn (positive/"
     "negative sequence at the injection frequency); default: the file's, else msd"),
    ("kind", KINDS, None, str, "what the data are (default: what the file says)"),
    ("sign", SIGNS, None, str,
     "direction of the current in the data: into the subsystem (ours, default) or out of it"),
    ("units", UNITS, None, str, "SI (S, ohm; default) or per unit (needs --base-mva, --base-kv)"),
    ("base-mva", None, "MVA", float,
     "per-unit power base, three-phase MVA (no default: needed with --units pu)"),
    ("base-kv", None, "KV", float,
     "per-unit voltage base, line-line kV (no default: needed with --units pu)"),
    ("columns", None, "MAP", str,
     "column map for --format columns, e.g. 'freq=f,11=Ydd_mag_dB:Ydd_phase_deg,12=...' "
     "(no default)"),
    ("mag", MAG_UNITS, None, str,
     "magnitude columns are linear or in dB (20 log10) (default: from the column names)"),
    ("phase", PHASE_UNITS, None, str,
     "phase columns are in degrees or radians (default: from the column names)"),
    ("sheet", None, "NAME|INDEX", str,
     "the sheet of a workbook (.xlsx, .xls, .ods): its name or its index counted from 1; "
     "needed when the workbook has more than one (default: its only sheet)"),
    ("dc-terminal", None, "fixed|open|OHM", str,
     "a Z-tool 3x3 AC/DC scan: what its DC side is connected to for the AC port's 2x2, an "
     "ideal DC voltage (fixed), nothing (open) or a resistance in ohm (no default: needed "
     "for such a file)"),
)


def _prefixed(text: str, prefix: str) -> str:
    """``text`` with the options it names spelled with ``prefix`` (the help of
    ``--grid-columns`` names ``--grid-format``, not the device file's ``--format``)."""
    if not prefix:
        return text
    return re.sub(r"--(" + "|".join(re.escape(o[0]) for o in _OPTIONS) + r")\b",
                  lambda mt: f"--{prefix}{mt.group(1)}", text)


def _dest(prefix: str, name: str) -> str:
    return f"{prefix}{name}".replace("-", "_")


def add_scan_input_arguments(parser, *, prefix: str = "", f1: bool = True,
                             what: str = "DATA") -> None:
    """Add the scan-input options to ``parser`` (an argument group).

    Parameters
    ----------
    parser : argparse.ArgumentParser
    prefix : str
        ``""`` for the command's scan, e.g. ``"grid-"`` for a second file.
    f1 : bool
        Also add ``--f1 HZ`` (False when the command already has it).
    what : str
        The file the options describe, for the group title.
    """
    group = parser.add_argument_group(f"input options of {what}")
    for name, choices, metavar, typ, text in _OPTIONS:
        kwargs = {"dest": _dest(prefix, name), "default": None, "type": typ,
                  "help": _prefixed(text, prefix)}
        if choices is not None:
            kwargs["choices"] = choices
        if metavar is not None:
            kwargs["metavar"] = metavar
        group.add_argument(f"--{prefix}{name}", **kwargs)
    if f1 and not prefix:
        group.add_argument("--f1", metavar="HZ", type=float, default=None,
                           help="fundamental frequency, Hz (default: the file's '# f1_hz' "
                           "line)")


def scan_options(args, *, prefix: str = "", f1_hz: float | None = None) -> ScanOptions:
    """The :class:`ScanOptions` given on the command line (``prefix`` as in
    :func:`add_scan_input_arguments`); ``f1_hz`` is used when ``--f1`` is not given."""
    values = {name.replace("-", "_"): getattr(args, _dest(prefix, name), None)
              for name, *_ in _OPTIONS}
    f1 = getattr(args, "f1", None)
    # a second file is the grid: an IMTB table of both sides then gives its network side
    return ScanOptions(f1_hz=f1 if f1 is not None else f1_hz, role="grid" if prefix else None,
                       **values)


def read_scan(path, args, *, prefix: str = "", f1_hz: float | None = None,
              notes: list[str] | None = None):
    """Read the scan at ``path`` with the command line's input options.

    ``f1_hz`` is the fundamental used when neither ``--f1`` nor the file gives one (for a
    grid file: the device data's). Python warnings raised while reading (e.g. "the data were
    sorted") are appended to ``notes`` as ``"<file name>: <message>"`` when a list is given,
    else left to propagate.

    Returns
    -------
    FrequencyResponse
        MSD, SI, current into the subsystem.
    """
    options = dataclasses.replace(scan_options(args, prefix=prefix), f1_fallback_hz=f1_hz)
    if notes is None:
        return read_scan_file(path, options)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        response = read_scan_file(path, options)
    notes.extend(f"{getattr(path, 'name', path)}: {w.message}" for w in caught)
    return response
