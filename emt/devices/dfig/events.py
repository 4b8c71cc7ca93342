"""Events of a run: parameter steps and source-voltage dips, compiled to the kernel's table.

The kernel's event table has rows ``[t_s, packed_index, new_value]`` (see
:mod:`.kernel`). A :class:`ParameterStep` on ``group.field`` (or the alias ``rsc.kp``) is
compiled by packing the parameters before and after the step with the same operating-point
references and emitting one row per packed entry that changes; a series-capacitor change is a
step on ``grid.cs``. A :class:`VoltageDip` scales the rig's source voltage by
``1 - depth`` between ``t_start`` and ``t_end``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from emt.errors import InputError
from emt.scenario import parse_override

from . import model as m
from .packing import pack
from .params import Params, replace_field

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


def parse_event(text: str) -> ParameterStep:
    """``"group.field=value@t"`` -> :class:`ParameterStep` (InputError if malformed)."""
    body, sep, when = str(text).rpartition("@")
    if not sep:
        raise InputError(f"event {text!r} must look like group.field=value@t")
    key, value = parse_override(body)
    try:
        t = float(when)
    except ValueError:
        raise InputError(f"event {text!r}: time {when!r} is not a number") from None
    return ParameterStep(key, value, t)


def event_table(params: Params, events, *, ir_ref: complex, icq_ref: float,
                v_src: complex, tm: float = 0.0) -> np.ndarray:
    """Compile events into the kernel's ``(m, 3)`` table, sorted by time.

    Parameter steps are applied in time order, each on top of the previous ones.
    """
    items = []
    for ev in events:
        if isinstance(ev, str):
            ev = parse_event(ev)
        if isinstance(ev, ParameterStep):
            items.append((ev.t, 1, ev))
        elif isinstance(ev, VoltageDip):
            items.append((ev.t_start, 0, ("dip", 1.0 - ev.depth)))
            items.append((ev.t_end, 0, ("dip", 1.0)))
        else:
            raise InputError(f"unknown event {ev!r}")
    items.sort(key=lambda item: (item[0], item[1]))
    rows = []
    current = params
    kw = {"ir_ref": ir_ref, "icq_ref": icq_ref, "v_src": v_src, "tm": tm}
    before = pack(current, **kw)
    for t, _, ev in items:
        if isinstance(ev, ParameterStep):
            current = replace_field(current, ev.key, ev.value)
            after = pack(current, **kw)
            for idx in np.flatnonzero(after != before):
                if idx != m.P_VSCALE:
                    rows.append((t, float(idx), after[idx]))
            before = after
        else:
            rows.append((t, float(m.P_VSCALE), ev[1]))
    table = np.array(rows, dtype=float).reshape(-1, 3)
    order = np.argsort(table[:, 0], kind="stable")
    return np.ascontiguousarray(table[order])
