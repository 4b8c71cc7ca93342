"""Models: converter devices behind one seam (the DFIG first, the sweep tests' exact toy,
a grid-following 2-level VSC), their networks, parameters and scenarios, operating points,
numba kernels for time-domain runs, linearisation and modal identification of waveforms.

Imports neither :mod:`sweep` nor :mod:`apsam`. Public API (lazy: numba loads on first run)::

    load_scenario(name_or_path, overrides=()) -> Scenario     list_scenarios()
    operating_point(scenario)             rig_info(scenario) -> RigInfo
    simulate(scenario, t_end, *, dt=None, events=(), decimate=None) -> result
    simulate_device(scenario, t_end, *, dt, tones_hz, tone_phasors, t_record=0.0,
                    decimate=1, op=None) -> TerminalRun   (the sweep rig's runner)
    closed_loop_eigen(scenario) -> EigenResult   device_state_space(scenario) -> StateSpace
    grid_branch(scenario) -> SeriesBranch     device(kind) -> Device
    ParameterStep, VoltageDip, parse_event(text, scenario=None) (events of a run)
    parse_freqs(spec) -> ndarray (Hz)     parse_freqs_exact(spec) -> list[Fraction]

Layout: :mod:`emt.seam` (the device protocol and registry), :mod:`emt.network`,
:mod:`emt.parameters`, :mod:`emt.scenario`, :mod:`emt.runs`, :mod:`emt.linearize`,
:mod:`emt.stepping` (shared kernel pieces), :mod:`emt.recording`, :mod:`emt.modal`,
:mod:`emt.freqs`, and one sub-package per device in :mod:`emt.devices`.
"""

from emt.lazy import lazy_exports

#: Public name -> submodule defining it. Imported on first use (PEP 562), so that
#: ``apsam --help`` or ``apsam assess`` do not pay for numba and scipy.optimize.
_EXPORTS = {
    "InputError": "errors",
    "ParameterStep": "events", "VoltageDip": "events", "parse_event": "events",
    "EigenResult": "linearize", "Mode": "linearize",
    "closed_loop_eigen": "linearize", "device_state_space": "linearize",
    "Device": "seam", "RigInfo": "seam", "StateSpace": "seam", "TerminalRun": "seam",
    "device": "seam",
    "SeriesBranch": "network",
    "grid_branch": "runs", "operating_point": "runs", "rig_info": "runs", "simulate": "runs",
    "simulate_device": "runs", "simulate_stream": "runs", "estimate_record": "runs",
    "Scenario": "scenario", "list_scenarios": "scenario", "load_scenario": "scenario",
    "parse_freqs": "freqs", "parse_freqs_exact": "freqs",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
