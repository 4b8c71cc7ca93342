"""Multi-port response files: the network seen from ``p`` ports, ``(n, 2p, 2p)`` MSD.

Why: a measured network scan (``apsam sweep --scenario NETWORK --network-at A,B``) is the
``Z_net`` of the n-port assessment. Contract: the simulator's multi-port CSV
(``docs/formats.md``, "Multi-port responses": ``# f1_hz``, ``# kind``, ``# frame = msd``,
``# ports = [...]``, ``# components = [...]``, then ``freq_hz, z1_1_re, z1_1_im, ...`` or
``y...``, entry ``R_C`` 1-based row-major, components ``[p1+, p1-, p2+, ...]``), the NPZ
of :func:`write_multiport` (arrays ``freq_hz``, ``matrix``, ``f1_hz``, ``kind``, ``ports``,
``meta``), and a native one-port file (:func:`apsam.formats.native.read_response`, bit for
bit). apsam reads the format itself: it must not import ``emt``.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..formats.native_csv import meta_value
from ..response import FREQ_ATOL_HZ

_PREFIX = {"impedance": "z", "admittance": "y"}


@dataclasses.dataclass(frozen=True)
class MultiPortResponse:
    """``matrix`` ``(n, 2p, 2p)`` (ohm or S, MSD, ``[p1+, p1-, ...]``) at ``freq_hz`` (n,) Hz
    of ``kind``; ``ports`` the port names (None entries when a one-port file names none),
    ``f1_hz`` the fundamental (Hz), ``meta`` the file's other metadata."""

    freq_hz: np.ndarray
    matrix: np.ndarray
    kind: str
    f1_hz: float
    ports: tuple
    meta: dict

    def impedance(self) -> np.ndarray:
        """``Z`` (ohm), ``(n, 2p, 2p)``: the matrix, or the admittance's inverse."""
        if self.kind == "impedance":
            return self.matrix
        try:
            return np.linalg.inv(self.matrix)
        except np.linalg.LinAlgError:
            raise InputError("a multi-port admittance is singular at some frequency: it has "
                             "no impedance there") from None

    def rotations_deg(self) -> list[float] | None:
        """Each port's ``port_frame_rotation_deg`` (the simulator's: the angle of the
        network's frame minus its device scan's, deg), or None when the file has none."""
        rot = self.meta.get("port_frame_rotation_deg")
        if isinstance(rot, list) and len(rot) == len(self.ports):
            return [float(v) for v in rot]
        return None


def columns(kind: str, n: int) -> list[str]:
    """The CSV header of an ``n x n`` response of ``kind``."""
    p = _PREFIX[kind]
    return ["freq_hz"] + [f"{p}{r}_{c}_{part}" for r in range(1, n + 1)
                          for c in range(1, n + 1) for part in ("re", "im")]


def _checked(where: str, freq, mat, kind, f1, ports, meta) -> MultiPortResponse:
    if kind not in _PREFIX:
        raise InputError(f"{where}: kind must be 'impedance' or 'admittance', got {kind!r}")
    if not isinstance(ports, (list, tuple)) or not ports \
            or not all(isinstance(p, str) and p for p in ports) or len(set(ports)) != len(ports):
        raise InputError(f"{where}: ports must be a list of distinct names, got {ports!r}")
    try:
        f1 = float(f1)
    except (TypeError, ValueError):
        raise InputError(f"{where}: f1_hz must be a number, got {f1!r}") from None
    if not (np.isfinite(f1) and f1 > 0):
        raise InputError(f"{where}: f1_hz must be > 0, got {f1!r}")
    n = 2 * len(ports)
    if mat.shape != (freq.size, n, n):
        raise InputError(f"{where}: matrix {mat.shape} does not fit {freq.size} frequencies "
                         f"x {len(ports)} ports")
    if freq.size and not np.all(np.isfinite(freq)):
        raise InputError(f"{where}: a frequency is not finite")
    if freq.size > 1 and not np.all(np.diff(freq) > FREQ_ATOL_HZ):
        raise InputError(f"{where}: freq_hz must be strictly increasing")
    if not np.all(np.isfinite(mat)):
        raise InputError(f"{where}: a matrix entry is not finite")
    return MultiPortResponse(freq, mat, kind, f1, tuple(ports), dict(meta))


def _read_csv(path: Path) -> MultiPortResponse:
    where = str(path)
    meta, rows, header = {}, [], None
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{where}: cannot read ({exc})") from None
    for line in text.splitlines():
        if line.startswith("#"):
            key, _, val = line[1:].partition("=")
            meta[key.strip()] = meta_value(val.strip())
        elif header is None:
            header = [h.strip() for h in line.split(",")]
        elif line.strip():
            rows.append(line.split(","))
    kind, ports = meta.pop("kind", None), meta.pop("ports", None)
    if kind not in _PREFIX or not isinstance(ports, list) or not ports:
        raise InputError(f"{where}: not a multi-port response (needs '# kind' and '# ports')")
    if str(meta.pop("frame", "msd")).lower() != "msd":
        raise InputError(f"{where}: a multi-port response must be in the MSD frame "
                         "('# frame = msd')")
    n = 2 * len(ports)
    if header != columns(kind, n):
        raise InputError(f"{where}: its header does not match {len(ports)} ports of {kind} "
                         f"(expected {', '.join(columns(kind, n)[:3])}, ...)")
    comps = meta.pop("components", None)
    if comps is not None and comps != [f"{p}{s}" for p in ports for s in "+-"]:
        raise InputError(f"{where}: '# components' does not follow '# ports' "
                         "([NAME+, NAME-] per port)")
    try:
        vals = np.array(rows, dtype=float).reshape(len(rows), -1)
    except ValueError:
        raise InputError(f"{where}: a row has a value that is not a number, or too few "
                         "values") from None
    if vals.shape[1] != 1 + 2 * n * n:
        raise InputError(f"{where}: rows need {1 + 2 * n * n} values, got {vals.shape[1]}")
    mat = (vals[:, 1::2] + 1j * vals[:, 2::2]).reshape(-1, n, n)
    meta.setdefault("source_file", where)
    return _checked(where, vals[:, 0], mat, kind, meta.pop("f1_hz", None), ports, meta)


def _read_npz(path: Path) -> MultiPortResponse:
    where = str(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise InputError(f"{where}: not a readable NPZ ({exc})") from None
    missing = [k for k in ("freq_hz", "matrix", "kind", "f1_hz", "ports") if k not in arrays]
    if missing:
        raise InputError(f"{where}: missing array {missing[0]!r}")
    try:
        meta = json.loads(str(arrays["meta"])) if "meta" in arrays else {}
    except ValueError:
        raise InputError(f"{where}: 'meta' is not a JSON string") from None
    meta.setdefault("source_file", where)
    mat = np.asarray(arrays["matrix"])
    if not np.issubdtype(mat.dtype, np.number):
        raise InputError(f"{where}: 'matrix' is not numeric")
    return _checked(where, np.asarray(arrays["freq_hz"], dtype=float).reshape(-1),
                    mat.astype(complex), str(arrays["kind"]), arrays["f1_hz"].item(),
                    [str(p) for p in np.asarray(arrays["ports"]).reshape(-1)], meta)


def _is_multiport(path: Path) -> bool:
    """A ``ports`` array (NPZ) or a ``freq_hz, z1_1_re`` / ``y1_1_re`` header (CSV): the
    native one-port file has ``y11_re`` and no ``ports``."""
    if path.suffix.lower() == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                return "ports" in z.files
        except (OSError, ValueError):
            return False
    if path.suffix.lower() != ".csv":
        return False
    try:
        with path.open() as fh:
            for line in fh:
                if not line.startswith("#"):
                    head = [h.strip().lower() for h in line.split(",")[:2]]
                    return len(head) == 2 and head[1] in ("z1_1_re", "y1_1_re")
    except (OSError, UnicodeDecodeError):
        return False
    return False


def read_multiport(path, *, f1_hz: float | None = None) -> MultiPortResponse:
    """Read a multi-port response file (module docstring); a native one-port file gives
    ``p = 1`` with its matrix bit for bit (its port named by its ``ports`` or
    ``network_device`` metadata, else None). A Z-tool scan (``.txt``,
    :func:`read_ztool_msd`) needs ``f1_hz`` (Hz: Z-tool's files do not record it); the
    others take theirs from the file.

    Raises
    ------
    InputError
        One line naming the file.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.suffix.lower() == ".txt":
        if f1_hz is None:
            raise InputError(f"{path}: a Z-tool scan does not record the fundamental: give "
                             "f1_hz")
        return read_ztool_msd(path, f1_hz)
    if path.suffix.lower() not in (".csv", ".npz", ".mat"):
        raise InputError(f"{path}: unknown extension {path.suffix!r} (use .csv, .npz, .mat "
                         "or Z-tool's .txt)")
    if _is_multiport(path):
        return _read_npz(path) if path.suffix.lower() == ".npz" else _read_csv(path)
    from ..formats.native import read_response

    r = read_response(path)
    meta = dict(r.meta)
    names = meta.get("ports")
    name = names[0] if isinstance(names, list) and len(names) == 1 else \
        meta.get("network_device")
    return MultiPortResponse(r.freq_hz, r.matrix, r.kind, float(r.f1_hz),
                             (name if isinstance(name, str) else None,), meta)


def dq_lag_to_msd(freq_dq_hz, matrix, f1_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """``(fp, Y)``: a ``2p x 2p`` response in dq with q lagging at every port, at the dq
    frequency ``f`` (Hz), in the MSD at ``fp = f + f1``, completed by the mirror relation
    (``Y(2 f1 - fp) = P conj(Y(fp)) P``, ``P`` swapping ``+`` and ``-`` of every port; a
    mirrored sample on a measured frequency dropped), sorted. Per port the 2x2 map of
    :func:`apsam.frames.to_msd` (``R`` flips q, ``Y_msd = A R Y R A^-1``); one port is that
    function's result bit for bit."""
    from ..frames import R_LAG, to_msd
    from ..msd import A_MSD, A_MSD_INV, P_SWAP

    f = np.asarray(freq_dq_hz, dtype=float)
    m = np.asarray(matrix, dtype=complex)
    p = m.shape[-1] // 2
    if p == 1:
        return to_msd(f, m, "dq-lag", f1_hz)
    eye = np.eye(p)
    r, a, ai, sw = (np.kron(eye, x) for x in (R_LAG, A_MSD, A_MSD_INV, P_SWAP))
    y = a @ (r @ m @ r) @ ai
    fp = f + f1_hz
    fm, ym = 2.0 * f1_hz - fp, sw @ np.conj(y) @ sw
    keep = ~(np.abs(fm[:, None] - fp[None, :]) <= FREQ_ATOL_HZ).any(axis=1)
    f_all, y_all = np.concatenate([fp, fm[keep]]), np.concatenate([y, ym[keep]])
    order = np.argsort(f_all, kind="stable")
    return f_all[order], y_all[order]


def read_ztool_msd(path, f1_hz: float) -> MultiPortResponse:
    """A Z-tool scan of AC ports (:func:`apsam.formats.ztool.read_ztool_multiport`: dq, q
    lagging, admittance, current into the subsystem) in the MSD (:func:`dq_lag_to_msd`), its
    ports named by the scan's blocks (``g1-1``, ``MMC1-2``)."""
    from ..formats.ztool import read_ztool_multiport

    f, m, ports, where = read_ztool_multiport(path)
    fp, y = dq_lag_to_msd(f, m, float(f1_hz))
    return _checked(where, fp, y, "admittance", f1_hz, ports,
                    {"source_file": where, "source_format": "ztool", "source_frame": "dq-lag"})


def write_multiport(path, response: MultiPortResponse, *, overwrite: bool = False) -> Path:
    """Write ``response`` as the multi-port CSV or NPZ (by the extension; module docstring).

    Raises
    ------
    InputError
        ``path`` exists and ``overwrite`` is false, or an unknown extension.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise InputError(f"{path}: file exists (use --force to overwrite)")
    r = _checked(str(path), np.asarray(response.freq_hz, dtype=float),
                 np.asarray(response.matrix, dtype=complex), response.kind, response.f1_hz,
                 list(response.ports), response.meta)
    ext = path.suffix.lower()
    if ext == ".npz":
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, freq_hz=r.freq_hz, matrix=r.matrix, f1_hz=np.float64(r.f1_hz),
                 kind=np.str_(r.kind), ports=np.array(r.ports, dtype=str),
                 meta=np.str_(json.dumps(r.meta)))
    elif ext == ".csv":
        head = {"f1_hz": r.f1_hz, "kind": r.kind, "frame": "msd", "ports": list(r.ports),
                "components": [f"{p}{s}" for p in r.ports for s in "+-"], **r.meta}
        lines = [f"# {k} = {v if isinstance(v, str) else json.dumps(v)}"
                 for k, v in head.items()]
        lines.append(",".join(columns(r.kind, r.matrix.shape[-1])))
        flat = np.stack((r.matrix.real, r.matrix.imag), axis=-1).reshape(r.freq_hz.size, -1)
        lines.extend(",".join([repr(float(fk))] + [repr(float(v)) for v in row])
                     for fk, row in zip(r.freq_hz, flat, strict=True))
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text("\n".join(lines) + "\n")
    else:
        raise InputError(f"{path}: unknown extension {path.suffix!r} (use .csv or .npz)")
    os.replace(tmp, path)
    return path


# -- a measured Z_net in the assessment ------------------------------------------------------

#: Two frame rotations of one port (the device scan's and the network scan's, deg) agree when
#: within this: both are the simulator's one number written twice (to ~1e-13 deg).
ROTATION_ATOL_DEG = 1e-6


def in_network_frame(response, name: str):
    """``(response, note)``: a device scan rotated from its own dq frame into the network's
    when its metadata names ``network_frame_rotation_deg`` (``theta``, the network's frame
    minus the device's; ``apsam sweep --scenario NETWORK --device``); else unchanged.

    A dq vector ``x`` of the device's frame is ``x e^{j theta}`` in the network's, so the MSD
    vector turns by ``R = diag(e^{j theta}, e^{-j theta})`` and ``Y -> R Y R^-1``: the
    diagonal stays, ``Y12`` turns by ``e^{2j theta}``, ``Y21`` by ``e^{-2j theta}``
    (``emt.farm.terminal.msd_to_network_frame``, not imported: apsam stands alone). The
    per-entry relative uncertainty is unchanged by a unit-modulus factor.
    """
    theta = response.meta.get("network_frame_rotation_deg")
    if theta is None:
        return response, ""
    try:
        theta = float(theta)
    except (TypeError, ValueError):
        raise InputError(f"device {name!r}: network_frame_rotation_deg must be a number, got "
                         f"{theta!r}") from None
    r2 = np.exp(2j * np.radians(theta))
    m = np.array(response.matrix, dtype=complex)
    m[:, 0, 1] *= r2
    m[:, 1, 0] /= r2
    note = ""
    if abs(theta) > 0:
        note = (f"device {name!r}: rotated by {theta:.4g} deg from its own frame into the "
                "network's")
    return response.replace(matrix=m), note


@dataclasses.dataclass(frozen=True)
class _MeasuredZ:
    freq_hz: np.ndarray
    z: np.ndarray
    source: str


def _measured_impedance(self, freq_hz):
    """The measured ``Z_net`` at ``freq_hz`` (Hz): its samples there, no interpolation."""
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    fg = self.measured.freq_hz
    hi = np.clip(np.searchsorted(fg, f), 0, fg.size - 1)
    lo = np.clip(hi - 1, 0, fg.size - 1)
    idx = np.where(np.abs(fg[lo] - f) < np.abs(fg[hi] - f), lo, hi)
    ok = np.abs(fg[idx] - f) <= FREQ_ATOL_HZ
    if not ok.all():
        raise InputError(f"{self.measured.source}: no sample at {f[~ok][0]:g} Hz (the device "
                         "scans have one)")
    return self.measured.z[idx]


def _measured_class():
    from .description import AssessmentNetwork

    @dataclasses.dataclass(frozen=True)
    class MeasuredNetwork(AssessmentNetwork):
        """A description whose ``Z_net`` samples on the axis (:meth:`impedance`, what D's
        samples and winding use) are a measured scan's, the description's exact network
        still the model route's (closed loop, model closure, shares): a measured network
        has no realisation here. A disagreement of the two shows as a disagreement of the
        winding's and the model's counts (unresolved), not as a verdict."""

        measured: _MeasuredZ | None = None

        impedance = _measured_impedance

        def describe(self) -> str:
            return (super().describe() + f"; Z_net samples measured ({self.measured.source}, "
                    f"{self.measured.freq_hz.size} frequencies)")

    return MeasuredNetwork


MeasuredNetwork = _measured_class()


def measured_network(net, scan: MultiPortResponse, devices: dict):
    """``(network, devices, notes, summary)``: ``net`` with the samples of ``scan`` as its
    ``Z_net`` (:class:`MeasuredNetwork`), the scan's ports matched to ``net``'s by name (a
    one-port file naming none: the one port) and reordered to them; each port's count and
    frame rotation checked against ``net`` and the device scans; device samples at the
    frequencies the scan lists as ``left_out_hz`` (where the simulator's ``Y_net`` is
    singular) dropped.

    Raises
    ------
    InputError
        Another fundamental, other ports, other counts, another frame rotation, or a
        device frequency the scan lacks (one line).
    """
    src = str(scan.meta.get("source_file", "the network scan"))
    names = [p.name for p in net.ports]
    ports, order = _matched_ports(net, scan, src)
    comp = np.array([[2 * i, 2 * i + 1] for i in order]).reshape(-1)
    z = scan.impedance()[:, comp][:, :, comp]
    notes = _check_counts_and_frames(net, scan, devices, src, names, order)
    fg = scan.freq_hz
    out = _on_scan_frequencies(devices, fg, scan.meta.get("left_out_hz"), src, notes)
    base = {fld.name: getattr(net, fld.name) for fld in dataclasses.fields(net)
            if fld.name != "measured"}
    mnet = MeasuredNetwork(**base, measured=_MeasuredZ(fg, z, src))
    f_dev = next(iter(out.values())).freq_hz
    with np.errstate(all="ignore"):
        zt = net.impedance(f_dev)
        zm = mnet.impedance(f_dev)
        rel = np.linalg.norm(zm - zt, ord=2, axis=(1, 2)) / np.linalg.norm(zt, ord=2,
                                                                           axis=(1, 2))
    rel = np.where(np.isfinite(rel), rel, 0.0)
    k = int(np.argmax(rel))
    notes.append(f"Z_net samples from {src}; the model route uses {net.source}'s network, "
                 f"{float(rel[k]):.3g} from the measured at most (||dZ||/||Z||, "
                 f"{f_dev[k]:g} Hz)")
    summary = {"file": src, "ports": ports, "n_freq": int(fg.size),
               "max_rel_difference_to_description": float(rel[k])}
    return mnet, out, notes, summary


def _matched_ports(net, scan: MultiPortResponse, src: str) -> tuple[list, list[int]]:
    """The scan's port names (a one-port file naming none: the network's one port) and, per
    network port, its index in the scan."""
    names = [p.name for p in net.ports]
    if abs(scan.f1_hz - net.f1_hz) > 1e-9:
        raise InputError(f"{src}: f1 = {scan.f1_hz:g} Hz, the network's f_hz = "
                         f"{net.f1_hz:g} Hz")
    ports = list(scan.ports)
    if ports == [None]:
        if len(names) != 1:
            raise InputError(f"{src}: a one-port scan naming no port, the network has "
                             f"{len(names)} ports ({', '.join(names)})")
        ports = names
    if sorted(ports) != sorted(names):
        raise InputError(f"{src}: its ports ({', '.join(ports)}) are not the network's "
                         f"[[port]]s ({', '.join(names)})")
    return ports, [ports.index(n) for n in names]


def _check_counts_and_frames(net, scan, devices: dict, src: str, names, order) -> list[str]:
    """Each port's unit count and frame rotation in the scan against the network's and the
    device scan's (InputError on a mismatch); the notes where a device scan names no frame."""
    counts = scan.meta.get("port_counts")
    if isinstance(counts, list) and len(counts) == len(order):
        for n, k in zip(names, order, strict=True):
            want = net.ports[names.index(n)].count
            if int(counts[k]) != want:
                raise InputError(f"{src}: port {n!r} has count {counts[k]}, the network's "
                                 f"[[port]] {want}")
    notes = []
    rot = scan.rotations_deg()
    for n, k in zip(names, order, strict=True):
        dev_rot = devices[n].meta.get("network_frame_rotation_deg")
        if rot is None:
            continue
        if dev_rot is None:
            if abs(rot[k]) > ROTATION_ATOL_DEG:
                notes.append(f"device {n!r}: its scan names no frame; the network scan's port "
                             f"is {rot[k]:.4g} deg from its device's frame: the scan is taken "
                             "as in the network's frame")
        elif abs(float(dev_rot) - rot[k]) > ROTATION_ATOL_DEG:
            raise InputError(f"{src}: port {n!r} is {rot[k]:.6g} deg from its device's frame, "
                             f"the device scan {float(dev_rot):.6g} deg: not the same operating "
                             "point")
    return notes


def _on_scan_frequencies(devices: dict, fg: np.ndarray, left_out, src: str,
                         notes: list[str]) -> dict:
    """The device scans with their samples at the scan's ``left_out_hz`` dropped (a note
    each); InputError where a device frequency is neither in the scan nor left out."""
    left = np.asarray(left_out or [], dtype=float).reshape(-1)
    out = {}
    for n, dev in devices.items():
        f = dev.freq_hz
        near = np.abs(fg[np.clip(np.searchsorted(fg, f), 0, fg.size - 1)] - f)
        near = np.minimum(near, np.abs(fg[np.clip(np.searchsorted(fg, f) - 1, 0,
                                                  fg.size - 1)] - f))
        have = near <= FREQ_ATOL_HZ
        listed = np.array([left.size > 0 and np.min(np.abs(left - x)) <= FREQ_ATOL_HZ
                           for x in f], dtype=bool)
        bad = ~have & ~listed
        if bad.any():
            raise InputError(f"{src}: no sample at {f[bad][0]:g} Hz (device {n!r}'s scan has "
                             "one)")
        if (~have).any():
            notes.append(f"device {n!r}: dropped its samples at "
                         + ", ".join(f"{x:g}" for x in f[~have])
                         + f" Hz, left out of {src} (its Y_net is singular there)")
            dev = dev.select(have)
        out[n] = dev
    return out
