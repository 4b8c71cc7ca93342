"""The ``ztool`` scan format: Z-tool's tab-separated text (:mod:`apsam.scan_formats`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError
from .scan_formats_text import RawScan, _check_increasing, _table
from .scan_formats_values import parse_complex


def _looks_complex(cell: str) -> bool:
    return "j" in cell.lower() and any(ch.isdigit() for ch in cell)


def read_ztool(path) -> RawScan:
    """Read Z-tool's tab-separated text (the ``ztool`` format of :mod:`apsam.scan_formats`):
    dq-lag frame, admittance."""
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
