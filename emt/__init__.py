"""Averaged EMT model of a grid-tied DFIG (numba kernel), its operating point, events and
linearisation.

Public API (used by :mod:`sweep` and the command line)::

    load_scenario, list_scenarios, Scenario
    operating_point(scenario) -> OperatingPoint
    simulate(scenario, t_end, *, dt=None, events=(), decimate=None) -> SimResult
    simulate_device(scenario, t_end, *, dt, tones_hz, tone_phasors, t_record=0.0,
                    decimate=1, op=None) -> DeviceRun
    device_admittance(scenario, freq_hz) -> apsam.response.FrequencyResponse
    closed_loop_eigen(scenario) -> EigenResult
    grid_impedance(scenario) -> apsam.grid.SeriesRLC
    ParameterStep, VoltageDip, parse_event
    parse_freqs(spec) -> ndarray (Hz; "5,55.5,-300" or "start:stop:step", exact decimals)
    parse_freqs_exact(spec) -> list[Fraction] (the same frequencies, exact)
"""

from apsam.lazy import lazy_exports

#: Public name -> submodule defining it. Imported on first use (PEP 562), so that
#: ``apsam --help`` or ``apsam assess`` do not pay for numba and scipy.optimize.
_EXPORTS = {
    "ParameterStep": "events", "VoltageDip": "events", "parse_event": "events",
    "EigenResult": "linearize", "StateSpace": "linearize",
    "closed_loop_eigen": "linearize", "device_admittance": "linearize",
    "device_state_space": "linearize", "grid_impedance": "linearize",
    "linearize_report": "linearize",
    "OperatingPoint": "equilibrium", "operating_point": "equilibrium",
    "Scenario": "scenario", "list_scenarios": "scenario", "load_scenario": "scenario",
    "DeviceRun": "simulation", "SimResult": "simulation", "simulate": "simulation",
    "simulate_device": "simulation",
    "parse_freqs": "freqs", "parse_freqs_exact": "freqs",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
