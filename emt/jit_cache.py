"""Keep numba's on-disk cache of a device kernel in step with every file it compiles from.

Numba checks only the timestamp of the file that defines a cached function, not of the
jitted functions it calls from other files (``emt.stepping``, a device's ``model.py``), so
after an edit of those a stale machine code would be loaded. :func:`drop_stale` compares a
hash of the sources with the one stored beside the cache and removes the cached entries of
those modules when it differs. A device's kernel module calls it once, before its first
jitted function is compiled or loaded.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path


def drop_stale(sources: Sequence[Path], stamp_name: str) -> None:
    """Delete numba cache files of ``sources`` if any of them changed since the last call.

    Parameters
    ----------
    sources : sequence of Path
        The ``.py`` files the kernel is compiled from.
    stamp_name : str
        File name of the hash kept in the first source's ``__pycache__``.
    """
    try:
        digest = hashlib.sha1(b"".join(Path(s).read_bytes() for s in sources)).hexdigest()
        for src in sources:
            cache = Path(src).parent / "__pycache__"
            stamp = cache / stamp_name
            if stamp.is_file() and stamp.read_text() == digest:
                continue
            cache.mkdir(exist_ok=True)
            for other in sources:
                stem = Path(other).stem
                for pattern in (f"{stem}.*.nbi", f"{stem}.*.nbc"):
                    for f in cache.glob(pattern):
                        f.unlink(missing_ok=True)
            stamp.write_text(digest)
    except OSError:  # read-only install: numba then caches elsewhere or not at all
        pass
