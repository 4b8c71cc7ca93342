"""Events of a run: parameter steps and source-voltage dips, compiled to the kernel's table.

The kernel's event table has rows ``[t_s, packed_index, new_value]`` (see
:mod:`.kernel`). A :class:`ParameterStep` on ``group.field`` (or the alias ``rsc.kp``) is
compiled by packing the parameters before and after the step with the same operating-point
references and emitting one row per packed entry that changes; a series-capacitor change is a
step on ``grid.cs``. A :class:`VoltageDip` scales the rig's source voltage by
``1 - depth`` between ``t_start`` and ``t_end``.
"""

from __future__ import annotations

import numpy as np

from emt.errors import InputError
from emt.events import ParameterStep, VoltageDip, parse_event

from . import model as m
from .packing import pack
from .params import Params, replace_field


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


__all__ = ["ParameterStep", "VoltageDip", "event_table", "parse_event"]
