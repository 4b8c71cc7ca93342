"""The models seen from the method: what :mod:`emt` and :mod:`sweep` return, in ``apsam``'s
data types.

``emt`` stays in its dq frame and returns plain arrays and its own small dataclasses;
``sweep`` returns :class:`sweep.result.SweepResult`. This module is where they become a
:class:`~apsam.response.FrequencyResponse` in the modified sequence domain (seed eq. 7,
``apsam.msd.dq_to_msd``) and a :class:`~apsam.grid.SeriesRLC`, and where a dq-frame mode
becomes the stationary-frame pole pair the assessment reports.
"""

from __future__ import annotations

import math

import numpy as np

from apsam.grid import SeriesRLC
from apsam.response import FrequencyResponse
from apsam.synthetic.devices import admittance_msd


def device_admittance(scenario, freq_hz, op=None) -> FrequencyResponse:
    """The exact (linearised) device admittance in the MSD at ``freq_hz`` (Hz), siemens:
    :func:`apsam.synthetic.devices.admittance_msd` of :func:`emt.device_state_space`.

    Returns
    -------
    FrequencyResponse
        kind "admittance" (current into the device), SI, ``meta`` naming the scenario.
    """
    import emt

    f1 = emt.rig_info(scenario).f1_hz
    f = np.atleast_1d(np.asarray(freq_hz, dtype=float))
    y = admittance_msd(emt.device_state_space(scenario, op), f, f1)
    return FrequencyResponse(f, y, f1_hz=f1, kind="admittance",
                             meta={**scenario.meta(), "source": "emt.linearize (exact)"})


def grid_impedance(scenario) -> SeriesRLC:
    """Series R-L(-C) of the network seen from the device terminal (SI)."""
    import emt

    branch = emt.grid_branch(scenario)
    return SeriesRLC(r_ohm=branch.r_ohm, l_h=branch.l_h, c_f=branch.c_f)


def measured_response(result) -> FrequencyResponse:
    """A sweep's :class:`sweep.result.SweepResult` as a FrequencyResponse (its per-point
    uncertainty with it, when the sweep ran its checks)."""
    return FrequencyResponse.of(result)


def run_sweep(*args, **kwargs) -> FrequencyResponse:
    """:func:`sweep.run_sweep` (same arguments) returning a FrequencyResponse."""
    import sweep

    return measured_response(sweep.run_sweep(*args, **kwargs))


def stationary_pole(mode, f1_hz: float) -> dict:
    """A dq mode ``sigma +- j w_d`` as the stationary-frame pole ``sigma + j(w1 + |w_d|)``
    and its mirror ``sigma + j|w1 - |w_d||`` (the MSD zero pair of one mode, seed eq. 7)."""
    w1 = 2 * math.pi * f1_hz
    sigma = mode.eigenvalue.real
    wd = abs(mode.eigenvalue.imag)
    hi, lo = w1 + wd, abs(w1 - wd)
    return {"real": sigma, "imag": hi, "freq_hz": hi / (2 * math.pi),
            "damping_ratio": -sigma / math.hypot(sigma, hi),
            "imag_mirror": lo, "freq_mirror_hz": lo / (2 * math.pi),
            "freq_dq_hz": wd / (2 * math.pi), "damping_ratio_dq": mode.damping_ratio}


def reported_stationary_pole(mode, f1_hz: float, scenario, op=None, device=None) -> dict:
    """:func:`stationary_pole` with ``imag`` on the member of the MSD pair every command
    reports (:func:`apsam.app.branches.reported_branch`) and ``imag_mirror`` the other one,
    ``sigma + j(w1 -+ w_d)`` (which may be negative: the MSD's negative frequencies)."""
    from apsam.app.branches import reported_branch

    pole = stationary_pole(mode, f1_hz)
    wd = abs(mode.eigenvalue.imag)
    if wd == 0.0 or reported_branch(scenario, mode.eigenvalue, op=op,
                                    device=device) == "f1+fd":
        return pole
    w1 = 2 * math.pi * f1_hz
    sigma, lo, hi = mode.eigenvalue.real, w1 - wd, w1 + wd
    return {**pole, "imag": lo, "freq_hz": lo / (2 * math.pi),
            "damping_ratio": -sigma / math.hypot(sigma, lo),
            "imag_mirror": hi, "freq_mirror_hz": hi / (2 * math.pi)}


def linearize_report(scenario, op=None) -> dict:
    """The JSON object of ``apsam linearize``; stationary poles on the reported member of
    their MSD pair (:func:`reported_stationary_pole`)."""
    import emt

    op = emt.operating_point(scenario) if op is None else op
    res = emt.closed_loop_eigen(scenario, op)
    f1 = res.f1_hz
    osc = res.critical_oscillatory()
    device = emt.device_state_space(scenario, op)

    def stationary(md):
        return reported_stationary_pole(md, f1, scenario, op, device)

    modes = []
    for md in res.modes:
        pole = stationary(md)
        modes.append({"real": md.eigenvalue.real, "imag_dq": md.eigenvalue.imag,
                      "freq_dq_hz": pole["freq_dq_hz"], "freq_hz": pole["freq_hz"],
                      "freq_mirror_hz": pole["freq_mirror_hz"],
                      "damping_ratio": md.damping_ratio, "participation": md.participation})
    return {"scenario": scenario.name, "overrides": list(scenario.overrides),
            "stable": res.stable,
            "eigenvalues_dq": [[float(e.real), float(e.imag)] for e in res.eigenvalues],
            "critical_pole": stationary(res.critical()),
            "critical_oscillatory_pole": (stationary(osc) if osc is not None
                                          else None),
            "modes": modes,
            "operating_point": op.summary(), "notes": dict(scenario.notes)}
