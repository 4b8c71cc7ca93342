"""The ``apsam`` command line: one console script with subcommands.

Each subcommand lives beside the code it drives and exposes ``register(subparsers)``, which
adds its parser and sets ``func`` to a function ``run(args) -> int``:

* ``assess``                 -> :mod:`apsam.app.cli_assess`
* ``simulate``, ``linearize`` -> :mod:`apsam.app.cli_emt`
* ``sweep``                  -> :mod:`apsam.app.cli_sweep`

Errors in what the user gave (:class:`apsam.errors.InputError`, bad options) print one line
on stderr and exit with status 2; never a traceback. Exit status 0 means the command did its
job, whatever the verdict of an assessment.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import re
import sys

from apsam.errors import InputError

#: Modules providing subcommands, in the order ``apsam --help`` lists them, with the
#: subcommands each registers (tests/test_cli.py checks the two agree).
SUBCOMMANDS = {
    "apsam.app.cli_assess": ("assess",),
    "apsam.app.cli_emt": ("simulate", "linearize"),
    "apsam.app.cli_sweep": ("sweep",),
    "apsam.app.cli_study": ("study",),
    "apsam.app.cli_validate": ("validate",),
    "apsam.app.cli_reproduce": ("reproduce",),
    "apsam.app.cli_convert": ("convert",),
    "apsam.app.cli_margin": ("margin",),
    "apsam.app.cli_calibrate": ("calibrate",),
}
SUBCOMMAND_MODULES = tuple(SUBCOMMANDS)


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit 2) instead of usage + message, and
    negative numbers in exponent form (``--l -2e-3``, ``--fmin -1e3``) and frequency specs
    starting with one (``--freqs -733,12,61``, ``--freqs -100:-10:5``) taken as values:
    argparse's own pattern has no exponent nor lists, so they were read as unknown options."""

    _NUMBER = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
    _NEGATIVE_NUMBER = re.compile(rf"^-{_NUMBER}([,:]-?{_NUMBER})*$")

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = self._NEGATIVE_NUMBER

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``apsam`` parser: every subcommand, or only ``command``'s module when it names one
    (so ``apsam sweep ...`` does not import the other eight: ~0.09 CPU s of start-up)."""
    modules = [m for m, names in SUBCOMMANDS.items() if command in names] or SUBCOMMAND_MODULES
    parser = _Parser(
        prog="apsam",
        description="Small-signal stability of grid-tied DFIGs as grey boxes: EMT model, "
        "virtual frequency sweep and the argument-principle stability assessment (APSAM).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in modules:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def _input_errors() -> tuple[type, ...]:
    """The user-input error types of the three packages: ``apsam``'s, and ``emt``'s and
    ``sweep``'s when they are loaded (an error type of a package not imported cannot have
    been raised, and importing them here would load them for ``apsam assess`` too)."""
    kinds = [InputError]
    for name in ("emt.errors", "sweep.errors"):
        module = sys.modules.get(name)
        if module is not None:
            kinds.append(module.InputError)
    return tuple(kinds)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv else None)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except _input_errors() as exc:
        print(f"apsam {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"apsam {args.command}: interrupted", file=sys.stderr)
        return 130


def entry() -> None:
    """The console script ``apsam``: :func:`main`, then exit.

    Before exiting, every object moves to the collector's permanent generation
    (:func:`gc.freeze`), so the interpreter's final collections do not traverse the ~1e5
    objects numba and scipy leave: measured 0.3-0.8 s of wall (0.2 s of CPU) per ``apsam
    sweep`` on the project's 2-core machine. Only in the process's own exit, not in
    :func:`main` (which tests and scripts call many times in one process). Output piped
    into a reader that stops early (``| head``) ends quietly."""
    try:
        code = main()
        sys.stdout.flush()
    except BrokenPipeError:  # `apsam ... | head`: the reader left; no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 0
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    entry()
