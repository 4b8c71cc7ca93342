"""Time-domain runs and operating points of any device, through the seam.

These are the functions the sweep and the application call; each hands the scenario's
parameters to its device (:class:`emt.seam.Device`) and adds the scenario's provenance to
the result. They are module-level functions of a scenario, so they pickle for the sweep's
worker processes.
"""

from __future__ import annotations

import dataclasses

from . import seam
from .errors import InputError


def _device_and_params(scenario):
    """``(device, params)`` of a Scenario, or of a bare DFIG parameter set."""
    params = getattr(scenario, "params", None)
    if params is None:  # parameters without a scenario: the DFIG's, as before the seam
        return seam.device(seam.DEFAULT_KIND), scenario
    return scenario.device, params


def operating_point(scenario):
    """The solved grid-connected equilibrium (the device's own operating-point object)."""
    device, params = _device_and_params(scenario)
    return device.operating_point(params)


def rig_info(scenario) -> seam.RigInfo:
    """What the sweep rig needs of the scenario's device (:class:`emt.seam.RigInfo`)."""
    device, params = _device_and_params(scenario)
    return device.rig_info(params)


def grid_branch(scenario):
    """The series branch from the terminal to the infinite bus
    (:class:`emt.network.SeriesBranch`, SI)."""
    device, params = _device_and_params(scenario)
    return device.network(params)


def simulate(scenario, t_end: float, **kwargs):
    """Grid-connected run from the operating point (see the device's ``simulate``; for the
    DFIG :func:`emt.devices.dfig.simulation.simulate`)."""
    device, params = _device_and_params(scenario)
    result = device.simulate(params, t_end, **kwargs)
    meta = getattr(scenario, "meta", None)
    if callable(meta) and dataclasses.is_dataclass(result):
        result = dataclasses.replace(result, meta={**meta(), **dict(result.meta)})
    return result


def simulate_device(scenario, t_end: float, **kwargs) -> seam.TerminalRun:
    """The device alone against an ideal source at its operating point's terminal voltage
    plus tones (the sweep rig's runner; see :meth:`emt.seam.Device.run_terminal`)."""
    device, params = _device_and_params(scenario)
    return device.run_terminal(params, t_end, **kwargs)


def _dfig_only(scenario, what: str):
    device, _ = _device_and_params(scenario)
    if device.kind != "dfig":
        raise InputError(f"{what} is implemented for the DFIG only, not for device "
                         f"{device.kind!r}")


def simulate_stream(scenario, t_end: float, sink, **kwargs):
    """A run of any length in bounded memory (DFIG; :mod:`emt.devices.dfig.simulation`)."""
    _dfig_only(scenario, "a streamed (chunked) run")
    from .devices.dfig.simulation import simulate_stream as run

    return run(scenario, t_end, sink, **kwargs)


def estimate_record(scenario, t_end: float, **kwargs):
    """Size of a run's record before it starts (DFIG; see :func:`simulate_stream`)."""
    _dfig_only(scenario, "a record estimate")
    from .devices.dfig.simulation import estimate_record as est

    return est(scenario, t_end, **kwargs)
