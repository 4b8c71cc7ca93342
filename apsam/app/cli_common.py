"""Command-line options shared by several ``apsam`` subcommands.

One builder per option family, so that ``--scenario``, ``--set``, ``--workers``,
``--executor`` and ``--scheduler`` are spelled, documented and checked the same way by
``simulate``, ``linearize``, ``sweep``, ``study``, ``validate`` and ``reproduce``. The help
texts that differ between subcommands (they describe what the option does there) are
arguments; the option names are the contract and live only here.
"""

from __future__ import annotations

import math

import numpy as np

from apsam.errors import InputError

__all__ = ["add_executor", "add_scenario", "add_workers", "check_executor", "check_workers"]

#: Help of ``--scenario`` (the same for every subcommand).
SCENARIO_HELP = "built-in scenario (paper-sim, paper-hil) or a TOML file"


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
    parser.add_argument("--scenario", required=True, metavar="NAME|FILE", help=SCENARIO_HELP)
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
                        help=executor_help)
    parser.add_argument("--scheduler", default=None, metavar=scheduler_metavar,
                        help=scheduler_help)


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
