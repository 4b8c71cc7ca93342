"""The ``ztool`` scan format: Z-tool's tab-separated text (:mod:`apsam.formats.detect`).

Z-tool (PSCAD scans) writes one file per scan: a header ``f`` and one name per scanned
signal, ``<block>_d``, ``<block>_q`` for an AC port (``<block>_dc`` for a DC one), then per
dq frequency a row of ``1 + n**2`` complex literals, the frequency and the n x n admittance
row-major; q lags d. A one-port AC scan (``f PCC-1_d PCC-1_q``) is what :func:`read_ztool`
reads. Its frame conversions ``<name>_dq_leading.txt`` (header ``f dd dq qd qq``) read as dq
with q leading; the others (``f alpha beta``, ``f pp pn np nn`` of its MSD and pn
conversions, whose frequency column differs between them, ``f theta2P ...``) and scans of
several ports are refused, each with a line that says what the file is. A scan of several AC
ports (a network's, e.g. Z-tool's 4x4 two-port line admittance) is read by
:func:`read_ztool_multiport` for :mod:`apsam.network.files` (``apsam assess-network
--network-scan``). A 3x3 AC/DC scan (one AC port and one DC signal, ``f 1DC-1_dc MMC1-1_d
MMC1-1_q``: a converter seen from both its sides) is read as its AC port's 2x2 with the DC
side terminated as the user says (``dc_terminal``, :func:`terminated_ac`): without that it
is refused, in one line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from .text import RawScan, _check_increasing, _source_lines
from .values import parse_complex

#: Headers of Z-tool's frame conversions that apsam does not read, and why.
_CONVERSIONS = {
    ("alpha", "beta"): "Z-tool's alpha-beta conversion of a dq scan (_ab_from_dq.txt)",
    ("pp", "pn", "np", "nn"): "Z-tool's MSD or pn conversion of a scan (_MSD_from_dq.txt, "
                              "_pn_from_ab.txt: the same header, different frequency columns)",
    ("theta2p", "v2p", "theta2q", "v2q"): "Z-tool's power-flow Jacobian (_Jac_from_dq.txt), "
                                          "not an admittance",
}


def _looks_complex(cell: str) -> bool:
    return "j" in cell.lower() and any(ch.isdigit() for ch in cell)


def _ports(signals: list[str]) -> list[tuple[str, list[str]]] | None:
    """``[(port, [axes])]`` from ``<port>_d``/``_q``/``_dc`` names (also ``dc-d`` style
    3x3 names as one AC/DC port), in order; None when the names are not Z-tool's."""
    ports: list[tuple[str, list[str]]] = []
    for s in signals:
        port, sep, axis = s.rpartition("_")
        if not sep or axis.lower() not in ("d", "q", "dc"):
            return None
        if ports and ports[-1][0] == port:
            ports[-1][1].append(axis.lower())
        else:
            ports.append((port, [axis.lower()]))
    return ports


def _is_dcdq_entries(key: tuple[str, ...]) -> bool:
    """Z-tool's 3x3 AC/DC conversion headers: ``dc-dc, dc-d, ..., q-q`` (q leading) or
    ``dc,dc, dc,p, ..., n,n`` (MSD)."""
    axes = [("dc", "d", "q"), ("dc", "p", "n")]
    return any(key == tuple(f"{a}{sep}{b}" for a in ax for b in ax)
               for ax in axes for sep in ("-", ","))


def _refuse_multiport(where: str, signals: list[str]) -> None:
    """One line: the file is an n x n admittance of several ports (or of a DC port)."""
    n = len(signals)
    ports = _ports(signals)
    if ports is None:
        # Z-tool's 3x3 AC/DC conversions name the 9 entries ("dc-dc", "dc-d", ...; "dc,dc",
        # "dc,p", ...), not the signals
        what = (f"a 3\u00d73 AC/DC admittance (Z-tool's dc-dq conversion, entries "
                f"{', '.join(signals[:3])}, ...)")
    else:
        desc = "; ".join(f"{p}: {','.join(a)}" for p, a in ports)
        dc = any("dc" in a for _, a in ports)
        article = "an" if str(n).startswith("8") or n in (11, 18) else "a"
        what = (f"{article} {n}\u00d7{n} ({len(ports)}-port{', with DC' if dc else ''}) "
                f"admittance ({desc})")
    raise InputError(f"{where}: {what}: apsam assess takes one AC port (a 2\u00d72 dq scan, "
                     "header 'f <block>_d <block>_q'); one port's 2\u00d72 block is its admittance "
                     "with the other ports short-circuited, not what the network sees, so apsam "
                     "picks none: scan that port on its own (an AC multi-port scan of a network "
                     "is read by apsam assess-network --network-scan)")


#: The DC terminations :func:`terminated_ac` knows besides a resistance.
DC_TERMINALS = ("fixed", "open")


def parse_dc_terminal(text: str | None, where: str = "--dc-terminal"):
    """``"fixed"``, ``"open"`` or a resistance (ohm, a finite number >= 0); InputError else."""
    if text is None or text in DC_TERMINALS:
        return text
    try:
        r = float(text)
    except ValueError:
        r = float("nan")
    if not (np.isfinite(r) and r >= 0):
        raise InputError(f"{where}: {text!r} is not fixed, open or a resistance in ohm (>= 0)")
    return r


def terminated_ac(y3: np.ndarray, ac: tuple[int, int], dc: int, dc_terminal) -> np.ndarray:
    """The AC port's 2x2 admittance of a 3x3 AC/DC admittance with its DC side terminated.

    ``y3`` (n, 3, 3): currents into the converter at ``[.., ac d, ac q, dc, ..]`` (indices
    ``ac``, ``dc``) for the voltages there. The DC side connected to a DC network of
    impedance ``Z`` (current into it ``-i_dc``, so ``v_dc = -Z i_dc``):
    ``Y_ac = Y_aa - Y_ad Z (1 + Y_dd Z)^-1 Y_da``; ``"fixed"`` is ``Z = 0`` (an ideal DC voltage:
    ``Y_aa``), ``"open"`` ``Z -> inf`` (``Y_aa - Y_ad Y_dd^-1 Y_da``), a number a resistance
    in ohm, the same at every frequency.
    """
    a = list(ac)
    y_aa = y3[:, a][:, :, a]
    if dc_terminal == "fixed":
        return y_aa.copy()
    y_ad = y3[:, a, dc]
    y_da = y3[:, dc, a]
    y_dd = y3[:, dc, dc]
    with np.errstate(divide="ignore", invalid="ignore"):
        gain = 1.0 / y_dd if dc_terminal == "open" else \
            float(dc_terminal) / (1.0 + y_dd * float(dc_terminal))
    return y_aa - gain[:, None, None] * y_ad[:, :, None] * y_da[:, None, :]


def _acdc_layout(signals: list[str]):
    """``(ac block, dc block, (i_d, i_q), i_dc)`` when the signals are one AC port and one
    DC signal (Z-tool's 3x3 AC/DC scan), else None."""
    ports = _ports(signals)
    if ports is None or len(signals) != 3:
        return None
    ac = [(p, axes) for p, axes in ports if axes == ["d", "q"]]
    dc = [(p, axes) for p, axes in ports if axes == ["dc"]]
    if len(ac) != 1 or len(dc) != 1:
        return None
    low = [x.lower() for x in signals]
    d = low.index(f"{ac[0][0].lower()}_d")
    return ac[0][0], dc[0][0], (d, d + 1), low.index(f"{dc[0][0].lower()}_dc")


def read_ztool(path, sheet: str | None = None, *, dc_terminal=None) -> RawScan:
    """Read a Z-tool scan (the ``ztool`` format of :mod:`apsam.formats.detect`): a one-port AC
    scan (dq-lag frame) or Z-tool's q-leading conversion (dq frame); admittance, current into
    the subsystem. A 3x3 AC/DC scan with ``dc_terminal`` (``"fixed"``, ``"open"`` or ohm) is
    its AC port with the DC side so terminated (:func:`terminated_ac`). Multi-port scans and
    Z-tool's other conversions are refused (module docstring)."""
    where, _comments, lines = _source_lines(Path(path), sheet)
    if len(lines) < 2:
        raise InputError(f"{where}: {'no data rows' if lines else 'no header line'}")
    (hline, names), rows = lines[0], lines[1:]
    if not names or names[0].lower() != "f":
        raise InputError(f"{where}, row {hline}: a Z-tool header starts with 'f' "
                         f"(got {names[0] if names else ''!r})")
    signals = names[1:]
    key = tuple(s.lower() for s in signals)
    if key in _CONVERSIONS:
        raise InputError(f"{where}: {_CONVERSIONS[key]}: read the scan it was made from "
                         "(the file whose header is 'f <block>_d <block>_q')")
    dc_terminal = parse_dc_terminal(dc_terminal)
    acdc = _acdc_layout(signals)
    if key == ("dd", "dq", "qd", "qq"):
        frame, block = "dq", None
    elif acdc is not None:
        if dc_terminal is None:
            raise InputError(f"{where}: a 3\u00d73 AC/DC admittance (AC port {acdc[0]}, DC "
                             f"{acdc[1]}): give --dc-terminal fixed|open|OHM, what its DC side "
                             "is connected to (its AC port's 2\u00d72 depends on it)")
        frame, block = "dq-lag", acdc[0]
    else:
        ports = _ports(signals)
        if ports is None and not _is_dcdq_entries(key):
            raise InputError(f"{where}, row {hline}: a Z-tool header names its signals "
                             f"<block>_d, <block>_q (got {', '.join(signals)!r})")
        if ports is None or len(ports) != 1 or ports[0][1] != ["d", "q"]:
            _refuse_multiport(where, signals)
        frame, block = "dq-lag", ports[0][0]
    if dc_terminal is not None and acdc is None:
        raise InputError(f"{where}: --dc-terminal is for a Z-tool 3\u00d73 AC/DC scan; this "
                         "one has no DC signal")
    values = _complex_rows(rows, where, ["f", *signals] if acdc else None)
    f = values[:, 0]
    bad = np.flatnonzero(f.imag != 0)
    lines_no = [n for n, _ in rows]
    if bad.size:
        raise InputError(f"{where}, row {lines_no[bad[0]]}, column f: the frequency "
                         f"{rows[bad[0]][1][0]} has an imaginary part")
    freq = f.real.copy()
    _check_increasing(freq, lines_no, where, "f")
    meta = {"scan_block": block} if block else {"ztool_conversion": "dq_leading"}
    if acdc is not None:
        y = terminated_ac(values[:, 1:].reshape(-1, 3, 3), acdc[2], acdc[3], dc_terminal)
        meta.update(dc_block=acdc[1], dc_terminal=dc_terminal if isinstance(dc_terminal, str)
                    else f"{dc_terminal:g} ohm")
    else:
        y = values[:, 1:].reshape(-1, 2, 2)
    return RawScan(freq, y, where, frame=frame, kind="admittance", meta=meta)


def _complex_rows(rows, where: str, signals: list[str] | None = None) -> np.ndarray:
    """The rows' complex cells, each finite; one line per problem: five (f, dd, dq, qd, qq)
    for a one-port scan, ``1 + 9`` for a 3x3 one (``signals``: the header's names)."""
    if signals is None:
        cols = ["f", "dd", "dq", "qd", "qq"]
        what = "a one-port scan has 5 (f, dd, dq, qd, qq)"
    else:
        cols = ["f"] + [f"{a},{b}" for a in signals[1:] for b in signals[1:]]
        what = "a 3\u00d73 AC/DC scan has 10 (f and the 9 entries, row-major)"
    values = np.empty((len(rows), len(cols)), dtype=complex)
    for r, (lineno, cells) in enumerate(rows):
        if len(cells) != len(cols):
            raise InputError(f"{where}, row {lineno}: {len(cells)} cells, a Z-tool row of "
                             f"{what}")
        for c, cell in enumerate(cells):
            values[r, c] = _cell_value(cell, f"{where}, row {lineno}, column {cols[c]}")
    return values


def read_ztool_multiport(path) -> tuple[np.ndarray, np.ndarray, list[str], str]:
    """``(freq_dq_hz, matrix, ports, where)`` of a Z-tool scan of ``p >= 1`` AC ports: the
    header ``f <blockA>_d <blockA>_q <blockB>_d <blockB>_q ...``, rows of ``1 + (2p)^2``
    complex literals, the ``2p x 2p`` admittance row-major (current into the subsystem), dq
    with q lagging at every port, at the dq frequency ``f`` (Hz). The multi-port path of
    :func:`apsam.network.files.read_multiport` (the 2x2 scans of :func:`read_ztool` are a
    device's; these, e.g. Z-tool's 4x4 two-port line admittances, a network's). A DC
    terminal is refused here (the MSD of a DC port is not defined): a 3x3 AC/DC scan is a
    device's, read by :func:`read_ztool` with its ``dc_terminal``.

    Raises
    ------
    InputError
        Not this layout (one line naming the file, row and column).
    """
    where, _comments, lines = _source_lines(Path(path), None)
    if len(lines) < 2:
        raise InputError(f"{where}: {'no data rows' if lines else 'no header line'}")
    (hline, names), rows = lines[0], lines[1:]
    if not names or names[0].lower() != "f":
        raise InputError(f"{where}, row {hline}: a Z-tool header starts with 'f'")
    ports = _ports(names[1:])
    if ports is None or any(axes != ["d", "q"] for _, axes in ports):
        kind = "with a DC terminal" if ports is not None else "not <block>_d, <block>_q"
        hint = ("; a 3\u00d73 AC/DC scan is a device: apsam convert it with --dc-terminal"
                if _acdc_layout(names[1:]) is not None else "")
        raise InputError(f"{where}, row {hline}: a Z-tool multi-port scan names <block>_d, "
                         f"<block>_q per AC port (this one is {kind}: "
                         f"{', '.join(names[1:5])}{', ...' if len(names) > 5 else ''}){hint}")
    n = 2 * len(ports)
    values = np.empty((len(rows), 1 + n * n), dtype=complex)
    for r, (lineno, cells) in enumerate(rows):
        if len(cells) != 1 + n * n:
            raise InputError(f"{where}, row {lineno}: {len(cells)} cells, a Z-tool row of "
                             f"{len(ports)} AC ports has {1 + n * n}")
        for c, cell in enumerate(cells):
            values[r, c] = _cell_value(cell, f"{where}, row {lineno}, cell {c + 1}")
    f = values[:, 0]
    bad = np.flatnonzero(f.imag != 0)
    if bad.size:
        raise InputError(f"{where}, row {rows[bad[0]][0]}, column f: the frequency has an "
                         "imaginary part")
    freq = f.real.copy()
    _check_increasing(freq, [ln for ln, _ in rows], where, "f")
    return freq, values[:, 1:].reshape(-1, n, n), [p for p, _ in ports], where


def _cell_value(cell: str, at: str) -> complex:
    """A Z-tool cell as a finite complex number; ``at`` names the file, row and column for
    the one-line error."""
    try:
        v = parse_complex(cell)
    except ValueError:
        raise InputError(f"{at}: {cell!r} is not a complex number") from None
    if not (np.isfinite(v.real) and np.isfinite(v.imag)):
        raise InputError(f"{at}: value is {cell}")
    return v
