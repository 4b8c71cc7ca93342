"""The ``columns`` scan format: any CSV by a column map (:mod:`apsam.scan_formats`)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from . import frames
from .errors import InputError
from .scan_formats_text import (
    _POSITION,
    ENTRY_NAMES,
    RawScan,
    _check_increasing,
    _numeric_rows,
    _table,
)
from .scan_formats_values import polar_to_complex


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
    """Read any CSV by the column map ``spec`` (the ``columns`` format of
    :mod:`apsam.scan_formats`)."""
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
