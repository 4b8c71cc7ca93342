"""Scans as other tools write them: readers, units, per unit and magnitude/phase forms.

Every reader returns a :class:`RawScan` (the file's own frequency column and 2x2 entries, in
the file's frame, SI or per unit as the file is); :func:`read_scan_file` turns any of them,
with the user's :class:`ScanOptions`, into our :class:`~apsam.response.FrequencyResponse`
(MSD, SI, current into the subsystem). Frame transforms live in :mod:`apsam.frames` only.

Formats (``--format``; detected from the content when unambiguous):

``apsam``
    Our CSV / NPZ / MAT (:mod:`apsam.io`; design.md item 7), with an optional
    ``# frame = ...`` line.
``ztool``
    Z-tool's tab-separated text: a header ``f <block>_d <block>_q``, then one row per dq
    frequency: the frequency and the 2x2 matrix row-major (dd, dq, qd, qq), each a complex
    literal such as ``(1.5e+00+0.0e+00j)``; q lags d; admittance in S. The file does not
    record f1: without ``--f1``, 50 Hz (Z-tool's default) is taken, with a warning.
``imtb``
    An IMTB-style CSV: a frequency column (``f``, ``freq``, ``freq_hz``, ``frequency``, ...)
    and ``<element>_re`` / ``<element>_im`` columns, element ``dd, dq, qd, qq`` (dq frames),
    ``pp, pn, np, nn`` or ``11, 12, 21, 22``, optionally prefixed by ``Y``/``Z``; the frame
    is the user's (``--frame``).
``columns``
    Any CSV by column mapping, ``--columns freq=f,11=Ydd_mag_dB:Ydd_phase_deg,...``: the
    frequency column and, for each entry (``11, 12, 21, 22`` or the frame's names), two
    columns, real:imaginary or magnitude:phase. Which, and the units, come from the column
    names (``re``/``im``, ``mag``/``abs``, ``phase``/``ang``, ``dB``, ``deg``, ``rad``) or
    from ``--mag linear|db`` and ``--phase deg|rad``; names that disagree are refused.

Magnitudes in dB are ``20 log10 |x|`` of the value in the file's unit (S, ohm or per unit).
Per unit: ``--units pu`` with ``--base-mva`` (three-phase) and ``--base-kv`` (line-line);
the admittance base is ``S_base / V_base^2`` (S), the impedance base its inverse.
"""

from __future__ import annotations

import dataclasses
import re
import warnings
from pathlib import Path

import numpy as np

from . import frames, io
from .errors import InputError
from .response import KINDS, FrequencyResponse

__all__ = ["FORMATS", "MAG_UNITS", "PHASE_UNITS", "SIGNS", "UNITS", "RawScan", "ScanOptions",
           "admittance_base_s", "complex_to_polar", "detect_format", "format_complex",
           "parse_complex", "per_unit_to_si", "polar_to_complex", "read_columns",
           "read_imtb", "read_scan_file", "read_ztool", "si_to_per_unit"]

FORMATS = ("apsam", "ztool", "imtb", "columns")
UNITS = ("si", "pu")
SIGNS = ("into", "out-of")
MAG_UNITS = ("linear", "db")
#: f1 taken for a Z-tool file when no --f1 is given (Z-tool's own default), with a warning.
ZTOOL_DEFAULT_F1_HZ = 50.0
PHASE_UNITS = ("deg", "rad")

#: Names of the four entries, row-major, per frame (``11`` etc. are accepted for every frame).
ENTRY_NAMES = {"msd": ("11", "12", "21", "22"), "dq": ("dd", "dq", "qd", "qq"),
               "dq-lag": ("dd", "dq", "qd", "qq"), "pn": ("pp", "pn", "np", "nn")}
_POSITION = {name: k for names in ENTRY_NAMES.values() for k, name in enumerate(names)}
_FREQ_NAMES = ("f", "freq", "freq_hz", "frequency", "f_hz", "frequency_hz", "fp", "fp_hz",
               "frequency (hz)", "freq (hz)", "f (hz)")


# -- values ------------------------------------------------------------------------------
def parse_complex(text: str) -> complex:
    """A complex literal as numpy and Python write it (``(1+2j)``, ``1.5e-3-2e-4j``,
    ``3+-4j``, a plain real number); raises ValueError otherwise."""
    t = text.strip()
    if t.startswith("(") and t.endswith(")"):
        t = t[1:-1].strip()
    # numpy can write "1+-2j"; some tools write "i" for the imaginary unit ("inf" keeps its i)
    t = t.replace(" ", "").replace("+-", "-").replace("-+", "-").replace("i", "j")
    t = t.replace("jnf", "inf")
    return complex(t)


def format_complex(value: complex) -> str:
    """``(re+imj)`` with 17 significant digits: :func:`parse_complex` reads it back exactly."""
    return f"({value.real:.17g}{value.imag:+.17g}j)"


def polar_to_complex(mag, phase, *, mag_unit: str = "linear", phase_unit: str = "deg"):
    """Magnitude and phase -> complex. ``mag_unit`` linear or db (``20 log10``);
    ``phase_unit`` deg or rad."""
    if mag_unit not in MAG_UNITS or phase_unit not in PHASE_UNITS:
        raise InputError(f"magnitude unit must be one of {MAG_UNITS} and phase unit one of "
                         f"{PHASE_UNITS}, got {mag_unit!r}, {phase_unit!r}")
    m = np.asarray(mag, dtype=float)
    p = np.asarray(phase, dtype=float)
    a = 10.0 ** (m / 20.0) if mag_unit == "db" else m
    rad = np.deg2rad(p) if phase_unit == "deg" else p
    return a * np.exp(1j * rad)


def complex_to_polar(z, *, mag_unit: str = "linear", phase_unit: str = "deg"):
    """Complex -> (magnitude, phase), the inverse of :func:`polar_to_complex`."""
    if mag_unit not in MAG_UNITS or phase_unit not in PHASE_UNITS:
        raise InputError(f"magnitude unit must be one of {MAG_UNITS} and phase unit one of "
                         f"{PHASE_UNITS}, got {mag_unit!r}, {phase_unit!r}")
    z = np.asarray(z, dtype=complex)
    a = np.abs(z)
    with np.errstate(divide="ignore"):
        mag = 20.0 * np.log10(a) if mag_unit == "db" else a
    ph = np.angle(z)
    return mag, (np.rad2deg(ph) if phase_unit == "deg" else ph)


def admittance_base_s(base_mva: float, base_kv: float) -> float:
    """Admittance base ``S_base / V_base^2`` in S (MVA three-phase, kV line-line)."""
    for name, v in (("--base-mva", base_mva), ("--base-kv", base_kv)):
        if v is None or not np.isfinite(v) or v <= 0:
            raise InputError(f"{name} must be a positive number, got {v!r}")
    return base_mva * 1e6 / (base_kv * 1e3) ** 2


def per_unit_to_si(matrix, kind: str, base_mva: float, base_kv: float) -> np.ndarray:
    """Per-unit 2x2 data -> S (admittance) or ohm (impedance)."""
    yb = admittance_base_s(base_mva, base_kv)
    scale = yb if kind == "admittance" else 1.0 / yb
    return np.asarray(matrix) * scale


def si_to_per_unit(matrix, kind: str, base_mva: float, base_kv: float) -> np.ndarray:
    """S or ohm -> per unit (inverse of :func:`per_unit_to_si`)."""
    yb = admittance_base_s(base_mva, base_kv)
    scale = yb if kind == "admittance" else 1.0 / yb
    return np.asarray(matrix) / scale


# -- options and the raw scan --------------------------------------------------------------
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
    f1_fallback_hz : float or None
        Fundamental frequency (Hz) used when neither ``f1_hz`` nor the file gives one (for a
        grid file: the device data's).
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

    def __post_init__(self):
        for name, allowed in (("format", FORMATS), ("frame", frames.FRAMES), ("kind", KINDS),
                              ("sign", SIGNS), ("units", UNITS), ("mag", MAG_UNITS),
                              ("phase", PHASE_UNITS)):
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


@dataclasses.dataclass
class RawScan:
    """A scan as the file has it: its frequency column (Hz), entries, and what it says."""

    freq_hz: np.ndarray
    matrix: np.ndarray
    where: str
    frame: str | None = None
    kind: str | None = None
    f1_hz: float | None = None
    meta: dict = dataclasses.field(default_factory=dict)


# -- text helpers ------------------------------------------------------------------------------
def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text (UTF-8) file") from None


def _split(line: str, delim: str | None) -> list[str]:
    return [c.strip() for c in (line.split(delim) if delim else line.split())]


def _delimiter(header: str) -> str | None:
    if "\t" in header:
        return "\t"
    if "," in header:
        return ","
    if ";" in header:
        return ";"
    return None


def _table(path: Path):
    """(meta, header line number, header cells, delimiter, data rows [(lineno, cells)])."""
    text = _read_text(path)
    meta, header, rows, delim = {}, None, [], None
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            if header is None and "=" in line:
                key, _, value = line[1:].partition("=")
                meta[key.strip()] = value.strip()
            continue
        if header is None:
            delim = _delimiter(raw)
            header = (lineno, _split(raw.strip("\r\n"), delim))
        else:
            rows.append((lineno, _split(raw.strip("\r\n"), delim)))
    if header is None:
        raise InputError(f"{path}: no header line")
    if not rows:
        raise InputError(f"{path}: no data rows")
    return meta, header[0], header[1], delim, rows


def _number(cell: str, where: str, lineno: int, col: str) -> float:
    try:
        v = float(cell)
    except ValueError:
        raise InputError(f"{where}, row {lineno}, column {col}: {cell!r} is not a number") \
            from None
    if not np.isfinite(v):
        raise InputError(f"{where}, row {lineno}, column {col}: value is {cell}")
    return v


def _check_increasing(freq: np.ndarray, lines: list[int], where: str, col: str) -> None:
    bad = np.flatnonzero(np.diff(freq) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(f"{where}, row {lines[k]}, column {col}: frequency {freq[k]:g} Hz is "
                         f"not above the previous row's {freq[k - 1]:g} Hz (the frequency "
                         "column must be strictly increasing)")


def _check_matrix_finite(matrix: np.ndarray, lines: list[int], where: str, names) -> None:
    bad = ~np.isfinite(matrix.reshape(-1, 4))
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"{where}, row {lines[r]}, column {names[c]}: value is not finite")


# -- Z-tool ---------------------------------------------------------------------------------
def _looks_complex(cell: str) -> bool:
    return "j" in cell.lower() and any(ch.isdigit() for ch in cell)


def read_ztool(path) -> RawScan:
    """Read Z-tool's tab-separated text (module docstring): dq-lag frame, admittance."""
    path = Path(path)
    where = str(path)
    meta, hline, names, _delim, rows = _table(path)
    if not names or names[0].lower() != "f":
        raise InputError(f"{where}, row {hline}: a Z-tool header starts with 'f' "
                         f"(got {names[0] if names else ''!r})")
    block = names[1][:-2] if len(names) > 1 and names[1].endswith("_d") else None
    cols = ("f", "dd", "dq", "qd", "qq")
    values = np.empty((len(rows), 5), dtype=complex)
    lines = []
    for r, (lineno, cells) in enumerate(rows):
        if len(cells) != 5:
            raise InputError(f"{where}, row {lineno}: {len(cells)} cells, a Z-tool row has 5 "
                             "(f, dd, dq, qd, qq)")
        for c, cell in enumerate(cells):
            try:
                v = parse_complex(cell)
            except ValueError:
                raise InputError(f"{where}, row {lineno}, column {cols[c]}: {cell!r} is not a "
                                 "complex number") from None
            if not (np.isfinite(v.real) and np.isfinite(v.imag)):
                raise InputError(f"{where}, row {lineno}, column {cols[c]}: value is {cell}")
            values[r, c] = v
        lines.append(lineno)
    f = values[:, 0]
    bad = np.flatnonzero(f.imag != 0)
    if bad.size:
        raise InputError(f"{where}, row {lines[bad[0]]}, column f: the frequency "
                         f"{rows[bad[0]][1][0]} has an imaginary part")
    freq = f.real.copy()
    _check_increasing(freq, lines, where, "f")
    if block:
        meta.setdefault("scan_block", block)
    return RawScan(freq, values[:, 1:].reshape(-1, 2, 2), where, frame="dq-lag",
                   kind="admittance", meta=meta)


# -- IMTB-style CSV -----------------------------------------------------------------------------
_IMTB = re.compile(r"^(?:(?P<prefix>[yz])[_ ]?)?(?P<entry>dd|dq|qd|qq|pp|pn|np|nn|11|12|21|22)"
                   r"[_ ](?P<part>re|im)$")


def _freq_column(names: list[str]) -> int | None:
    lowered = [n.lower() for n in names]
    for cand in _FREQ_NAMES:
        if cand in lowered:
            return lowered.index(cand)
    return None


def read_imtb(path, frame: str | None = None) -> RawScan:
    """Read an IMTB-style CSV (module docstring). ``frame`` is required (the file does not
    say it), unless a ``# frame = ...`` line does."""
    path = Path(path)
    where = str(path)
    meta, hline, names, _, rows = _table(path)
    fcol = _freq_column(names)
    if fcol is None:
        raise InputError(f"{where}, row {hline}: missing column 'freq' (a frequency column "
                         "named f, freq, freq_hz or frequency)")
    found, prefixes = {}, set()
    for k, name in enumerate(names):
        m = _IMTB.match(name.strip().lower())
        if m:
            found[(m["entry"], m["part"])] = k
            if m["prefix"]:
                prefixes.add(m["prefix"])
    if len(prefixes) > 1:
        raise InputError(f"{where}, row {hline}: both Y and Z columns (one kind per file)")
    kind = {"y": "admittance", "z": "impedance"}.get(next(iter(prefixes), ""), None)
    file_frame = meta.pop("frame", None)
    if file_frame is not None:
        frames.check_frame(file_frame, f"{where}: '# frame'")
        if frame is not None and frame != file_frame:
            raise InputError(f"{where}: '# frame = {file_frame}' contradicts --frame {frame}")
    frame = frame or file_frame
    if frame is None:
        raise InputError(f"{where}: an IMTB-style CSV does not say its frame: pass --frame "
                         f"({', '.join(frames.FRAMES)})")
    entries = ENTRY_NAMES[frame]
    pre = next(iter(prefixes), "")
    idx = []
    for e in entries:
        alt = ENTRY_NAMES["msd"][ENTRY_NAMES[frame].index(e)]
        for part in ("re", "im"):
            key = (e, part) if (e, part) in found else (alt, part)
            if key not in found:
                raise InputError(f"{where}, row {hline}: missing column "
                                 f"'{pre.upper()}{e}_{part}'")
            idx.append(found[key])
    freq, vals, lines = _numeric_rows(rows, names, [fcol, *idx], where)
    _check_increasing(freq, lines, where, names[fcol])
    m = np.empty((len(rows), 4), dtype=complex)
    m.real = vals[:, 0::2]
    m.imag = vals[:, 1::2]
    return RawScan(freq, m.reshape(-1, 2, 2), where, frame=frame, kind=kind, meta=meta)


def _numeric_rows(rows, names, idx, where):
    vals = np.empty((len(rows), len(idx)))
    lines = []
    for r, (lineno, cells) in enumerate(rows):
        if len(cells) != len(names):
            raise InputError(f"{where}, row {lineno}: {len(cells)} cells, the header has "
                             f"{len(names)}")
        for c, k in enumerate(idx):
            vals[r, c] = _number(cells[k], where, lineno, names[k])
        lines.append(lineno)
    return vals[:, 0].copy(), vals[:, 1:], lines


# -- column-mapped CSV ----------------------------------------------------------------------
def _tokens(name: str) -> set[str]:
    return set(t for t in re.split(r"[^a-z0-9]+", name.lower()) if t)


def _pair_form(first: str, second: str) -> str | None:
    """"polar", "rect" or None (no hint) from the two column names."""
    t1, t2 = _tokens(first), _tokens(second)
    polar = bool(t1 & {"mag", "abs", "amp", "magnitude", "db"}
                 or t2 & {"phase", "ang", "angle", "arg", "deg", "rad", "degree", "degrees"})
    rect = bool(t1 & {"re", "real"} or t2 & {"im", "imag"})
    if polar and rect:
        return "conflict"
    return "polar" if polar else ("rect" if rect else None)


def _unit_hint(name: str, choices: dict[str, set[str]]) -> str | None:
    t = _tokens(name)
    hits = [u for u, words in choices.items() if t & words]
    return hits[0] if len(hits) == 1 else (None if not hits else "conflict")


_MAG_WORDS = {"db": {"db"}, "linear": {"lin", "linear"}}
_PHASE_WORDS = {"deg": {"deg", "degree", "degrees"}, "rad": {"rad", "radian", "radians"}}


def parse_column_map(spec: str) -> tuple[str, dict[int, tuple[str, str]]]:
    """``freq=f,11=a:b,...`` -> (frequency column, {entry position 0..3: (col, col)})."""
    fcol, pairs = None, {}
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        key, eq, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not eq or not value:
            raise InputError(f"--columns: {item!r} is not KEY=COLUMN")
        if key.lower() in ("freq", "f", "frequency"):
            fcol = value
            continue
        pos = _POSITION.get(key.lower())
        if pos is None:
            raise InputError(f"--columns: unknown entry {key!r} (use freq, 11, 12, 21, 22 or "
                             "the frame's names dd/dq/qd/qq, pp/pn/np/nn)")
        a, colon, b = value.partition(":")
        if not colon or not a.strip() or not b.strip():
            raise InputError(f"--columns: {key}={value!r} needs two columns, FIRST:SECOND "
                             "(real:imaginary or magnitude:phase)")
        if pos in pairs:
            raise InputError(f"--columns: entry {key} given twice")
        pairs[pos] = (a.strip(), b.strip())
    if fcol is None:
        raise InputError("--columns: missing 'freq=COLUMN'")
    missing = [ENTRY_NAMES["msd"][k] for k in range(4) if k not in pairs]
    if missing:
        raise InputError(f"--columns: missing entr{'y' if len(missing) == 1 else 'ies'} "
                         f"{', '.join(missing)}")
    return fcol, pairs


def read_columns(path, spec: str, *, mag: str | None = None, phase: str | None = None,
                 frame: str | None = None) -> RawScan:
    """Read any CSV by the column map ``spec`` (module docstring)."""
    path = Path(path)
    where = str(path)
    fname, pairs = parse_column_map(spec)
    meta, hline, names, _, rows = _table(path)
    lookup = {n: k for k, n in enumerate(names)}
    lookup_ci = {n.lower(): k for k, n in enumerate(names)}

    def col(name):
        k = lookup.get(name, lookup_ci.get(name.lower()))
        if k is None:
            raise InputError(f"{where}, row {hline}: missing column '{name}'")
        return k

    forms, mag_units, phase_units = {}, {}, {}
    for pos, (a, b) in sorted(pairs.items()):
        form = _pair_form(a, b)
        if form == "conflict":
            raise InputError(f"{where}: columns '{a}' and '{b}' mix real/imaginary and "
                             "magnitude/phase names")
        if form is None:
            form = "polar" if (mag or phase) else "rect"
        forms[pos] = form
        if form == "polar":
            mu = _unit_hint(a, _MAG_WORDS) or mag or "linear"
            pu = _unit_hint(b, _PHASE_WORDS) or phase
            if "conflict" in (mu, pu):
                raise InputError(f"{where}: column '{a if mu == 'conflict' else b}' names two "
                                 "units")
            if mag is not None and mu != mag:
                raise InputError(f"{where}: column '{a}' says {mu}, but --mag {mag}")
            if phase is not None and pu is not None and pu != phase:
                raise InputError(f"{where}: column '{b}' says {pu}, but --phase {phase}")
            if pu is None:
                raise InputError(f"{where}: column '{b}' does not say deg or rad: pass "
                                 "--phase deg|rad")
            mag_units[pos], phase_units[pos] = (mu, a), (pu, b)
    for units, what in ((mag_units, "magnitude"), (phase_units, "phase")):
        seen = {}
        for u, name in units.values():
            seen.setdefault(u, name)
        if len(seen) > 1:
            (u1, n1), (u2, n2) = list(seen.items())[:2]
            raise InputError(f"{where}: mixed {what} units: column '{n1}' is {u1}, column "
                             f"'{n2}' is {u2}")
    if len(set(forms.values())) > 1:
        rect = next(pairs[p][0] for p, f in forms.items() if f == "rect")
        pol = next(pairs[p][0] for p, f in forms.items() if f == "polar")
        raise InputError(f"{where}: mixed units: column '{rect}' is real/imaginary, column "
                         f"'{pol}' is magnitude/phase")
    fk = col(fname)
    idx = [col(c) for pos in range(4) for c in pairs[pos]]
    freq, vals, lines = _numeric_rows(rows, names, [fk, *idx], where)
    _check_increasing(freq, lines, where, names[fk])
    m = np.empty((len(rows), 4), dtype=complex)
    for pos in range(4):
        first, second = vals[:, 2 * pos], vals[:, 2 * pos + 1]
        if forms[pos] == "rect":
            m[:, pos].real = first
            m[:, pos].imag = second
        else:
            m[:, pos] = polar_to_complex(first, second, mag_unit=mag_units[pos][0],
                                         phase_unit=phase_units[pos][0])
    file_frame = meta.pop("frame", None)
    if file_frame is not None:
        frames.check_frame(file_frame, f"{where}: '# frame'")
    return RawScan(freq, m.reshape(-1, 2, 2), where, frame=file_frame, meta=meta)


# -- detection and the one entry point ----------------------------------------------------------
def detect_format(path) -> str:
    """``apsam``, ``ztool`` or ``imtb`` from the file's extension and content; raise
    :class:`InputError` when it cannot tell (then ``--format`` decides)."""
    path = Path(path)
    ext = path.suffix.lower()
    if ext in (".npz", ".mat"):
        return "apsam"
    if not path.exists():
        raise InputError(f"{path}: no such file")
    try:
        _meta, _hline, names, _, rows = _table(path)
    except InputError as exc:
        if ext == ".csv":
            raise
        reason = str(exc).removeprefix(f"{path}: ")
        raise InputError(f"{path}: unknown extension '{ext}' and the content does not tell the "
                         f"format ({reason}); pass --format ({', '.join(FORMATS)})") from None
    lowered = [n.lower() for n in names]
    if ("y11_re" in lowered or "z11_re" in lowered) and "freq_hz" in lowered:
        return "apsam"
    first = rows[0][1]
    if lowered and lowered[0] == "f" and len(first) == 5 and all(map(_looks_complex, first)):
        return "ztool"
    if _freq_column(names) is not None and any(_IMTB.match(n.lower()) for n in names):
        return "imtb"
    what = "" if ext == ".csv" else f"unknown extension '{ext}' and "
    raise InputError(f"{path}: {what}cannot tell the format from the content: pass --format "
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
    fmt = o.format or ("columns" if o.columns else detect_format(path))
    if fmt == "columns" and not o.columns:
        raise InputError("--format columns needs --columns freq=COL,11=A:B,...")
    if fmt == "apsam":
        if o.mag or o.phase:
            raise InputError(f"{where}: --mag/--phase apply to column-mapped files only")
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
        meta.update(_provenance(fmt, meta.get("input_frame", "msd"), units, o))
        if units == "pu":
            meta["units"] = "SI"
        return response.replace(matrix=matrix, meta=meta)
    if fmt == "ztool":
        if o.mag or o.phase:
            raise InputError(f"{where}: --mag/--phase apply to column-mapped files only")
        raw = read_ztool(path)
        raw.frame = o.frame or raw.frame
        raw.kind = o.kind or raw.kind
    elif fmt == "imtb":
        if o.mag or o.phase:
            raise InputError(f"{where}: --mag/--phase apply to column-mapped files only")
        raw = read_imtb(path, o.frame)
        raw.kind = _reconcile(o.kind, raw.kind, "kind", where)
    else:
        raw = read_columns(path, o.columns, mag=o.mag, phase=o.phase, frame=o.frame)
        raw.frame = _reconcile(o.frame, raw.frame, "frame", where)
        raw.kind = o.kind or raw.meta.pop("kind", None)
        if raw.kind is not None and raw.kind not in KINDS:
            raise InputError(f"{where}: '# kind = {raw.kind}' is not admittance or impedance")
    if raw.frame is None:
        raise InputError(f"{where}: the file does not say its frame: pass --frame "
                         f"({', '.join(frames.FRAMES)})")
    if raw.kind is None:
        raise InputError(f"{where}: the file does not say admittance or impedance: pass "
                         "--kind admittance|impedance")
    meta = raw.meta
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
        warnings.warn(f"{where}: a Z-tool file does not record f1; assumed "
                      f"{ZTOOL_DEFAULT_F1_HZ:g} Hz (Z-tool's default; pass --f1 otherwise)",
                      stacklevel=2)
    if f1 is None:
        raise InputError(f"{where}: no fundamental frequency (pass --f1 HZ)")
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
