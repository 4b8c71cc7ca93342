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
"""

from .events import ParameterStep, VoltageDip, parse_event
from .freqs import parse_freqs
from .linearize import (
    EigenResult,
    StateSpace,
    closed_loop_eigen,
    device_admittance,
    device_state_space,
    grid_impedance,
    linearize_report,
)
from .operating_point import OperatingPoint, operating_point
from .scenario import Scenario, list_scenarios, load_scenario
from .simulation import DeviceRun, SimResult, simulate, simulate_device

__all__ = [
    "DeviceRun",
    "EigenResult",
    "OperatingPoint",
    "ParameterStep",
    "Scenario",
    "SimResult",
    "StateSpace",
    "VoltageDip",
    "closed_loop_eigen",
    "device_admittance",
    "device_state_space",
    "grid_impedance",
    "linearize_report",
    "list_scenarios",
    "load_scenario",
    "operating_point",
    "parse_event",
    "parse_freqs",
    "simulate",
    "simulate_device",
]
