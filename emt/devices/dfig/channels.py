"""Named output channels of the grid-connected rig's runs, from the kernel's state and aux
rows (SI): phase currents, powers, DC voltage, PLL frequency, every aux value and state."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from emt.errors import InputError

from . import model as m


def channels(t, x, aux, w1, names: Sequence[str] | None = None) -> dict:
    """Named output channels from the kernel's state and aux rows (SI).

    ``names`` selects channels (default all); only those are computed.
    """
    want = None if names is None else set(names)

    def need(*keys):
        return want is None or any(k in want for k in keys)

    out = {}
    if need("i_a", "i_b", "i_c"):
        ig = (aux[:, m.A_IG_D] + 1j * aux[:, m.A_IG_Q]) * np.exp(1j * w1 * t)
        out["i_a"] = ig.real
        out["i_b"] = (ig * np.exp(-2j * math.pi / 3)).real
        out["i_c"] = (ig * np.exp(2j * math.pi / 3)).real
        del ig
    if need("p_w", "q_var"):
        vt = aux[:, m.A_VT_D] + 1j * aux[:, m.A_VT_Q]
        igdq = aux[:, m.A_IG_D] + 1j * aux[:, m.A_IG_Q]
        s = 1.5 * vt * np.conj(igdq)
        out["p_w"] = s.real
        out["q_var"] = s.imag
        del vt, igdq, s
    out["v_dc"] = x[:, m.X_VDC].copy()
    out["f_pll_hz"] = aux[:, m.A_W_PLL] / (2 * math.pi)
    for k, name in enumerate(m.AUX_NAMES):
        if name not in out and need(name):
            out[name] = aux[:, k].copy()
    for k, name in enumerate(m.STATE_NAMES):
        if name not in out and need(name):
            out[name] = x[:, k].copy()
    if want is None:
        return out
    return {k: out[k] for k in names}


def channel_names() -> tuple[str, ...]:
    """Names of every channel :func:`channels` gives, in order."""
    z = np.zeros(1)
    return tuple(channels(z, np.zeros((1, m.N_STATES)), np.zeros((1, m.N_AUX)), 1.0))


def _record_names(record) -> tuple[str, ...]:
    names = channel_names()
    if record is None:
        return names
    chosen = [record] if isinstance(record, str) else list(record)
    if not chosen:
        raise InputError("record: give at least one channel")
    for c in chosen:
        if c not in names:
            raise InputError(f"record: unknown channel {c!r} (channels: {', '.join(names)})")
    return tuple(dict.fromkeys(chosen))
