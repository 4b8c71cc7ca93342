"""Tables in scan files: reading the text, the header and rows, numbers, and the raw scan
every reader returns (:mod:`apsam.scan_formats`)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from .errors import InputError

#: Names of the four entries, row-major, per frame (``11`` etc. are accepted for every frame).
ENTRY_NAMES = {"msd": ("11", "12", "21", "22"), "dq": ("dd", "dq", "qd", "qq"),
               "dq-lag": ("dd", "dq", "qd", "qq"), "pn": ("pp", "pn", "np", "nn")}
_POSITION = {name: k for names in ENTRY_NAMES.values() for k, name in enumerate(names)}
_FREQ_NAMES = ("f", "freq", "freq_hz", "frequency", "f_hz", "frequency_hz", "fp", "fp_hz",
               "frequency (hz)", "freq (hz)", "f (hz)")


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


def _freq_column(names: list[str]) -> int | None:
    lowered = [n.lower() for n in names]
    for cand in _FREQ_NAMES:
        if cand in lowered:
            return lowered.index(cand)
    return None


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
