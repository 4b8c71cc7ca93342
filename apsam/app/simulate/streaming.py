"""What a streamed ``apsam simulate`` run needs besides its sink: a stop flag checked between
chunks, the ``--record`` list, the removal of the other record layout, the step limit.

One copy for both commands: the DFIG's runs (:mod:`apsam.app.cli.emt`) and the network runs
(:mod:`.network`) import these; this module imports no command, so neither makes a cycle.
"""

from __future__ import annotations

import signal
import threading
from pathlib import Path

from emt.errors import InputError

#: Most integration steps ``apsam simulate`` starts: the DFIG kernel did about 2.5e6 steps/s
#: on one core here (2 s of paper-sim, 1e5 steps, in 0.04 s of CPU), so 1e11 steps are about
#: half a day of computing (a network's run, more states per step, longer).
MAX_STEPS = 10**11


class StopFlag:
    """SIGINT/SIGTERM set a flag that the run checks between chunks (a second SIGINT
    interrupts at once), so that the record ends on a complete part. A context manager;
    calling it returns the flag."""

    def __init__(self):
        self.stop = False
        self._old = {}

    def __call__(self) -> bool:
        return self.stop

    def _handler(self, signum, frame):
        if self.stop and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.stop = True

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False


def parse_record(text):
    """``--record a,b`` -> ``["a", "b"]`` (None without it); InputError for an empty list."""
    if text is None:
        return None
    names = [s.strip() for s in text.split(",") if s.strip()]
    if not names:
        raise InputError("--record: give channel names, e.g. --record i_a,p_w,v_dc")
    return names


def drop_other_layout(out: Path, in_memory: bool) -> None:
    """Remove the record of the other layout in ``out`` (a parts record after an NPZ one was
    written, or the NPZ and CSV after a parts record), so one record is left."""
    from emt.recording import MANIFEST, remove_parts

    if in_memory:
        if (out / "waveforms" / MANIFEST).exists():
            remove_parts(out / "waveforms")
    else:
        for ext in ("npz", "csv"):
            (out / f"waveforms.{ext}").unlink(missing_ok=True)
