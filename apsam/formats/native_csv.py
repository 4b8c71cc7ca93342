"""The text layout of the native CSV (:mod:`apsam.formats.native`): its column names,
``# key = value`` metadata lines, and the parsing of a file's text into checked numbers.

Contract: :mod:`.native` reads and writes the format through these helpers alone, so that
what is written here is what is read back (values and metadata unchanged); every problem is an
:class:`apsam.errors.InputError` naming the file, line and column.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..response import KINDS

_ENTRIES = ("11", "12", "21", "22")
_PREFIX = {"admittance": "y", "impedance": "z"}


#: The CSV columns of the per-point uncertainty.
U_COLUMNS = tuple(f"u{e}" for e in _ENTRIES)


def csv_columns(kind: str) -> list[str]:
    """The CSV header for ``kind`` ("admittance" -> ``y11_re, ...``)."""
    p = _PREFIX[kind]
    return ["freq_hz"] + [f"{p}{e}_{part}" for e in _ENTRIES for part in ("re", "im")]


def meta_value(text: str):
    """A ``# key = value`` line's value: JSON where it parses, else the text itself."""
    try:
        return json.loads(text)
    except ValueError:
        return text


def _meta_text(value) -> str:
    """One-line text of a metadata value that :func:`meta_value` reads back unchanged.

    A plain string is written as it is, unless reading it back would change it (it parses as
    JSON, e.g. "50" or "true"; it has surrounding blanks or line breaks): then, like every
    other value, it is written as JSON.
    """
    # splitlines() (used by the reader) also breaks at \f, \v, \x1c-\x1e, \x85, \u2028, ...;
    # JSON escapes all of them (ensure_ascii)
    if (isinstance(value, str) and value == value.strip() and len(value.splitlines()) <= 1
            and meta_value(value) == value):
        return value
    return json.dumps(value)


def _check_meta_key(key, where: str) -> str:
    text = str(key)
    if not text or text != text.strip() or "=" in text or len(text.splitlines()) > 1:
        raise InputError(f"{where}: metadata key {text!r} cannot be written as '# key = value'")
    return text


def _check_kind(kind: str, where: str) -> str:
    if kind not in KINDS:
        raise InputError(f"{where}: kind must be 'admittance' or 'impedance', got {kind!r}")
    return kind


def _csv_text(path: Path) -> str:
    """The file's text (UTF-8, a byte-order mark dropped); :class:`InputError` if unreadable."""
    try:
        return path.read_text(encoding="utf-8-sig")
    except OSError as exc:
        raise InputError(f"{path}: cannot read file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text (UTF-8) CSV file") from None


def _csv_lines(text: str, where: str):
    """``(meta, (header line number, header cells), [(line number, cells), ...])`` of a CSV
    text: ``# key = value`` lines before the header are the metadata, other comment lines
    and blank lines are skipped."""
    meta: dict = {}
    header = None
    rows: list[tuple[int, list[str]]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            if header is None and "=" in line:
                key, _, value = line[1:].partition("=")
                meta[key.strip()] = meta_value(value.strip())
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            header = (lineno, cells)
        else:
            rows.append((lineno, cells))
    if header is None:
        raise InputError(f"{where}: no header line (expected 'freq_hz,y11_re,...')")
    return meta, header, rows


def _csv_columns_of(header, meta: dict, where: str):
    """``(kind, wanted columns, {column: index in the header})`` from the header (``y11_re``:
    admittance, ``z11_re``: impedance), checked against a ``# kind`` line (popped)."""
    hline, names = header
    lowered = [n.lower() for n in names]
    if "y11_re" in lowered:
        kind = "admittance"
    elif "z11_re" in lowered:
        kind = "impedance"
    else:
        raise InputError(f"{where}, line {hline}: missing column 'y11_re' (or 'z11_re')")
    if "kind" in meta:
        declared = _check_kind(str(meta.pop("kind")), where)
        if declared != kind:
            raise InputError(f"{where}: '# kind = {declared}' contradicts the {kind} columns")
    wanted = csv_columns(kind)
    index = {}
    for col in wanted:
        if col not in lowered:
            raise InputError(f"{where}, line {hline}: missing column '{col}'")
        index[col] = lowered.index(col)
    # the uncertainty columns: all four or none
    present = [c for c in U_COLUMNS if c in lowered]
    if present:
        missing = [c for c in U_COLUMNS if c not in lowered]
        if missing:
            raise InputError(f"{where}, line {hline}: uncertainty column '{missing[0]}' "
                             f"missing (give all of {', '.join(U_COLUMNS)} or none)")
        wanted = wanted + list(U_COLUMNS)
        index.update({c: lowered.index(c) for c in U_COLUMNS})
    return kind, wanted, index


def _csv_values(rows, n_names: int, wanted: list[str], index: dict[str, int],
                where: str) -> np.ndarray:
    """The ``wanted`` columns of the data rows as finite floats, shape (rows, columns);
    :class:`InputError` naming line and column of a short row or a bad cell."""
    values = np.empty((len(rows), len(wanted)))
    for r, (lineno, cells) in enumerate(rows):
        if len(cells) != n_names:
            raise InputError(
                f"{where}, line {lineno}: {len(cells)} cells, the header has {n_names}"
            )
        for c, col in enumerate(wanted):
            cell = cells[index[col]]
            try:
                v = float(cell)
            except ValueError:
                raise InputError(
                    f"{where}, line {lineno}, column {col}: {cell!r} is not a number"
                ) from None
            if not np.isfinite(v):
                raise InputError(f"{where}, line {lineno}, column {col}: value is {cell}")
            values[r, c] = v
    return values


def _check_no_duplicate_rows(freq: np.ndarray, rows, where: str) -> None:
    """Raise :class:`InputError` naming the two lines of the first duplicate frequency."""
    order = np.argsort(freq, kind="stable")
    same = np.flatnonzero(np.diff(freq[order]) == 0)
    if same.size:
        first, second = sorted((rows[order[same[0]]][0], rows[order[same[0] + 1]][0]))
        raise InputError(f"{where}, lines {first} and {second}: duplicate frequency "
                         f"{freq[order[same[0]]]:g} Hz")
