"""Scans as other tools write them: readers, units, per unit and magnitude/phase forms.

Every reader returns a :class:`RawScan` (the file's own frequency column and 2x2 entries, in
the file's frame, SI or per unit as the file is); :func:`read_scan_file` turns any of them,
with the user's :class:`ScanOptions`, into our :class:`~apsam.response.FrequencyResponse`
(MSD, SI, current into the subsystem). Frame transforms live in :mod:`apsam.frames` only.

The formats (:data:`FORMATS`, ``--format``; detected from the content when unambiguous,
:func:`detect_format`): ``apsam``, our CSV / NPZ / MAT (:mod:`apsam.formats.native`);
``ztool``, Z-tool's tab-separated dq text (q lags d, S; f1 50 Hz with a warning unless
``--f1``; :mod:`apsam.formats.ztool`); ``imtb``, IMTB's MIMO tables, CSV or ``.xlsx``,
``--f1`` required (:mod:`apsam.formats.imtb`); ``columns``, any CSV or sheet by a column
mapping, ``--columns freq=f,11=Ydd_mag_dB:Ydd_phase_deg,...``
(:mod:`apsam.formats.columns`). Values and per unit (``--units pu`` with ``--base-mva``,
``--base-kv``): :mod:`apsam.formats.values`; tables and :class:`RawScan`:
:mod:`apsam.formats.text` (all re-exported here). This module detects the format and holds
the one entry point, :func:`read_scan_file`.

Each format's layout, the units and per-unit rules, and the frames: ``docs/formats.md``.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np

from .. import frames
from ..errors import InputError
from ..response import KINDS, FrequencyResponse
from . import native as io
from .columns import parse_column_map, read_columns
from .imtb import imtb_header, read_imtb
from .sheets import is_workbook
from .text import ENTRY_NAMES, RawScan, _source_lines, _table
from .values import (
    MAG_UNITS,
    PHASE_UNITS,
    admittance_base_s,
    complex_to_polar,
    format_complex,
    parse_complex,
    per_unit_to_si,
    polar_to_complex,
    si_to_per_unit,
)
from .ztool import _looks_complex, read_ztool

__all__ = ["ENTRY_NAMES", "FORMATS", "MAG_UNITS", "PHASE_UNITS", "SIGNS", "UNITS",
           "ZTOOL_DEFAULT_F1_HZ", "RawScan", "ScanOptions", "admittance_base_s",
           "complex_to_polar", "detect_format", "format_complex", "parse_column_map",
           "parse_complex", "per_unit_to_si", "polar_to_complex", "read_columns", "read_imtb",
           "read_scan_file", "read_ztool", "si_to_per_unit"]

FORMATS = ("apsam", "ztool", "imtb", "columns")
UNITS = ("si", "pu")
SIGNS = ("into", "out-of")
#: f1 taken for a Z-tool file when no --f1 is given (Z-tool's own default), with a warning.
ZTOOL_DEFAULT_F1_HZ = 50.0


@dataclasses.dataclass(frozen=True)
class ScanOptions:
    """How to read a scan. ``None`` means: from the file, else the format's default.

    Parameters
    ----------
    format : {"apsam", "ztool", "imtb", "columns"} or None
        None: detected from the content.
    frame : {"msd", "dq", "dq-lag", "pn"} or None
    kind : {"admittance", "impedance"} or None
    sign : {"into", "out-of"} or None
        Direction of the current the file's data give (into the subsystem is ours).
    f1_hz : float or None
        Fundamental frequency, Hz.
    units : {"si", "pu"} or None
    base_mva, base_kv : float or None
        Per-unit bases: three-phase MVA, line-line kV.
    columns : str or None
        The column map of the ``columns`` format.
    mag, phase : str or None
        Units of magnitude (linear, db) and phase (deg, rad) columns.
    sheet : str or None
        The sheet of a workbook: its name, or its index counted from 1 (as text).
    role : {"device", "grid"} or None
        What the file is read as. A grid read from an IMTB table that holds both sides takes
        the network side (``Znet_*``); everything else ignores it.
    f1_fallback_hz : float or None
        Fundamental frequency (Hz) used when neither ``f1_hz`` nor the file gives one (for a
        grid file: the device data's).
    dc_terminal : str or None
        A Z-tool 3x3 AC/DC scan's DC side: ``"fixed"`` (an ideal DC voltage), ``"open"`` or a
        resistance in ohm (:func:`apsam.formats.ztool.terminated_ac`).
    """

    format: str | None = None
    frame: str | None = None
    kind: str | None = None
    sign: str | None = None
    f1_hz: float | None = None
    units: str | None = None
    base_mva: float | None = None
    base_kv: float | None = None
    columns: str | None = None
    mag: str | None = None
    phase: str | None = None
    f1_fallback_hz: float | None = None
    sheet: str | None = None
    role: str | None = None
    dc_terminal: str | None = None

    def __post_init__(self):
        for name, allowed in (("format", FORMATS), ("frame", frames.FRAMES), ("kind", KINDS),
                              ("sign", SIGNS), ("units", UNITS), ("mag", MAG_UNITS),
                              ("phase", PHASE_UNITS), ("role", ("device", "grid"))):
            value = getattr(self, name)
            if value is not None and value not in allowed:
                raise InputError(f"--{name}: unknown value {value!r} "
                                 f"(choose from {', '.join(allowed)})")
        if self.f1_hz is not None and (not np.isfinite(self.f1_hz) or self.f1_hz <= 0):
            raise InputError(f"--f1 must be a positive number of Hz, got {self.f1_hz!r}")
        if self.columns is not None and self.format not in (None, "columns"):
            raise InputError(f"--columns needs --format columns (not {self.format})")
        if self.units == "si" and (self.base_mva is not None or self.base_kv is not None):
            raise InputError("--base-mva/--base-kv are per-unit bases: they contradict "
                             "--units si")



def detect_format(path, sheet: str | None = None) -> str:
    """``apsam``, ``ztool`` or ``imtb`` from the file's extension and content; raise
    :class:`InputError` when it cannot tell (then ``--format`` decides)."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext in (".npz", ".mat"):
        return "apsam"
    if not path.exists():
        raise InputError(f"{path}: no such file")
    known = ext == ".csv" or is_workbook(path)
    where = str(path)
    try:
        # Z-tool's header has fewer cells than its rows: look at the first two lines as such
        where, _c, lines = _source_lines(path, sheet)
        if (len(lines) > 1 and lines[0][1] and lines[0][1][0].lower() == "f"
                and len(lines[1][1]) >= 2 and all(map(_looks_complex, lines[1][1]))):
            return "ztool"
        table = _table(path, sheet)
    except InputError as exc:
        if known:
            raise
        reason = str(exc).removeprefix(f"{where}: ").removeprefix(f"{path}: ")
        raise InputError(f"{where}: unknown extension '{ext}' and the content does not tell "
                         f"the format ({reason}); pass --format ({', '.join(FORMATS)})") from None
    lowered = [n.lower() for n in table.names]
    if ("y11_re" in lowered or "z11_re" in lowered) and "freq_hz" in lowered \
            and not is_workbook(path) and "title" not in table.meta:
        return "apsam"
    if imtb_header(table.names) is not None:
        return "imtb"
    what = "" if known else f"unknown extension '{ext}' and "
    raise InputError(f"{where}: {what}cannot tell the format from the content: pass --format "
                     f"({', '.join(FORMATS)}; 'columns' with --columns)")


def _units_from_meta(meta: dict, where: str) -> str | None:
    text = meta.get("units")
    if text is None:
        return None
    t = str(text).strip().lower().replace(" ", "").replace("-", "")
    if t in ("si", "s", "ohm", "siemens"):
        return "si"
    if t in ("pu", "perunit", "p.u."):
        return "pu"
    raise InputError(f"{where}: '# units = {text}' is neither SI nor pu")


def _reconcile(option, from_file, name: str, where: str):
    if option is not None and from_file is not None and option != from_file:
        raise InputError(f"{where}: the file says {name} {from_file}, but --{name} {option}")
    return option if option is not None else from_file


def read_scan_file(path, options: ScanOptions | None = None) -> FrequencyResponse:
    """Read any supported scan into our MSD, SI, current-into form.

    Parameters
    ----------
    path : path-like
    options : ScanOptions, optional
        What the file does not say (or says differently: then the two must agree).

    Returns
    -------
    FrequencyResponse
        MSD data; ``meta`` records the source format, frame, units and sign.

    Raises
    ------
    InputError
        One line naming the file (and row and column where it applies).
    """
    o = options or ScanOptions()
    path = Path(path)
    where = str(path)
    if not path.exists():
        raise InputError(f"{where}: no such file")
    fmt = o.format or ("columns" if o.columns else detect_format(path, o.sheet))
    if o.dc_terminal is not None and fmt != "ztool":
        raise InputError(f"{path}: --dc-terminal is for a Z-tool 3\u00d73 AC/DC scan, not a "
                         f"{fmt} file")
    if fmt == "columns" and not o.columns:
        raise InputError("--format columns needs --columns freq=COL,11=A:B,...")
    if fmt == "apsam" and (is_workbook(path) or o.sheet is not None):
        raise InputError(f"{where}: apsam's own format is CSV, NPZ or MAT; for a workbook "
                         "pass --format imtb or --format columns")
    if fmt == "apsam":
        return _read_apsam(path, o)
    raw = _read_raw(path, fmt, o)
    meta = raw.meta
    f1 = _fundamental(meta, o, fmt, where)
    units = _reconcile(o.units, _units_from_meta(meta, where), "units", where) or "si"
    matrix = _to_si(raw.matrix, raw.kind, units, o, meta, where)
    if (o.sign or "into") == "out-of":
        matrix = -matrix
    freq, matrix = frames.to_msd(raw.freq_hz, matrix, raw.frame, f1)
    if freq.size == 0:
        raise InputError(f"{where}: no MSD frequency has its {raw.frame} partners in the file")
    meta.update(_provenance(fmt, raw.frame, units, o))
    meta["units"] = "SI"
    meta.setdefault("source_file", where)
    try:
        return FrequencyResponse(freq, matrix, f1_hz=f1, kind=raw.kind, meta=meta)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def _no_polar_options(o: ScanOptions, where: str) -> None:
    """Refuse ``--mag``/``--phase`` for a format that has no magnitude/phase columns."""
    if o.mag or o.phase:
        raise InputError(f"{where}: --mag/--phase apply to column-mapped files only")


def _read_apsam(path: Path, o: ScanOptions) -> FrequencyResponse:
    """Our own CSV / NPZ / MAT (:func:`apsam.formats.native.read_response`), with the options
    applied:
    kind and units reconciled with the file, per unit to SI, the sign, the provenance."""
    where = str(path)
    _no_polar_options(o, where)
    try:
        response = io.read_response(path, f1_hz=o.f1_hz, frame=o.frame)
    except InputError as exc:
        if o.f1_hz is not None or o.f1_fallback_hz is None or (
                "fundamental frequency" not in str(exc)):
            raise
        response = io.read_response(path, f1_hz=o.f1_fallback_hz, frame=o.frame)
    kind = _reconcile(o.kind, response.kind, "kind", where)
    meta = dict(response.meta)
    units = _reconcile(o.units, _units_from_meta(meta, where), "units", where) or "si"
    matrix = _to_si(response.matrix, kind, units, o, meta, where)
    if (o.sign or "into") == "out-of":
        matrix = -matrix
    meta.update(_provenance("apsam", meta.get("input_frame", "msd"), units, o))
    if units == "pu":
        meta["units"] = "SI"
    return response.replace(matrix=matrix, meta=meta)


def _read_raw(path: Path, fmt: str, o: ScanOptions) -> RawScan:
    """The :class:`RawScan` of a foreign format (``ztool``, ``imtb`` or ``columns``), with
    frame and kind completed from the options; raise when either is still unknown."""
    where = str(path)
    if fmt == "ztool":
        _no_polar_options(o, where)
        raw = read_ztool(path, o.sheet, dc_terminal=o.dc_terminal)
        # a scan's frame is Z-tool's convention (another tool's file in this layout may say
        # otherwise with --frame); its dq_leading conversion names its frame in the header
        raw.frame = (_reconcile(o.frame, raw.frame, "frame", where)
                     if "ztool_conversion" in raw.meta else o.frame or raw.frame)
        raw.kind = o.kind or raw.kind
    elif fmt == "imtb":
        _no_polar_options(o, where)
        raw = read_imtb(path, o.frame, o.sheet, side="net" if o.role == "grid" else "dut")
        raw.kind = _reconcile(o.kind, raw.kind, "kind", where)
    else:
        raw = read_columns(path, o.columns, mag=o.mag, phase=o.phase, frame=o.frame,
                           sheet=o.sheet)
        raw.frame = _reconcile(o.frame, raw.frame, "frame", where)
        said = raw.meta.pop("kind", None)
        if said is not None and said not in KINDS:
            raise InputError(f"{where}: '# kind = {said}' is not admittance or impedance")
        raw.kind = _reconcile(o.kind, said, "kind", where)
    if raw.frame is None:
        raise InputError(f"{where}: the file does not say its frame: pass --frame "
                         f"({', '.join(frames.FRAMES)})")
    if raw.kind is None:
        raise InputError(f"{where}: the file does not say admittance or impedance: pass "
                         "--kind admittance|impedance")
    return raw


def _fundamental(meta: dict, o: ScanOptions, fmt: str, where: str) -> float:
    """f1 (Hz) of a foreign scan: ``--f1``, else the file's ``# f1_hz`` (popped from
    ``meta``), else the fallback, else (Z-tool) Z-tool's default with a warning."""
    f1 = o.f1_hz
    if f1 is None and "f1_hz" in meta:
        try:
            f1 = float(meta.pop("f1_hz"))
        except ValueError:
            raise InputError(f"{where}: '# f1_hz' is not a number") from None
    meta.pop("f1_hz", None)
    if f1 is None:
        f1 = o.f1_fallback_hz
    if f1 is None and fmt == "ztool":
        # Z-tool's files do not record f1; its own default (f0) is 50 Hz. Said, not hidden.
        f1 = ZTOOL_DEFAULT_F1_HZ
        meta["f1_assumed"] = True
        # stacklevel 3: the warning names the caller of read_scan_file
        warnings.warn(f"{where}: a Z-tool file does not record f1; assumed "
                      f"{ZTOOL_DEFAULT_F1_HZ:g} Hz (Z-tool's default; pass --f1 otherwise)",
                      stacklevel=3)
    if f1 is None and "imtb_columns" in meta:
        raise InputError(f"{where}: IMTB's files do not record the fundamental frequency: "
                         "pass --f1 HZ (IMTB's default is 50)")
    if f1 is None:
        raise InputError(f"{where}: no fundamental frequency (pass --f1 HZ)")
    return f1


def _to_si(matrix, kind, units, o: ScanOptions, meta: dict, where: str):
    if units == "si":
        return np.asarray(matrix)
    mva = o.base_mva if o.base_mva is not None else _meta_float(meta, "base_mva", where)
    kv = o.base_kv if o.base_kv is not None else _meta_float(meta, "base_kv", where)
    if mva is None or kv is None:
        raise InputError(f"{where}: per-unit data need --base-mva MVA and --base-kv KV "
                         "(line-line)")
    meta["base_mva"], meta["base_kv"] = float(mva), float(kv)
    return per_unit_to_si(matrix, kind, mva, kv)


def _meta_float(meta, key, where):
    if key not in meta:
        return None
    try:
        return float(meta[key])
    except (TypeError, ValueError):
        raise InputError(f"{where}: '# {key}' is not a number") from None


def _provenance(fmt: str, frame: str, units: str, o: ScanOptions) -> dict:
    out = {"input_format": fmt, "input_frame": frame}
    if units != "si":
        out["input_units"] = units
    if (o.sign or "into") != "into":
        out["input_sign"] = o.sign
    return out
