"""The calibrated scenario beside the literal one in ``apsam reproduce`` (issue 10 item 6).

Sections 1 (simulation case), 6 (Appendix A) and 8 (wind speeds) add a ``calibrated`` entry
per case: the same case on :data:`CALIBRATED` (paper-sim with the values the seed does not
give and the rotor-side gain base fitted to the seed's reference modes by ``apsam
calibrate``; emt/scenarios/paper-sim-calibrated.toml), with its critical eigenvalue, APSAM
on its own virtual sweep (the seed plan) and, in section 1, the ringdown of the seed's Krp
step. The literal entries do not change; a missing calibrated scenario gives ``None``.

The calibrated sweeps settle :data:`SETTLE_S` instead of the device's 1.5 s: the calibrated
DC link leaves a device mode at -2.35 +- j39.5 1/s (56.3 and 43.7 Hz) whose start transient
after 1.5 s (e^-3.5) biases the sweep by ~1 % of ||Y|| next to it and can flip APSAM's
verdict (benchmarks/heldout_calibrated.py: 8 and 10 m/s); after 4 s it is e^-9.4.

Nothing here is stored among the study's artifacts, so the figures stay the literal ones.
"""

from __future__ import annotations

from apsam.app import models
from apsam.app.branches import on_branch
from apsam.app.reproduce_cases import APPENDIX_A, CaseKey, Runner, Section
from apsam.app.reproduce_rows import assessment_summary, eigen_zero, pair, pole_row, quiet_assess
from apsam.errors import InputError

#: The calibrated counterpart of ``paper-sim``.
CALIBRATED = "paper-sim-calibrated"
#: Settling time of the calibrated sweeps, s (module docstring).
SETTLE_S = 4.0


def available() -> bool:
    """Whether the calibrated scenario is installed."""
    import emt

    return CALIBRATED in emt.list_scenarios()


def _key(case: str) -> CaseKey:
    return CaseKey(Section.CALIBRATED, variant=case)


def _assessed(r: Runner, case: str, overrides, branch: str, diagonal_only: bool = False):
    """(scenario, assessment summary, APSAM's critical-pole row on ``branch``)."""
    sc = r.scenario(CALIBRATED, overrides)
    y = r.sweep(_key(case), sc, "seed", settle_s=SETTLE_S)
    if diagonal_only:
        m = y.matrix.copy()
        m[:, 0, 1] = 0.0
        m[:, 1, 0] = 0.0
        y = y.replace(matrix=m)
    a = quiet_assess(y, models.grid_impedance(sc))
    return sc, assessment_summary(a), pole_row(a.critical_pole, y.f1_hz, branch)


def _ringdown(r: Runner, krp: float, f1_hz: float, branch: str) -> dict:
    """The seed's time-domain case on the calibrated scenario: Krp 0.2 -> ``krp`` at 0.2 s."""
    from .validation import run_validation

    try:
        v = run_validation(r.scenario(CALIBRATED, ["rsc.kp=0.2"]),
                           events=[f"rsc.kp={krp}@0.2"])
    except InputError as exc:
        return {"error": str(exc)}
    z = on_branch(complex(v.ringdown.pole.real, v.ringdown.pole.imag), f1_hz, branch)
    return {"ringdown": pair(z), "window_s": [float(w) for w in v.ringdown.window],
            "excitation": v.excitation.label, "diverged": bool(v.diverged)}


def sim_case(r: Runner, krp: float, f1_hz: float, branch: str) -> dict | None:
    """Section 1's case at ``krp`` on the calibrated scenario."""
    if not available():
        return None
    r.step(f"calibrated: Krp {krp}")
    sc, summary, ours = _assessed(r, f"sim-krp{krp}", [f"rsc.kp={krp}"], branch)
    return {"scenario": CALIBRATED, "eigen": pair(on_branch(eigen_zero(sc), f1_hz, branch)),
            "assessment": summary, "ours": ours,
            "time_domain": _ringdown(r, krp, f1_hz, branch)}


def appendix_a(r: Runner, f1_hz: float) -> dict | None:
    """Section 6 on the calibrated scenario: with and without the off-diagonal admittance."""
    if not available():
        return None
    r.step("calibrated: Appendix A")
    cases = []
    for key, diag in (("with", False), ("without", True)):
        sc, summary, ours = _assessed(r, "appendix-a", APPENDIX_A, "f1+fd", diag)
        cases.append({"situation": f"{key} off-diagonal admittance", "assessment": summary,
                      "ours": ours})
    return {"scenario": CALIBRATED,
            "eigen": pair(on_branch(eigen_zero(sc), f1_hz, "f1+fd")), "cases": cases}


def wind_case(r: Runner, wind_m_s: float, overrides, f1_hz: float, branch: str) -> dict | None:
    """Section 8's case at ``wind_m_s`` (``overrides``: Krp and the MPPT operating point)."""
    if not available():
        return None
    sc, summary, ours = _assessed(r, f"wind-{wind_m_s:g}", overrides, branch)
    return {"scenario": CALIBRATED, "eigen": pair(on_branch(eigen_zero(sc), f1_hz, branch)),
            "assessment": summary, "ours": ours}


__all__ = ["CALIBRATED", "SETTLE_S", "appendix_a", "available", "sim_case", "wind_case"]
