"""The seed's published values, read at run time from ``seed_tables.json``.

The file lives outside the repository (``../shared/reference/seed_tables.json`` from the
repository root, or from the working directory) and is never copied into it. Used by
:mod:`apsam.app.reproduce` and :mod:`apsam.app.lessons`.
"""

from __future__ import annotations

import json
from pathlib import Path

from apsam.errors import InputError

#: Default location of the seed's transcribed tables, relative to the repository root (and
#: tried relative to the working directory).
SEED_TABLES_REL = Path("..") / "shared" / "reference" / "seed_tables.json"

#: The repository root (this file is ``apsam/app/seed_tables.py``).
REPO_ROOT = Path(__file__).resolve().parents[2]


def find_seed_tables(path=None) -> Path | None:
    """The seed tables' path: ``path`` if given (InputError if missing), else the default
    location relative to the repository root or the working directory, else None."""
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise InputError(f"--seed-tables {path}: no such file")
        return p
    for base in (REPO_ROOT, Path.cwd()):
        p = base / SEED_TABLES_REL
        if p.is_file():
            return p
    return None


def load_seed_tables(path=None) -> tuple[dict | None, str | None]:
    """``(tables, path)`` of the seed's published values, or ``(None, None)`` if absent."""
    p = find_seed_tables(path)
    if p is None:
        return None, None
    try:
        return json.loads(p.read_text()), str(p)
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: cannot read the seed tables ({exc})") from None


def seed_table(tables: dict | None, key: str) -> dict | None:
    """A table of the seed (None if the tables are unavailable)."""
    return None if tables is None else tables.get(key)


def seed_rows(tables, key: str) -> dict:
    """Rows of a seed table keyed by their first column (as a string)."""
    t = seed_table(tables, key)
    if t is None:
        return {}
    return {str(r[0]): dict(zip(t["columns"], r, strict=True)) for r in t["rows"]}


__all__ = ["REPO_ROOT", "SEED_TABLES_REL", "find_seed_tables", "load_seed_tables",
           "seed_rows", "seed_table"]
