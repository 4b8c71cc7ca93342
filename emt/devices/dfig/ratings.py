"""Ratings of the DFIG's converters and the validity of the averaged model at a point.

:func:`operating_checks` reports, at the solved equilibrium, the stator, rotor and
grid-side-converter (GSC) currents, the converters' AC voltages against the DC link
(modulation index), the slip power and the speed, and one named warning per quantity that
exceeds its rating (:class:`Ratings`) or leaves the range where the averaged model means
anything (:mod:`emt.checks` turns them into warnings, or errors with ``strict=True``). The
warnings never stop a computation by themselves (the model solves a 5 pu operating point
happily, which is the problem).

Definitions (per unit on the machine base of :mod:`emt.devices.dfig.packing`; currents are peak
space-vector magnitudes, so 1 pu is the machine's rated current):

* modulation index ``m = sqrt(3) |v_conv| / V_dc``: 1 at the edge of the linear range of
  space-vector modulation, whose largest peak phase voltage is ``V_dc / sqrt(3)``. Beyond
  it a real converter saturates (over-modulation, low-order harmonics) while the averaged
  model, whose converters deliver whatever voltage they are asked for, carries on;
* the RSC's AC voltage is the stator-referred rotor voltage times the rotor-to-stator turns
  ratio (the model itself is stator-referred and needs no ratio);
* slip power: the active power from the DC link into the rotor, ``P_rsc``;
* a warning text starts with its name (``rotor_current: ...``) so that scripts can match it.

Run-time counterparts (the same limits over a whole run, the DC voltage staying positive)
are in :func:`run_extremes` and :func:`run_warnings`, evaluated chunk by chunk.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

# The generic report and warnings of any device's checks live in emt.checks; re-exported
# here for the callers that name this module.
from emt.checks import (
    Check,
    add_strict_option,
    check_operating_point,
    format_checks,
    operating_report,
    scenario_warnings,
)
from emt.errors import InputError

# .model and .packing (numba) are imported where used: the command line imports this
# module for --strict, and `apsam --help` must not pay for numba.



def _r(default, unit, doc, source):
    return dataclasses.field(default=default, metadata={"unit": unit, "doc": doc,
                                                          "source": source})


@dataclasses.dataclass(frozen=True)
class Ratings:
    """Ratings of the machine and its converters (the seed gives none; all assumptions).

    The defaults are those of a typical 1.5 MW DFIG with a +-30 % speed range, chosen so
    that every point of the rated envelope of the seed's machine (stator power up to 1 pu,
    unity power factor, 1 pu terminal voltage, speed 0.7 to 1.3 pu) is within them and
    nothing much outside is (``tests/test_ratings.py`` checks both).
    """

    stator_current_pu: float = _r(1.0, "pu", "rated stator current (machine base)",
                                  "assumption: the machine's rated current is its base")
    rotor_current_pu: float = _r(1.1, "pu", "RSC rated current, stator-referred",
                                 "assumption: the rotor current at rated stator power, "
                                 "unity power factor and rated voltage (1.045 pu for the "
                                 "seed's machine) plus 5 %")
    gsc_current_pu: float = _r(0.35, "pu", "GSC rated current",
                               "assumption: the slip power at the edge of the speed range "
                               "(0.3 pu) plus rotor losses and margin")
    slip_power_pu: float = _r(0.35, "pu", "largest slip power |P_rsc| the converters carry",
                              "assumption: as gsc_current_pu")
    modulation_max: float = _r(1.0, "1", "largest modulation index sqrt(3)|v|/V_dc",
                               "the linear range of space-vector modulation")
    speed_min_pu: float = _r(0.7, "pu", "lowest rotor speed (slip +0.3)",
                             "assumption: typical DFIG speed range")
    speed_max_pu: float = _r(1.3, "pu", "highest rotor speed (slip -0.3)",
                             "assumption: typical DFIG speed range")
    rotor_turns_ratio: float = _r(3.0, "1", "rotor-to-stator turns ratio N_r / N_s",
                                  "assumption: typical of 690 V DFIGs with a +-30 % speed "
                                  "range on a ~1.1 kV DC link")

    def __post_init__(self):
        for fld in dataclasses.fields(self):
            value = getattr(self, fld.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) \
                    or not math.isfinite(value) or value <= 0:
                raise InputError(f"ratings.{fld.name} must be a finite number > 0, "
                                 f"got {value!r}")
        if self.speed_min_pu >= self.speed_max_pu:
            raise InputError("ratings.speed_min_pu must be below ratings.speed_max_pu")


def _mag(a, d, q):
    return np.hypot(a[..., d], a[..., q])


def operating_checks(scenario, op=None, ratings: Ratings | None = None) -> list[Check]:
    """Every :class:`emt.checks.Check` at the operating point of ``scenario`` (a DFIG
    Scenario or its Params; the point solved if not given)."""
    from . import model as m
    from .equilibrium import operating_point
    from .packing import bases

    params = getattr(scenario, "params", scenario)
    ratings = Ratings() if ratings is None else ratings
    op = operating_point(params) if op is None else op
    b = bases(params)
    dx = np.empty(m.N_STATES)
    aux = np.empty(m.N_AUX)
    m.rhs_grid(0.0, op.x0, op.p_grid, m.empty_tones(), dx, aux)
    x = op.x0
    vdc = float(x[m.X_VDC])
    root3 = math.sqrt(3.0)
    return [
        Check("stator_current", float(_mag(aux, m.A_IS_D, m.A_IS_Q)) / b.i_peak,
              ratings.stator_current_pu, "pu", "stator current"),
        Check("rotor_current", float(_mag(aux, m.A_IR_D, m.A_IR_Q)) / b.i_peak,
              ratings.rotor_current_pu, "pu", "rotor current (RSC, stator-referred)"),
        Check("gsc_current", float(_mag(x, m.X_IC_D, m.X_IC_Q)) / b.i_peak,
              ratings.gsc_current_pu, "pu", "grid-side converter current"),
        Check("slip_power", abs(float(aux[m.A_P_RSC])) / b.s_va, ratings.slip_power_pu,
              "pu", "slip power |P_rsc|"),
        Check("gsc_modulation", root3 * float(_mag(aux, m.A_VGC_D, m.A_VGC_Q)) / vdc,
              ratings.modulation_max, "1", "GSC modulation index"),
        Check("rsc_modulation", root3 * ratings.rotor_turns_ratio
              * float(_mag(aux, m.A_VR_D, m.A_VR_Q)) / vdc, ratings.modulation_max, "1",
              "RSC modulation index"),
        Check("speed_range", params.operating.speed_pu,
              (ratings.speed_min_pu, ratings.speed_max_pu), "pu", "rotor speed"),
    ]


def run_extremes(x: np.ndarray, aux: np.ndarray, ratings: Ratings | None = None) -> dict:
    """Extremes of a block of kernel rows (combine blocks with :func:`merge_extremes`).

    Returns ``{"v_dc_min": V, "gsc_modulation_max": 1, "rsc_modulation_max": 1}``; the
    modulation indices use the instantaneous DC voltage (``inf`` when it is not positive).
    """
    from . import model as m

    ratings = Ratings() if ratings is None else ratings
    if x.shape[0] == 0:
        return {"v_dc_min": math.inf, "gsc_modulation_max": 0.0, "rsc_modulation_max": 0.0}
    vdc = x[:, m.X_VDC]
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = np.where(vdc > 0, math.sqrt(3.0) / vdc, np.inf)
        mg = _mag(aux, m.A_VGC_D, m.A_VGC_Q) * inv
        mr = ratings.rotor_turns_ratio * _mag(aux, m.A_VR_D, m.A_VR_Q) * inv
    return {"v_dc_min": float(np.min(vdc)), "gsc_modulation_max": float(np.nanmax(mg)),
            "rsc_modulation_max": float(np.nanmax(mr))}


def merge_extremes(a: dict | None, b: dict) -> dict:
    """Combine two results of :func:`run_extremes`."""
    if a is None:
        return dict(b)
    return {"v_dc_min": min(a["v_dc_min"], b["v_dc_min"]),
            "gsc_modulation_max": max(a["gsc_modulation_max"], b["gsc_modulation_max"]),
            "rsc_modulation_max": max(a["rsc_modulation_max"], b["rsc_modulation_max"])}


def run_warnings(extremes: dict, ratings: Ratings | None = None) -> list[str]:
    """Named warnings of a run's extremes (DC voltage not positive, modulation > limit)."""
    ratings = Ratings() if ratings is None else ratings
    out = []
    if not extremes["v_dc_min"] > 0:
        out.append(f"dc_voltage: the DC-link voltage fell to {extremes['v_dc_min']:.4g} V "
                   "during the run (not positive: the averaged converters are meaningless "
                   "there)")
    for name, what in (("gsc_modulation", "GSC"), ("rsc_modulation", "RSC")):
        c = Check(name, extremes[f"{name}_max"], ratings.modulation_max, "1",
                  f"{what} modulation index reached")
        if not c.ok:
            out.append(c.message("during the run"))
    return out


__all__ = ["Check", "Ratings", "add_strict_option", "check_operating_point", "format_checks",
           "merge_extremes", "operating_checks", "operating_report", "run_extremes",
           "run_warnings", "scenario_warnings"]
