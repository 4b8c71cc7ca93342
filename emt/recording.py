"""Records of time-domain runs: the size estimate, in-memory and chunked on-disk sinks, and
the reader.

A run records rows ``(t, channel_1, ..., channel_n)`` of float64. Two layouts, both read by
:func:`read_waveforms`:

* ``waveforms.npz`` — one NPZ with ``t``, one array per channel and ``meta`` (a JSON string
  with ``status`` and ``t_stop``); written for runs whose record fits the memory budget;
* ``waveforms/`` — a directory of NPZ parts ``part-000000.npz``, ... (each holds ``t`` and the
  channels of consecutive rows) and ``manifest.json`` (channels, parts with their row counts
  and time spans, ``status``, ``t_stop``, the run's metadata and summary). Used when the
  record exceeds the memory budget: memory stays at one part whatever the run's length.

Why NPZ parts and not one file with appendable datasets (HDF5, Zarr): they need no new
dependency (h5py is not one); every part is a complete file written to a temporary name and
renamed, and the manifest is replaced atomically after each part, so a run killed at any
moment leaves a readable record of every finished part (an HDF5 file being appended to when
its process dies can be left unreadable); a reader loads the parts of a time window only.
The manifest's ``status`` says how the run ended: ``running`` (the process died: the record
ends at ``t_stop``), ``complete``, ``diverged`` or ``interrupted``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from emt.errors import InputError

#: Memory budget of a run's record, bytes: a record up to this size is kept in memory (and
#: written as one NPZ); a larger one streams to disk in parts of about this size.
MEMORY_BUDGET_BYTES = 64 * 2**20

#: Bytes of working memory per recorded row while a part is built: the kernel's rows
#: (1 + 19 states + 22 aux) and the channels derived from them (<= 47, plus complex
#: temporaries), rounded up.
WORK_BYTES_PER_ROW = 1024

MANIFEST = "manifest.json"
FORMAT = "apsam-waveform-parts"
_PART = "part-{:06d}.npz"


@dataclasses.dataclass(frozen=True)
class RecordEstimate:
    """What a run will record, known before it starts.

    Attributes
    ----------
    n_steps : int
        Integration steps.
    decimate : int
        One row kept every ``decimate`` steps.
    rows : int
        Recorded rows (the initial state included).
    channels : tuple of str
        Recorded channels (besides ``t``).
    """

    n_steps: int
    decimate: int
    rows: int
    channels: tuple

    @property
    def bytes(self) -> int:
        """Size of the record on disk (float64 rows plus ``t``), bytes."""
        return self.rows * (len(self.channels) + 1) * 8

    @property
    def work_bytes(self) -> int:
        """Memory needed to hold the whole record while it is built, bytes."""
        return self.rows * WORK_BYTES_PER_ROW

    def describe(self) -> str:
        """One line: steps, rows, channels and size."""
        return (f"{self.n_steps:.3g} steps, {self.rows:.3g} rows (decimate {self.decimate}) "
                f"x {len(self.channels) + 1} columns = {human_bytes(self.bytes)}")


def human_bytes(n: float) -> str:
    """``1.5e9`` -> ``"1.4 GiB"``."""
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"):
        if abs(n) < 1024 or unit == "EiB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024.0
    return f"{n:.3g} EiB"  # pragma: no cover


def free_bytes(path) -> int:
    """Free space of the file system that holds ``path`` (or its nearest existing parent)."""
    p = Path(path).resolve()
    while not p.exists() and p != p.parent:
        p = p.parent
    return shutil.disk_usage(p).free


def check_disk(estimate: RecordEstimate, directory, *, margin_bytes: int = 256 * 2**20):
    """Refuse (InputError) a record that does not fit the free space of ``directory``."""
    free = free_bytes(directory)
    if estimate.bytes + margin_bytes > free:
        raise InputError(f"the run would record {estimate.describe()} but {directory} has "
                         f"{human_bytes(free)} free; record less (--decimate N, --record "
                         "CHANNELS) or shorten --t-end")


def _atomic_json(path: Path, obj) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(obj, allow_nan=True))
    os.replace(tmp, path)


class MemorySink:
    """Keeps every part in memory; :meth:`arrays` joins them."""

    def __init__(self, channels: Sequence[str]):
        self.channels = tuple(channels)
        self._t: list = []
        self._ch: dict = {c: [] for c in self.channels}
        self.rows = 0

    def write(self, t: np.ndarray, chans: Mapping[str, np.ndarray]) -> None:
        self._t.append(t)
        for c in self.channels:
            self._ch[c].append(chans[c])
        self.rows += t.size

    def arrays(self) -> tuple[np.ndarray, dict]:
        """``(t, {channel: values})``, joined (no copy for a single part)."""
        def join(parts):
            if len(parts) == 1:
                return parts[0]
            return np.concatenate(parts) if parts else np.zeros(0)
        return join(self._t), {c: join(v) for c, v in self._ch.items()}

    def close(self, status: str, summary: Mapping | None = None) -> None:
        """Nothing to flush (the caller writes the arrays)."""


class NullSink:
    """Records nothing (a run only for its checks)."""

    channels = ()
    rows = 0

    def write(self, t, chans) -> None:
        self.rows += t.size

    def close(self, status, summary=None) -> None:
        pass


class PartsWriter:
    """Writes a record as NPZ parts plus a manifest (see the module docstring).

    Parameters
    ----------
    directory : path
        The record's directory (created; it must not hold a record unless ``force``).
    channels : sequence of str
        Channel names, in order.
    meta : Mapping
        JSON-ready metadata of the run (scenario, step, events...).
    force : bool
        Replace an existing record in ``directory`` (only its parts and manifest).
    """

    def __init__(self, directory, channels: Sequence[str], meta: Mapping, *,
                 force: bool = False):
        self.dir = Path(directory)
        if self.dir.exists() and not self.dir.is_dir():
            raise InputError(f"{self.dir}: exists and is not a directory")
        if (self.dir / MANIFEST).exists():
            if not force:
                raise InputError(f"{self.dir}: holds a record (use --force to overwrite)")
            remove_parts(self.dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.channels = tuple(channels)
        self.manifest = {"format": FORMAT, "version": 1, "status": "running",
                         "channels": list(self.channels), "rows": 0, "t_start": None,
                         "t_stop": None, "parts": [], "meta": dict(meta), "summary": {}}
        _atomic_json(self.dir / MANIFEST, self.manifest)
        self.rows = 0

    def write(self, t: np.ndarray, chans: Mapping[str, np.ndarray]) -> None:
        """Append one part (atomic: the manifest lists it only once it is complete)."""
        if t.size == 0:
            return
        k = len(self.manifest["parts"])
        name = _PART.format(k)
        tmp = self.dir / (name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, t=t, **{c: chans[c] for c in self.channels})
        os.replace(tmp, self.dir / name)
        self.manifest["parts"].append({"file": name, "rows": int(t.size),
                                       "t_first": float(t[0]), "t_last": float(t[-1])})
        self.rows += int(t.size)
        self.manifest["rows"] = self.rows
        if self.manifest["t_start"] is None:
            self.manifest["t_start"] = float(t[0])
        self.manifest["t_stop"] = float(t[-1])
        _atomic_json(self.dir / MANIFEST, self.manifest)

    def close(self, status: str, summary: Mapping | None = None) -> None:
        """Record how the run ended."""
        self.manifest["status"] = status
        self.manifest["summary"] = dict(summary or {})
        _atomic_json(self.dir / MANIFEST, self.manifest)
        for tmp in self.dir.glob("part-*.npz.tmp"):
            tmp.unlink(missing_ok=True)


def remove_parts(directory) -> None:
    """Delete a parts record (its parts and manifest only; nothing else in the directory)."""
    d = Path(directory)
    for f in list(d.glob("part-*.npz")) + list(d.glob("part-*.npz.tmp")):
        f.unlink(missing_ok=True)
    (d / MANIFEST).unlink(missing_ok=True)
    (d / (MANIFEST + ".tmp")).unlink(missing_ok=True)


# -- reading -----------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Waveforms:
    """A record read back.

    Attributes
    ----------
    t : ndarray (n,)
        Time, s.
    channels : Mapping[str, ndarray]
        The channels read.
    meta : Mapping
        The run's metadata (with ``status`` and ``t_stop``).
    status : str
        ``complete``, ``diverged``, ``interrupted`` or ``running`` (the writer died).
    """

    t: np.ndarray
    channels: Mapping[str, np.ndarray]
    meta: Mapping
    status: str

    @property
    def complete(self) -> bool:
        """True if the run reached its end time (diverged runs end early but completely)."""
        return self.status in ("complete", "diverged")


def _locate(path) -> tuple[str, Path]:
    p = Path(path)
    if p.is_dir() and (p / MANIFEST).is_file():
        return "parts", p
    if p.name == MANIFEST and p.is_file():
        return "parts", p.parent
    if p.is_file() and p.suffix.lower() == ".npz":
        return "npz", p
    if p.is_dir():
        if (p / "waveforms" / MANIFEST).is_file():
            return "parts", p / "waveforms"
        if (p / "waveforms.npz").is_file():
            return "npz", p / "waveforms.npz"
    raise InputError(f"{p}: no waveform record (waveforms.npz or a directory with "
                     f"{MANIFEST})")


def _manifest(directory: Path) -> dict:
    try:
        man = json.loads((directory / MANIFEST).read_text())
    except (OSError, ValueError) as exc:
        raise InputError(f"{directory / MANIFEST}: unreadable ({exc})") from None
    if man.get("format") != FORMAT:
        raise InputError(f"{directory / MANIFEST}: not an {FORMAT} manifest")
    return man


def _pick(available: Sequence[str], channels, where) -> list[str]:
    if channels is None:
        return list(available)
    chosen = [channels] if isinstance(channels, str) else list(channels)
    for c in chosen:
        if c not in available:
            raise InputError(f"{where}: no channel {c!r} (has: {', '.join(available)})")
    return chosen


def iter_waveforms(path, channels=None, *, t_start: float | None = None,
                   t_stop: float | None = None) -> Iterator[tuple[np.ndarray, dict]]:
    """Yield ``(t, {channel: values})`` part by part (one block for an NPZ record).

    Only parts overlapping ``[t_start, t_stop]`` are opened; rows outside it are dropped.
    """
    kind, where = _locate(path)
    lo = -math.inf if t_start is None else float(t_start)
    hi = math.inf if t_stop is None else float(t_stop)

    def window(t, data):
        keep = (t >= lo) & (t <= hi)
        if keep.all():
            return t, data
        return t[keep], {k: v[keep] for k, v in data.items()}

    if kind == "npz":
        with np.load(where, allow_pickle=False) as z:
            names = [n for n in z.files if n not in ("t", "meta")]
            chosen = _pick(names, channels, where)
            yield window(z["t"], {c: z[c] for c in chosen})
        return
    man = _manifest(where)
    chosen = _pick(man["channels"], channels, where)
    for part in man["parts"]:
        if part["t_last"] < lo or part["t_first"] > hi:
            continue
        try:
            with np.load(where / part["file"], allow_pickle=False) as z:
                t = z["t"]
                data = {c: z[c] for c in chosen}
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(f"{where / part['file']}: unreadable part ({exc})") from None
        yield window(t, data)


def read_meta(path) -> dict:
    """The metadata of a record (``status``, ``t_stop``, ``channels``, the run's meta)."""
    kind, where = _locate(path)
    if kind == "npz":
        with np.load(where, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
            names = [n for n in z.files if n not in ("t", "meta")]
            t = z["t"]
        meta.setdefault("status", "complete")
        meta.setdefault("t_start", float(t[0]) if t.size else None)
        meta.setdefault("t_stop", float(t[-1]) if t.size else None)
        meta.setdefault("channels", names)
        meta.setdefault("rows", int(t.size))
        return meta
    man = _manifest(where)
    return {**man["meta"], "status": man["status"], "t_start": man["t_start"],
            "t_stop": man["t_stop"],
            "channels": man["channels"], "rows": man["rows"], "summary": man["summary"],
            "parts": len(man["parts"])}


def read_waveforms(path, channels=None, *, t_start: float | None = None,
                   t_stop: float | None = None) -> Waveforms:
    """Read a run's record (``waveforms.npz``, a parts directory, or the run's ``--out``).

    Parameters
    ----------
    path : path
        The ``--out`` directory of ``apsam simulate``, its ``waveforms.npz`` or its
        ``waveforms/`` directory.
    channels : str or sequence of str, optional
        Channels to load (default all); a long run's full record may not fit in memory, so
        pick channels and a time window.
    t_start, t_stop : float, optional
        Time window, s.

    Returns
    -------
    Waveforms

    Raises
    ------
    InputError
        No record at ``path``, an unreadable part, or an unknown channel.
    """
    meta = read_meta(path)
    ts, blocks = [], []
    for t, data in iter_waveforms(path, channels, t_start=t_start, t_stop=t_stop):
        ts.append(t)
        blocks.append(data)
    names = _pick(meta["channels"], channels, path)
    t = np.concatenate(ts) if ts else np.zeros(0)
    chans = {c: (np.concatenate([b[c] for b in blocks]) if blocks else np.zeros(0))
             for c in names}
    return Waveforms(t=t, channels=chans, meta=meta, status=str(meta["status"]))


def envelope(path, channels, *, n_bins: int = 2000) -> tuple[np.ndarray, dict]:
    """Min/max envelope of channels over ``n_bins`` equal time bins, read part by part.

    Returns ``(t, {channel: values})`` with two points per bin (its minimum then its
    maximum, both at the bin's centre), so that a line plot of it draws the band the signal
    fills — a strided subsample of a 50 Hz current over an hour would alias instead.
    """
    meta = read_meta(path)
    t0 = meta.get("t_start")
    if t0 is None:
        t0 = 0.0
    t1 = meta.get("t_stop")
    if t1 is None or not t1 > t0:
        w = read_waveforms(path, channels)
        return w.t, dict(w.channels)
    edges = np.linspace(t0, t1, n_bins + 1)
    lo = {c: np.full(n_bins, np.inf) for c in channels}
    hi = {c: np.full(n_bins, -np.inf) for c in channels}
    for t, data in iter_waveforms(path, channels):
        if t.size == 0:
            continue
        # t is increasing, so the bins of a part are runs of equal indices: reduce each run
        idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, n_bins - 1)
        starts = np.concatenate([[0], np.flatnonzero(np.diff(idx)) + 1])
        bins = idx[starts]
        for c in channels:
            lo[c][bins] = np.minimum(lo[c][bins], np.minimum.reduceat(data[c], starts))
            hi[c][bins] = np.maximum(hi[c][bins], np.maximum.reduceat(data[c], starts))
    filled = np.isfinite(lo[channels[0]])
    mid = 0.5 * (edges[:-1] + edges[1:])[filled]
    t_out = np.repeat(mid, 2)
    out = {}
    for c in channels:
        pair = np.empty((filled.sum(), 2))
        pair[:, 0] = lo[c][filled]
        pair[:, 1] = hi[c][filled]
        out[c] = pair.ravel()
    return t_out, out
