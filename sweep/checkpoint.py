"""Checkpoint of a sweep: one self-contained JSON line per finished run.

The file (``OUT + ".partial.jsonl"``) starts with a header line naming the sweep
(``fingerprint``: a hash of everything that determines the runs and their results) and then
holds one line per finished run: its spectra, or its failure after the retry. Each line is
written whole, flushed and fsynced before the sweep goes on, so an interrupt (or a crash)
leaves a valid file: at worst a last line cut short, which :func:`load` ignores. On
``--resume`` the runs found in it are not computed again (failed ones are retried).

The plan is not stored: ``--resume`` re-derives it from the same settings, which costs
milliseconds (the integer planner of :mod:`sweep.injection`: 0.02 s for 8000 points), and
the fingerprint ties every record to the run it belongs to. A resumed sweep therefore
costs its remaining runs plus the command's start-up.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

from .errors import InputError

FORMAT = "apsam-sweep-checkpoint"
VERSION = 1


def partial_path(out) -> Path:
    """The checkpoint beside an output file."""
    out = Path(out)
    return out.with_name(out.name + ".partial.jsonl")


def fingerprint(settings: dict) -> str:
    """SHA-256 of the canonical JSON of ``settings``."""
    text = json.dumps(settings, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def load(path, fp: str) -> dict[int, dict]:
    """Finished runs of a checkpoint, ``index -> record`` (later lines win).

    Raises
    ------
    InputError
        If the file belongs to another sweep (different settings) or is not a checkpoint.
    """
    path = Path(path)
    records: dict[int, dict] = {}
    with path.open(encoding="utf-8") as fh:
        lines = fh.read().split("\n")
    try:
        header = json.loads(lines[0])
    except (ValueError, IndexError):
        raise InputError(f"{path}: not a sweep checkpoint (bad header line)") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise InputError(f"{path}: not a sweep checkpoint")
    if header.get("fingerprint") != fp:
        raise InputError(f"{path}: checkpoint of a different sweep (settings differ); "
                         "use --force to start again")
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
            records[int(rec["index"])] = rec
        except (ValueError, KeyError, TypeError):
            if n == len(lines) or (n == len(lines) - 1 and not lines[-1]):
                continue  # the last line was cut short by an interrupt
            raise InputError(f"{path}: line {n} is not a valid run record") from None
    return records


class Checkpoint:
    """Append-only writer of a checkpoint file (context manager).

    Parameters
    ----------
    path : path-like
    fp : str
        Fingerprint of the sweep.
    settings : dict
        Written into the header for a human reader.
    resume : bool
        Append to an existing file of the same sweep instead of starting a new one.
    """

    def __init__(self, path, fp: str, settings: dict, *, resume: bool):
        self.path = Path(path)
        exists = self.path.exists() and self.path.stat().st_size > 0
        if resume and exists:
            self._fh = self.path.open("a", encoding="utf-8")
            self._ensure_newline()
        else:
            self._fh = self.path.open("w", encoding="utf-8")
            self._write({"format": FORMAT, "version": VERSION, "fingerprint": fp,
                         "settings": settings})

    def _ensure_newline(self):
        # a line cut short by an interrupt must not glue onto the next record
        with self.path.open("rb") as fh:
            fh.seek(0, os.SEEK_END)
            if fh.tell():
                fh.seek(-1, os.SEEK_END)
                if fh.read(1) != b"\n":
                    self._fh.write("\n")

    def _write(self, obj: dict):
        self._fh.write(json.dumps(obj, separators=(",", ":")) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def append(self, record: dict) -> None:
        """Write one finished run (flushed and fsynced)."""
        self._write(record)

    def close(self):
        self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
