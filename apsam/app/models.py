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
from apsam.synthetic import admittance_msd


def device_admittance(scenario, freq_hz, op=None) -> FrequencyResponse:
    """The exact (linearised) device admittance in the MSD at ``freq_hz`` (Hz), siemens:
    :func:`apsam.synthetic.admittance_msd` of :func:`emt.device_state_space`.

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
    """A sweep's :class:`sweep.result.SweepResult` as a FrequencyResponse."""
    return FrequencyResponse(result.freq_hz, result.matrix, f1_hz=result.f1_hz,
                             kind=result.kind, meta=dict(result.meta))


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


def linearize_report(scenario, op=None) -> dict:
    """The JSON object of ``apsam linearize``."""
    import emt

    op = emt.operating_point(scenario) if op is None else op
    res = emt.closed_loop_eigen(scenario, op)
    f1 = res.f1_hz
    osc = res.critical_oscillatory()
    modes = []
    for md in res.modes:
        pole = stationary_pole(md, f1)
        modes.append({"real": md.eigenvalue.real, "imag_dq": md.eigenvalue.imag,
                      "freq_dq_hz": pole["freq_dq_hz"], "freq_hz": pole["freq_hz"],
                      "freq_mirror_hz": pole["freq_mirror_hz"],
                      "damping_ratio": md.damping_ratio, "participation": md.participation})
    return {"scenario": scenario.name, "overrides": list(scenario.overrides),
            "stable": res.stable,
            "eigenvalues_dq": [[float(e.real), float(e.imag)] for e in res.eigenvalues],
            "critical_pole": stationary_pole(res.critical(), f1),
            "critical_oscillatory_pole": (stationary_pole(osc, f1) if osc is not None
                                          else None),
            "modes": modes,
            "operating_point": op.summary(), "notes": dict(scenario.notes)}
