"""Ratings of the DFIG's converters and the validity of the averaged model at a point.

:func:`check_operating_point` reports, at the solved equilibrium, the stator, rotor and
grid-side-converter (GSC) currents, the converters' AC voltages against the DC link
(modulation index), the slip power and the speed, and one named warning per quantity that
exceeds its rating (:class:`Ratings`) or leaves the range where the averaged model means
anything. The warnings never stop a computation by themselves (the model solves a 5 pu
operating point happily, which is the problem); ``strict=True`` turns them into an
:class:`apsam.errors.InputError` (``--strict`` on the command line: exit 2).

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

from emt.errors import InputError

# .model and .packing (numba) are imported where used: the command line imports this
# module for --strict, and `apsam --help` must not pay for numba.

#: Relative slack on a limit, so that a point exactly at its rating (1 pu stator current
#: at rated power, unity power factor and rated voltage) is not flagged by rounding.
_SLACK = 1e-6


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


@dataclasses.dataclass(frozen=True)
class Check:
    """One quantity against its limit.

    Attributes
    ----------
    name : str
        ``stator_current``, ``rotor_current``, ``gsc_current``, ``slip_power``,
        ``gsc_modulation``, ``rsc_modulation``, ``speed_range`` or ``dc_voltage``.
    value : float
        The quantity, in ``unit``.
    limit : float or tuple
        Its rating (a ``(low, high)`` range for the speed).
    unit : str
    what : str
        What the quantity is, for the message.
    """

    name: str
    value: float
    limit: float | tuple
    unit: str
    what: str

    @property
    def ok(self) -> bool:
        """True when the quantity is within its limit (with a relative slack of 1e-6)."""
        if isinstance(self.limit, tuple):
            lo, hi = self.limit
            return lo * (1 - _SLACK) <= self.value <= hi * (1 + _SLACK)
        return bool(self.value <= self.limit * (1 + _SLACK))

    def message(self, where: str = "operating point") -> str:
        """The warning text, starting with the check's name."""
        u = "" if self.unit == "1" else f" {self.unit}"
        if isinstance(self.limit, tuple):
            lim = f"outside the range {self.limit[0]:g} .. {self.limit[1]:g}{u}"
        else:
            lim = f"exceeds its limit {self.limit:g}{u}"
        return f"{self.name}: {self.what} {self.value:.4g}{u} {lim} ({where})"

    def to_json(self) -> dict:
        lim = list(self.limit) if isinstance(self.limit, tuple) else self.limit
        return {"name": self.name, "value": float(self.value), "limit": lim,
                "unit": self.unit, "ok": self.ok}


def _mag(a, d, q):
    return np.hypot(a[..., d], a[..., q])


def operating_checks(scenario, op=None, ratings: Ratings | None = None) -> list[Check]:
    """Every :class:`Check` at the operating point of ``scenario`` (solved if not given)."""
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


def check_operating_point(scenario, op=None, *, ratings: Ratings | None = None,
                          strict: bool = False) -> list[str]:
    """Named warnings of the operating point of ``scenario`` (empty when all is well).

    Parameters
    ----------
    scenario : Scenario or Params
    op : OperatingPoint, optional
        The solved equilibrium (solved here if not given).
    ratings : Ratings, optional
        Limits (default :class:`Ratings`).
    strict : bool
        Raise instead of returning warnings.

    Returns
    -------
    list of str
        One message per exceeded limit, each starting with the check's name.

    Raises
    ------
    InputError
        With ``strict=True``, if any limit is exceeded (the message lists them all).
    """
    return operating_report(scenario, op, ratings=ratings, strict=strict)[1]


def operating_report(scenario, op=None, *, ratings: Ratings | None = None,
                     strict: bool = False) -> tuple[list[dict], list[str]]:
    """``(checks, warnings)``: every check as JSON (name, value, limit, unit, ok) and the
    named warnings of :func:`check_operating_point` (``strict`` as there)."""
    checks = operating_checks(scenario, op, ratings)
    found = [c.message() for c in checks if not c.ok]
    if strict and found:
        raise InputError("--strict: " + "; ".join(found))
    return [c.to_json() for c in checks], found


def format_checks(checks: list[dict]) -> str:
    """One line of :func:`operating_report`'s checks: ``name value/limit unit``."""
    parts = []
    for c in checks:
        lim = c["limit"]
        lim = f"{lim[0]:g}..{lim[1]:g}" if isinstance(lim, list) else f"{lim:g}"
        unit = "" if c["unit"] == "1" else f" {c['unit']}"
        parts.append(f"{c['name']} {c['value']:.3g}{unit} (limit {lim}){'' if c['ok'] else ' !'}")
    return ", ".join(parts)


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


def add_strict_option(parser) -> None:
    """Add ``--strict`` (ratings warnings become errors, exit 2) to a subcommand."""
    parser.add_argument("--strict", action="store_true",
                        help="treat the operating point's ratings and validity warnings "
                        "as errors (exit 2)")


def scenario_warnings(scenario_or_name, overrides=(), *, strict: bool = False,
                      op=None) -> list[str]:
    """:func:`check_operating_point` of a scenario given as an object or name + overrides.

    For command lines that hold only the scenario's name (``apsam sweep``, ``apsam assess
    --scenario``). An operating point that cannot be solved gives no ratings warning here:
    the command reports that failure itself.
    """
    from emt.scenario import load_scenario

    scenario = scenario_or_name
    if isinstance(scenario, str):
        scenario = load_scenario(scenario, list(overrides))
    try:
        from .equilibrium import operating_point

        op = operating_point(scenario) if op is None else op
    except InputError:
        return []
    return check_operating_point(scenario, op, strict=strict)
