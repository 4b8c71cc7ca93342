"""On-disk cache of solved operating points, so a warm command does not solve (nor import
``scipy.optimize`` for) the equilibrium it solved before.

Every ``apsam sweep`` (and every worker of a study) starts by solving the same equilibrium:
a few milliseconds of Newton iterations, but behind an import of ``scipy.optimize`` and a
first call of the jitted right-hand side, about 0.15-0.25 CPU s of a 1 s command on the
project's 2-core machine. The result is kept here as exact float64 (hex) in one small JSON
file per equilibrium, so a hit returns the very numbers the solver gave.

The key is a hash of everything the solution depends on: the parameters (``repr`` of the
frozen dataclasses, floats exact), the sources the solve runs through (this package's
``equilibrium``, ``model``, ``packing``, ``params``), the Python version, where and when
numpy, scipy, numba and llvmlite were installed, and the machine's architecture and CPU
flags (the jitted right-hand side is compiled for the host). A failed solve is never cached.

Files live in ``__pycache__/operating_points`` beside this module (ignored by git), or in
``$EMT_OP_CACHE_DIR``; ``EMT_OP_CACHE=off`` disables the cache. An unwritable directory
only means no caching. At most :data:`MAX_FILES` files are kept (least recently used removed
first: a hit refreshes its file's time), so a parameter scan does not evict the scenarios
every command uses.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib.util
import json
import os
import platform
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

_HERE = Path(__file__).resolve().parent
#: Sources an operating point is computed from.
SOURCES = ("equilibrium.py", "model.py", "packing.py", "params.py")
#: Most cached operating points kept on disk (about 3 kB each); past it the least recently
#: used quarter is removed.
MAX_FILES = 1024
FORMAT = 1

_ENV_KEY: str | None = None


def enabled() -> bool:
    """False when ``EMT_OP_CACHE`` is ``off``, ``0``, ``no`` or ``false``."""
    return os.environ.get("EMT_OP_CACHE", "on").strip().lower() not in ("off", "0", "no",
                                                                         "false")


def cache_dir() -> Path:
    """Directory of the cache files (``$EMT_OP_CACHE_DIR`` or ``__pycache__`` here)."""
    env = os.environ.get("EMT_OP_CACHE_DIR")
    return Path(env) if env else _HERE / "__pycache__" / "operating_points"


def _cpu_flags() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith(("flags", "Features")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor()


def _installed(package: str) -> str:
    """Where ``package`` is installed and when (path, mtime and size of its ``__init__``):
    cheaper than its version from the metadata and changed by any reinstall."""
    try:
        spec = importlib.util.find_spec(package)
        st = os.stat(spec.origin)
        return f"{spec.origin}:{st.st_mtime_ns}:{st.st_size}"
    except (ImportError, AttributeError, TypeError, ValueError, OSError):
        return f"{package}:-"


def _environment_key() -> str:
    """Hash of the sources and the numerical environment (computed once per process)."""
    global _ENV_KEY
    if _ENV_KEY is None:
        h = hashlib.sha1()
        for name in SOURCES:
            h.update((_HERE / name).read_bytes())
        env = [sys.version, platform.machine(), _cpu_flags(), np.__version__,
               *(_installed(d) for d in ("numpy", "scipy", "numba", "llvmlite")), str(FORMAT)]
        h.update("\n".join(env).encode())
        _ENV_KEY = h.hexdigest()
    return _ENV_KEY


def key(params) -> str:
    """Cache key of the operating point of ``params`` (hex digest)."""
    h = hashlib.sha1(_environment_key().encode())
    h.update(repr(params).encode())
    return h.hexdigest()


def _encode(value):
    """JSON form of a field, exact and keeping its type (numpy scalars stay numpy)."""
    if isinstance(value, np.generic):
        return {"numpy": value.dtype.name, "value": _encode(value.item())}
    if isinstance(value, np.ndarray) and value.dtype == np.float64:
        return {"float64": [float(v).hex() for v in value.ravel()], "shape": list(value.shape)}
    if isinstance(value, complex):
        return {"complex": [value.real.hex(), value.imag.hex()]}
    if isinstance(value, float):
        return {"float": value.hex()}
    raise TypeError(f"cannot cache a {type(value).__name__}")


def _decode(obj):
    if "numpy" in obj:
        return np.dtype(obj["numpy"]).type(_decode(obj["value"]))
    if "float64" in obj:
        return np.array([float.fromhex(v) for v in obj["float64"]],
                        dtype=float).reshape(obj["shape"])
    if "complex" in obj:
        return complex(float.fromhex(obj["complex"][0]), float.fromhex(obj["complex"][1]))
    return float.fromhex(obj["float"])


def load(cls, params):
    """The cached operating point of ``params`` as a ``cls`` instance, or None."""
    path = cache_dir() / f"{key(params)}.json"
    try:
        data = json.loads(path.read_text())
        if data.get("format") != FORMAT:
            return None
        fields = data["fields"]
        op = cls(**{f.name: _decode(fields[f.name]) for f in dataclasses.fields(cls)})
    except (OSError, ValueError, KeyError, TypeError):
        return None
    try:
        os.utime(path)  # recently used: kept longest
    except OSError:
        pass
    return op


def store(params, op) -> None:
    """Keep ``op`` (a dataclass of arrays, complex and float fields) for ``params``."""
    try:
        folder = cache_dir()
        folder.mkdir(parents=True, exist_ok=True)
        text = json.dumps({"format": FORMAT, "fields": {
            f.name: _encode(getattr(op, f.name)) for f in dataclasses.fields(op)}})
        path = folder / f"{key(params)}.json"
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)  # atomic: a concurrent reader sees the old file or the new
        _prune(folder)
    except (OSError, TypeError):  # read-only install or an unexpected field: no caching
        pass


def _prune(folder: Path) -> None:
    """Past :data:`MAX_FILES` files, remove the least recently used down to 3/4 of it."""
    names = [n for n in os.listdir(folder) if n.endswith(".json")]
    if len(names) <= MAX_FILES:
        return
    aged = []
    for n in names:
        try:
            aged.append((os.stat(folder / n).st_mtime_ns, n))
        except OSError:  # removed meanwhile by another process
            pass
    aged.sort()
    for _, n in aged[:len(aged) - MAX_FILES * 3 // 4]:
        (folder / n).unlink(missing_ok=True)


def cached(cls, params, solve: Callable):
    """``solve(params)``, or its cached result (see the module docstring)."""
    if not enabled():
        return solve(params)
    op = load(cls, params)
    if op is None:
        op = solve(params)
        store(params, op)
    return op
