"""Events of a run, for any device: parameter steps and source-voltage dips.

A device's ``simulate`` compiles them to its kernel's event table (the DFIG's:
:func:`emt.devices.dfig.events.event_table`). A :class:`ParameterStep` sets ``group.field``
(or an alias such as the DFIG's ``rsc.kp``) at a time; a :class:`VoltageDip` scales the
infinite bus's voltage by ``1 - depth`` between two times.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .errors import InputError
from .scenario import parse_override

#: Groups that define the operating point or the solver, not the dynamics: a step of them
#: would not do what it says (the rotor speed, for one, is a state set at t = 0).
_NOT_STEPPABLE_GROUPS = ("operating.", "solver.")


@dataclasses.dataclass(frozen=True)
class ParameterStep:
    """Set parameter ``key`` (``"group.field"``) to ``value`` at time ``t`` (s)."""

    key: str
    value: float
    t: float

    def __post_init__(self):
        if not np.isfinite(self.t) or self.t < 0:
            raise InputError(f"event {self.key}: time must be >= 0 s, got {self.t!r}")
        if self.key.startswith(_NOT_STEPPABLE_GROUPS):
            raise InputError(f"event {self.key}: this parameter defines the operating point "
                             "or the solver and cannot be stepped")


@dataclasses.dataclass(frozen=True)
class VoltageDip:
    """Scale the source voltage by ``1 - depth`` from ``t_start`` to ``t_end`` (s)."""

    depth: float
    t_start: float
    t_end: float

    def __post_init__(self):
        if not 0 <= self.depth < 1:
            raise InputError(f"voltage dip depth must be in [0, 1), got {self.depth!r}")
        if not 0 <= self.t_start < self.t_end:
            raise InputError(f"voltage dip needs 0 <= t_start < t_end, got "
                             f"{self.t_start!r}, {self.t_end!r}")


def parse_event(text: str, scenario=None) -> ParameterStep:
    """``"group.field=value@t"`` -> :class:`ParameterStep` (InputError if malformed).

    The key is checked against the parameters of ``scenario``'s device (the DFIG's when no
    scenario is given)."""
    body, sep, when = str(text).rpartition("@")
    if not sep:
        raise InputError(f"event {text!r} must look like group.field=value@t")
    if scenario is None:
        key, value = parse_override(body)
    else:
        key, value = parse_override(body, type(scenario.params), scenario.device.aliases)
    try:
        t = float(when)
    except ValueError:
        raise InputError(f"event {text!r}: time {when!r} is not a number") from None
    return ParameterStep(key, value, t)
