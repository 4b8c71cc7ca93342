"""The network seam: what a device sees beyond its terminal.

Today one kind: a series R-L with an optional series capacitor to an infinite bus, in SI on
the terminal's voltage level (transformer and line lumped by the device's own parameter
groups, which know their turns ratios). A grid model with states of its own would be a
second class here; each device's grid-connected right-hand side packs the branch with its
own parameters (:meth:`emt.seam.Device.network` says what it is).
"""

from __future__ import annotations

import dataclasses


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
