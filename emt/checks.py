"""Checks of an operating point against the device's ratings and the validity of its
averaged model, for any device behind the seam.

A device that knows its limits implements ``operating_checks(params, op)`` (see
:mod:`emt.seam`; the DFIG's are in :mod:`emt.devices.dfig.ratings`) returning
:class:`Check` objects; a device without one has no checks. :func:`operating_report` and
:func:`scenario_warnings` turn them into named warnings (each starting with the check's
name, so scripts can match it), or, with ``strict=True``, into an :class:`InputError`
(``--strict`` on the command line: exit 2).
"""

from __future__ import annotations

import dataclasses

from .errors import InputError

#: Relative slack on a limit, so that a point exactly at its rating (1 pu stator current
#: at rated power, unity power factor and rated voltage) is not flagged by rounding.
_SLACK = 1e-6


@dataclasses.dataclass(frozen=True)
class Check:
    """One quantity against its limit.

    Attributes
    ----------
    name : str
        e.g. the DFIG's ``stator_current``, ``rotor_current``, ``gsc_current``,
        ``slip_power``, ``gsc_modulation``, ``rsc_modulation``, ``speed_range``.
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


def operating_checks(scenario, op=None) -> list[Check]:
    """Every :class:`Check` of the scenario's device at its operating point (none if the
    device declares no limits)."""
    checker = getattr(scenario.device, "operating_checks", None)
    return [] if checker is None else list(checker(scenario.params, op))


def check_operating_point(scenario, op=None, *, strict: bool = False) -> list[str]:
    """Named warnings of the operating point of ``scenario`` (empty when all is well).

    Parameters
    ----------
    scenario : Scenario
    op : object, optional
        The device's solved equilibrium (solved here if not given).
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
    return operating_report(scenario, op, strict=strict)[1]


def operating_report(scenario, op=None, *, strict: bool = False
                     ) -> tuple[list[dict], list[str]]:
    """``(checks, warnings)``: every check as JSON (name, value, limit, unit, ok) and the
    named warnings of :func:`check_operating_point` (``strict`` as there)."""
    checks = operating_checks(scenario, op)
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
    from .scenario import load_scenario

    scenario = scenario_or_name
    if isinstance(scenario, str):
        scenario = load_scenario(scenario, list(overrides))
    try:
        op = scenario.device.operating_point(scenario.params) if op is None else op
    except InputError:
        return []
    return check_operating_point(scenario, op, strict=strict)
