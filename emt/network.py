"""The network seam: what a device sees beyond its terminal.

Today one kind: a series R-L with an optional series capacitor to an infinite bus, in SI on
the terminal's voltage level (transformer and line lumped by the device's own parameter
groups, which know their turns ratios). A grid model with states of its own would be a
second class here with its own packing; each device's grid-connected right-hand side
reads the packed branch through :func:`pack_branch`'s layout.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: Layout of :func:`pack_branch`.
B_R, B_L, B_INV_L, B_INV_C = 0, 1, 2, 3
N_BRANCH = 4


@dataclasses.dataclass(frozen=True)
class SeriesBranch:
    """Series R-L(-C) from the terminal to the infinite bus (SI, terminal side).

    Attributes
    ----------
    r_ohm : float
        Series resistance, ohm.
    l_h : float
        Series inductance, H.
    c_f : float or None
        Series capacitance, F (None: no capacitor).
    """

    r_ohm: float
    l_h: float
    c_f: float | None = None


def pack_branch(branch: SeriesBranch) -> np.ndarray:
    """``[R, L, 1/L, 1/C]`` (``1/C = 0`` without capacitor) for a jitted right-hand side."""
    inv_c = 0.0 if not branch.c_f else 1.0 / branch.c_f
    return np.array([branch.r_ohm, branch.l_h, 1.0 / branch.l_h, inv_c])
