"""The ``apsam`` command line: one console script with subcommands.

Each subcommand lives beside the code it drives and exposes ``register(subparsers)``, which
adds its parser and sets ``func`` to a function ``run(args) -> int``:

* ``assess``                 -> :mod:`apsam.app.cli.assess`
* ``simulate``, ``linearize`` -> :mod:`apsam.app.cli.emt`
* ``sweep``                  -> :mod:`apsam.app.cli.sweep`

Errors in what the user gave (:class:`apsam.errors.InputError`, bad options) print one line
on stderr and exit with status 2; never a traceback. Exit status 0 means the command did its
job, whatever the verdict of an assessment. Ctrl-C (SIGINT) ends the command with status 130
and one line: the first stops it (checkpoints stay valid, worker processes are killed), a
second one ends the process at once (:func:`entry`).
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import re
import signal
import sys

from apsam.errors import InputError

#: Modules providing subcommands, in the order ``apsam --help`` lists them, with the
#: subcommands each registers (tests/test_cli.py checks the two agree).
SUBCOMMANDS = {
    "apsam.app.cli.assess": ("assess",),
    "apsam.app.cli.network": ("assess-network",),
    "apsam.app.cli.emt": ("simulate", "linearize"),
    "apsam.app.cli.sweep": ("sweep",),
    "apsam.app.cli.study": ("study",),
    "apsam.app.cli.validate": ("validate",),
    "apsam.app.cli.reproduce": ("reproduce",),
    "apsam.app.cli.convert": ("convert",),
    "apsam.app.cli.margin": ("margin",),
    "apsam.app.cli.calibrate": ("calibrate",),
}
SUBCOMMAND_MODULES = tuple(SUBCOMMANDS)


class _HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default: ``(default: X)`` is appended to an option
    whose help does not state one and whose default is a value (a flag's default is off, and
    an option without a value has its absence described by hand: "default: ...")."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if ("default" in text or not action.option_strings or action.required
                or default is None or default is False or default is argparse.SUPPRESS):
            return text
        if isinstance(default, list) and not default:  # a repeatable option, not given
            return f"{text} (default: none)"
        return f"{text} (default: %(default)s)"


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error message (exit 2) instead of usage + message, and
    negative numbers in exponent form (``--l -2e-3``, ``--fmin -1e3``) and frequency specs
    starting with one (``--freqs -733,12,61``, ``--freqs -100:-10:5``) taken as values:
    argparse's own pattern has no exponent nor lists, so they were read as unknown options."""

    _NUMBER = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
    _NEGATIVE_NUMBER = re.compile(rf"^-{_NUMBER}([,:]-?{_NUMBER})*$")

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _HelpFormatter)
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
        description="Small-signal stability of grid-tied converters (a DFIG first) as grey "
        "boxes: EMT model, virtual frequency sweep and the argument-principle stability "
        "assessment (APSAM).",
    )
    parser.add_argument("--version", action="version", version=f"apsam {_version()}",
                        help="print the version and exit")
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


def _version() -> str:
    """The installed distribution's version (the package's own when not installed)."""
    from importlib import metadata

    try:
        return metadata.version("apsam")
    except metadata.PackageNotFoundError:
        import apsam

        return apsam.__version__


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
    command = argv[0] if argv and not argv[0].startswith("-") else None
    try:
        parser = build_parser(command)
        args = parser.parse_args(argv)
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        command = args.command
        return int(args.func(args) or 0)
    except _input_errors() as exc:
        print(f"apsam {command}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ImportError) as exc:
        if isinstance(exc, ImportError) and not interrupted_import(exc):
            raise
        _kill_workers()
        print(f"apsam{' ' + command if command else ''}: interrupted", file=sys.stderr)
        return 130


def interrupted_import(exc: ImportError) -> bool:
    """Whether an ImportError is a Ctrl-C: one inside a C extension's initialisation reaches
    Python as "ImportError: initialization failed" caused by the KeyboardInterrupt (seen:
    scipy.spatial while ``apsam study`` imported the verdict's modules, 1 interrupt in 20)."""
    return isinstance(exc.__cause__ or exc.__context__, KeyboardInterrupt)


def _kill_workers() -> None:
    """Kill the local pool's workers, if a pool was started (:mod:`sweep.executor` loaded)."""
    executor = sys.modules.get("sweep.executor")
    if executor is not None:
        executor.abandon_pool()


def _end_now(signum=None, frame=None) -> None:
    """A second Ctrl-C: kill the workers and end the process at once, without unwinding
    (no traceback, no exit handler that could wait)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        _kill_workers()
        os.write(2, b"apsam: interrupted again; stopped at once\n")
    finally:
        os._exit(130)


#: Longest wait (s) after a first Ctrl-C for the command to stop by itself before it is ended
#: at once, as by a second one: a KeyboardInterrupt can be swallowed where no Python code
#: runs to receive it, or turned into another exception by a C extension's initialisation
#: and caught as that (seen: a Ctrl-C during a first study's numba compilation, the command
#: still running 20 s later).
STOP_WITHIN_S = 1.5


def _stopped_too_slowly() -> None:
    try:
        _kill_workers()
        os.write(2, b"apsam: interrupted; stopped at once (the command did not stop by "
                    b"itself within 1.5 s)\n")
    finally:
        os._exit(130)


#: Set by the first Ctrl-C: from then on a failure is the interrupt's, not the command's.
_INTERRUPTED = False


def _first_interrupt(signum, frame) -> None:
    """The first Ctrl-C: KeyboardInterrupt (the command stops cleanly, within
    :data:`STOP_WITHIN_S`, else it is ended then); the next ends at once."""
    import threading

    global _INTERRUPTED
    _INTERRUPTED = True
    signal.signal(signal.SIGINT, _end_now)
    watchdog = threading.Timer(STOP_WITHIN_S, _stopped_too_slowly)
    watchdog.daemon = True
    watchdog.start()
    raise KeyboardInterrupt


def _quiet_unraisable(unraisable) -> None:
    """``sys.unraisablehook`` of the console script: a KeyboardInterrupt Python cannot raise
    (it came inside a C callback: seen, llvmlite's object-cache callback while numba compiled
    its runtime at start-up, CI, 1 interrupt in 20) is not printed as an ignored traceback;
    the command still stops (:func:`_stopped_too_slowly`). Anything else as by default."""
    if unraisable.exc_type is not None and issubclass(unraisable.exc_type, KeyboardInterrupt):
        return
    sys.__unraisablehook__(unraisable)


def entry() -> None:
    """The console script ``apsam``: :func:`main`, then exit.

    Before exiting, every object moves to the collector's permanent generation
    (:func:`gc.freeze`), so the interpreter's final collections do not traverse the ~1e5
    objects numba and scipy leave: measured 0.3-0.8 s of wall (0.2 s of CPU) per ``apsam
    sweep`` on the project's 2-core machine. Only in the process's own exit, not in
    :func:`main` (which tests and scripts call many times in one process). Output piped
    into a reader that stops early (``| head``) ends quietly."""
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, _first_interrupt)
    sys.unraisablehook = _quiet_unraisable
    try:
        code = main()
        sys.stdout.flush()
        _close_workers()
    except BrokenPipeError:  # `apsam ... | head`: the reader left; no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 0
    except KeyboardInterrupt:  # after main returned (flushing, closing the pool)
        _kill_workers()
        code = 130
    except Exception:
        if not _INTERRUPTED:
            raise
        # after a Ctrl-C that was swallowed where it came (a C callback) and left the
        # interrupted work failing: the interrupt's consequence, reported as the interrupt
        _kill_workers()
        _flush_quietly()
        os.write(2, b"apsam: interrupted\n")
        code = 130
    if code == 130:
        # interrupted: end without the exit handlers, which join threads and processes
        # that an interrupt may have left waiting (the pool is already killed)
        _flush_quietly()
        os._exit(130)
    signal.signal(signal.SIGINT, _end_now)  # from here on, nothing left to stop cleanly
    gc.freeze()
    sys.exit(code)


def _close_workers() -> None:
    """Shut the local pool down now (its workers idle), not in an exit handler, so that an
    interrupt meanwhile is still handled here."""
    executor = sys.modules.get("sweep.executor")
    if executor is not None:
        executor._close_pool()


def _flush_quietly() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass
