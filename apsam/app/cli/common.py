"""Command-line options shared by several ``apsam`` subcommands.

One builder per option family, so that ``--scenario``, ``--set``, ``--workers``,
``--executor`` and ``--scheduler`` are spelled, documented and checked the same way by
``simulate``, ``linearize``, ``sweep``, ``study``, ``validate`` and ``reproduce``. The help
texts that differ between subcommands (they describe what the option does there) are
arguments; the option names are the contract and live only here.
"""

from __future__ import annotations

import importlib.util
import math
from functools import cache
from pathlib import Path

import numpy as np

from apsam.errors import InputError

__all__ = ["add_executor", "add_scenario", "add_workers", "check_executor", "check_workers"]

@cache
def builtin_scenario_names() -> tuple[str, ...]:
    """The built-in scenarios: the TOML files of ``emt/scenarios/``, the directory
    :func:`emt.scenario.builtin_scenarios` reads, listed without importing :mod:`emt` (the
    help of a command that may never load a scenario should not cost numpy's import)."""
    spec = importlib.util.find_spec("emt")
    if spec is None or not spec.submodule_search_locations:
        return ()
    folder = Path(next(iter(spec.submodule_search_locations))) / "scenarios"
    return tuple(sorted(f.stem for f in folder.glob("*.toml")))


def scenario_list() -> str:
    """The built-in scenarios as help text: ``"built-in a, b or c"``."""
    names = builtin_scenario_names()
    if not names:
        return "no built-in scenario (emt not installed)"
    return "built-in " + (names[0] if len(names) == 1
                          else f"{', '.join(names[:-1])} or {names[-1]}")


def scenario_help() -> str:
    """Help of ``--scenario`` (the same for every subcommand)."""
    return f"{scenario_list()}, or a TOML file of the same structure"


def add_scenario(parser, *, set_help: str, set_dest: str = "sets",
                 set_metavar: str = "K=V") -> None:
    """Add ``--scenario NAME|FILE`` (required) and the repeatable ``--set K=V``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    set_help : str
        Help text of ``--set`` (what the override applies to in this subcommand).
    set_dest, set_metavar : str
        Attribute holding the list of overrides, and the placeholder shown in the help.
    """
    parser.add_argument("--scenario", required=True, metavar="NAME|FILE", help=scenario_help())
    parser.add_argument("--set", dest=set_dest, action="append", default=[],
                        metavar=set_metavar, help=set_help)


def add_workers(parser, *, workers_help: str) -> None:
    """Add ``--workers N`` (local processes; ``None`` means all cores)."""
    parser.add_argument("--workers", type=int, default=None, metavar="N", help=workers_help)


def add_executor(parser, *, executor_help: str | None = None,
                 scheduler_metavar: str = "ADDRESS",
                 scheduler_help: str = "Dask scheduler address") -> None:
    """Add ``--executor local|dask`` (default local) and ``--scheduler ADDRESS``."""
    parser.add_argument("--executor", choices=("local", "dask"), default="local",
                        help=executor_help or "where the runs execute: local processes "
                        "(--workers) or a Dask cluster (--scheduler)")
    parser.add_argument("--scheduler", default=None, metavar=scheduler_metavar,
                        help=f"{scheduler_help}, tcp://HOST:PORT (with --executor dask; "
                        "no default)")


#: Metavar and help of ``--dip``, the one spelling of a source-voltage dip (``simulate``,
#: ``validate``).
DIP_METAVAR = "DEPTH@T0:T1"
DIP_HELP = ("source-voltage dip: the infinite bus's voltage times 1 - DEPTH from T0 to T1 s, "
            "e.g. 0.2@0.2:0.5")


def parse_dip(text: str, option: str = "--dip", metavar: str = DIP_METAVAR):
    """``"DEPTH@T0:T1"`` -> :class:`emt.events.VoltageDip`; InputError naming ``option``
    and what is wrong, in the names of ``metavar`` (the deprecated ``--disturb`` spells
    it ``MAG@T1:T2``)."""
    from emt.events import VoltageDip

    depth, sep, window = str(text).partition("@")
    t0, sep2, t1 = window.partition(":")
    if not (sep and sep2):
        raise InputError(f"{option} {text!r} must look like {metavar}, e.g. 0.2@0.2:0.5")
    names = "{}, {} and {}".format(*metavar.replace("@", ":").split(":"))
    try:
        values = float(depth), float(t0), float(t1)
    except ValueError:
        raise InputError(f"{option} {text!r}: {names} must be numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"{option} {text!r}: {names} must be finite")
    try:
        return VoltageDip(*values)
    except Exception as exc:  # emt's InputError: say which option it came from
        raise InputError(f"{option} {text!r}: {exc}") from None


def check_events_before_end(given, t_end: float) -> None:
    """InputError when a parameter step or the start of a dip is at or after the end of
    the run: it would change nothing, silently.

    Parameters
    ----------
    given : iterable of (str, str, event)
        The option (``--event``, ``--dip``), its text as given, and the parsed event (a
        ``ParameterStep`` with ``t`` or a ``VoltageDip`` with ``t_start``, s).
    t_end : float
        End of the run, s.
    """
    for option, text, event in given:
        t = getattr(event, "t", getattr(event, "t_start", None))
        if t is not None and t >= t_end:
            raise InputError(f"{option} {text}: at t = {t:g} s, not before the end of the run "
                             f"(--t-end {t_end:g} s), so it would change nothing")


def check_workers(args) -> None:
    """Raise :class:`InputError` unless ``args.workers`` is ``None`` or >= 1."""
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers must be >= 1, got {args.workers}")


def check_executor(args) -> None:
    """:func:`check_workers`, and ``--executor dask`` if and only if ``--scheduler``."""
    check_workers(args)
    if args.executor == "dask" and not args.scheduler:
        raise InputError("--executor dask needs --scheduler ADDRESS")
    if args.scheduler and args.executor != "dask":
        raise InputError("--scheduler needs --executor dask")


def jsonable(value):
    """``value`` with numpy scalars made plain and non-finite floats made None, so that
    ``json.dumps(..., allow_nan=False)`` gives strict JSON (the ``--json`` outputs)."""
    if isinstance(value, dict):
        return {k: jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def parse_range(text: str, option: str, example: str, *, dotted: bool = False
                ) -> tuple[str, float, float]:
    """``NAME=LO:HI`` -> ``(name, lo, hi)`` with finite ``lo < hi``; ``dotted`` asks for a
    ``group.field`` name. InputError naming ``option``, the text and what is wrong."""
    name, sep, rng = str(text).partition("=")
    name = name.strip()
    lo_s, sep2, hi_s = rng.partition(":")
    form = "group.field=LO:HI" if dotted else "NAME=LO:HI"
    if not (sep and sep2 and name and ("." in name or not dotted)):
        raise InputError(f"{option} {text!r} must look like {form}, e.g. {example}")
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise InputError(f"{option} {text!r}: LO and HI must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"{option} {text!r}: LO and HI must be finite")
    if not lo < hi:
        raise InputError(f"{option} {text!r}: the range must have LO < HI")
    return name, lo, hi


# -- first use of a device's kernels ------------------------------------------------------
#: The numba kernels a command compiles on first use, by device kind: (module, {role:
#: (function, CPU s)}, label). Role ``"grid"`` is a run on the scenario's grid (``simulate``,
#: ``validate``), ``"device"`` the sweep rig's run against an ideal source. The CPU seconds
#: are what the first compilation took on the project's 2-core machine (AMD EPYC, shared;
#: a fresh NUMBA_CACHE_DIR, `/usr/bin/time apsam simulate --scenario S --t-end 0.01`, then
#: `apsam sweep --scenario S --freqs 5`, less the 1.4 s a cached run takes): DFIG 25 and
#: 17 s, two-level VSC 24 and 18 s, toy 2 s; the wall time was 2 to 6 times more under load.
KERNELS = {
    "dfig": ("emt.devices.dfig.kernel", {"grid": ("run_grid", 25), "device": ("run_device", 17)},
             "DFIG"),
    "vsc2l": ("emt.devices.vsc2l.kernel",
              {"grid": ("run_grid", 24), "device": ("run_terminal", 18)}, "two-level VSC"),
    "toy": ("emt.devices.toy.model", {"device": ("toy_kernel", 2)}, "toy device"),
    # not a device's: the critical pole's local fit (apsam.critical_pole.sk_kernel), compiled
    # by the first assessment on a machine (16 s of CPU, `apsam assess example` with a fresh
    # cache: 17.7 s against 1.7 s cached)
    "fit": ("apsam.critical_pole.sk_kernel", {"fit": ("sk_fit", 16)}, "critical-pole fit"),
}


def kernels_to_compile(kind: str, roles) -> list[tuple[str, float]]:
    """The kernels of device ``kind`` for ``roles`` whose compiled code numba's on-disk
    cache does not hold (``(name, measured CPU s)``): their index file is missing or was
    written for other sources (numba's own check: :meth:`_load_index` returns nothing).
    Importing the kernel module first drops a stale cache (:mod:`emt.jit_cache`). Empty when
    the cache cannot be inspected (a numba without these internals): no note, no guess."""
    import importlib

    if kind not in KERNELS:
        return []
    module_name, by_role, _ = KERNELS[kind]
    missing = []
    try:
        module = importlib.import_module(module_name)
        for role in roles:
            if role not in by_role:
                continue
            name, cpu_s = by_role[role]
            cache = getattr(module, name)._cache
            if not cache._cache_file._load_index():
                missing.append((name, cpu_s))
    except ImportError as exc:
        from .dispatch import interrupted_import

        if interrupted_import(exc):
            raise KeyboardInterrupt from None
        return []
    except (AttributeError, OSError):
        return []
    return missing


def note_first_compile(command: str, kind: str, roles) -> None:
    """One line on stderr before a first use compiles a device's kernels (nothing when the
    cache holds them): the wait is otherwise silent."""
    import sys

    missing = kernels_to_compile(kind, roles)
    if missing:
        cpu_s = sum(s for _, s in missing)
        label = KERNELS[kind][2]
        print(f"apsam {command}: compiling the {label} kernels once (kept in numba's cache "
              f"for later runs), about {cpu_s:.0f} s of CPU", file=sys.stderr, flush=True)
