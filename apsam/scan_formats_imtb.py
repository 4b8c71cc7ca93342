"""The ``imtb`` scan format: an IMTB-style CSV (:mod:`apsam.scan_formats`)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from . import frames
from .errors import InputError
from .scan_formats_text import (
    ENTRY_NAMES,
    RawScan,
    _check_increasing,
    _freq_column,
    _numeric_rows,
    _table,
)

_IMTB = re.compile(r"^(?:(?P<prefix>[yz])[_ ]?)?(?P<entry>dd|dq|qd|qq|pp|pn|np|nn|11|12|21|22)"
                   r"[_ ](?P<part>re|im)$")



def read_imtb(path, frame: str | None = None) -> RawScan:
    """Read an IMTB-style CSV (the ``imtb`` format of :mod:`apsam.scan_formats`). ``frame``
    is required (the file does not say it), unless a ``# frame = ...`` line does."""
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
