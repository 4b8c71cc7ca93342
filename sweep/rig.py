"""The rig: a device under test behind an ideal source, as the sweep sees it.

Any device behind ``emt``'s seam (:mod:`emt.seam`) is a rig through :func:`scenario_rig`.

A :class:`Rig` bundles a *runner* (a picklable function with the signature of
``emt.simulate_device``: ``runner(device, t_end, *, dt, tones_hz, tone_phasors, t_record,
decimate, op)`` returning an object with ``t``, ``v_ab``, ``i_ab``) with the device it runs
and the few numbers the sweep needs (f1, the pu voltage base, steps, settling time). The
sweep never reads anything else of the device: in particular not its linearisation.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class Rig:
    """A device under test.

    Parameters
    ----------
    runner : callable
        ``runner(device, t_end, *, dt, tones_hz, tone_phasors, t_record, decimate, op)``;
        must be picklable (a module-level function) for the process pool and Dask.
    device : object
        First argument of ``runner`` (an ``emt`` scenario).
    f1_hz : float
        Fundamental frequency, Hz.
    v_base_v : float
        Voltage base of the amplitude in pu: rated space-vector peak, V.
    dt_s : float
        Default integration step, s.
    dt_max_s : float
        Largest step the device model tolerates, s (cap of the adaptive step).
    settle_s : float
        Default settling time before the FFT window, s.
    op : object, optional
        Operating point passed to every run (so it is solved once, not per run).
    meta : dict
        What the device is (scenario name, overrides, ...), copied to the output.
    step_cpu_s, tone_cpu_s : float
        CPU time of one integration step with one tone, and of each further tone, s: the
        executor's estimate of a sweep's cost (to run small sweeps in this process rather
        than a pool). A fixed, measured figure, so the choice does not depend on load.
    background : tuple of (float, complex)
        A distorted grid: ``(frequency Hz, space-vector phasor V)`` tones added to the
        source of every run (the scenario's ``[background]`` table); the sweep subtracts a
        zero-injection baseline (:mod:`sweep.background`).
    """

    runner: Callable[..., Any]
    device: Any
    f1_hz: float
    v_base_v: float
    dt_s: float
    dt_max_s: float
    settle_s: float
    op: Any = None
    meta: dict = dataclasses.field(default_factory=dict)
    step_cpu_s: float = 3e-7
    tone_cpu_s: float = 3e-9
    background: tuple[tuple[float, complex], ...] = ()

    def run(self, t_end: float, *, dt: float, tones_hz, tone_phasors, t_record: float = 0.0,
            decimate: int = 1):
        # a distorted grid: its tones are part of every run's source (the runners add any
        # list of tones to the ideal source, so no kernel knows of the background)
        bg_f = [f for f, _ in self.background]
        bg_a = [a for _, a in self.background]
        return self.runner(self.device, t_end, dt=dt, tones_hz=list(tones_hz) + bg_f,
                           tone_phasors=list(tone_phasors) + bg_a, t_record=t_record,
                           decimate=decimate, op=self.op)

    def warm_up(self) -> None:
        """A few steps with one tone, so any JIT compilation (or cache load) happens here
        and not inside the first task."""
        self.run(10 * self.dt_s, dt=self.dt_s, tones_hz=[self.f1_hz + 1.0],
                 tone_phasors=[1e-3 * self.v_base_v])


def scenario_rig(scenario, overrides: Sequence[str] = ()) -> Rig:
    """A :class:`Rig` around any device behind the seam: a scenario name, TOML path or an
    ``emt`` Scenario object, with ``group.field=value`` overrides.

    The rig reads only what the device's :meth:`emt.seam.Device.rig_info` says (f1, the
    voltage base, steps, settling time, cost figures); the operating point is solved once
    here and handed to every run. Nothing of the linearisation is used.
    """
    import emt

    if isinstance(scenario, (str, Path)):
        scenario = emt.load_scenario(str(scenario), overrides=tuple(overrides))
    elif overrides:
        scenario = scenario.with_overrides(overrides)
    info = emt.rig_info(scenario)
    op = emt.operating_point(scenario)
    # the DFIG's sweeps name their device "emt", as every file written before the seam does
    # (the scenario's meta adds "device": kind for any other device)
    meta = {"device": scenario.kind if scenario.kind != "dfig" else "emt", **scenario.meta()}
    bg = background_phasors(getattr(scenario, "background", ()), info.f1_hz, info.v_base_v)
    if bg:
        meta["background"] = [list(t) for t in scenario.background]
    return Rig(emt.simulate_device, scenario, info.f1_hz, info.v_base_v, info.dt_s,
               info.dt_max_s, info.settle_s, op, meta, info.step_cpu_s, info.tone_cpu_s, bg)


def background_phasors(tones, f1_hz: float, v_base_v: float) -> tuple[tuple[float, complex],
                                                                       ...]:
    """``(Hz, V phasor)`` tones of a scenario's background ``(frequency Hz, magnitude pu,
    phase deg)`` entries (:attr:`emt.scenario.Scenario.background`, frequencies signed in
    the stationary frame: a negative-sequence harmonic is a negative frequency)."""
    return tuple((float(f), complex(m * v_base_v * np.exp(1j * np.deg2rad(p))))
                 for f, m, p in tones)


def toy_rig(device=None) -> Rig:
    """The rig of the sweep tests' exact toy (:mod:`emt.devices.toy`), default parameters or
    those of a ``ToyDevice`` / ``ToyParams`` (a scenario of kind ``toy``, through the seam)."""
    from emt.devices.toy.model import ToyScenarioParams
    from emt.scenario import Scenario

    params = getattr(device, "params", device)
    sc = Scenario(name="toy", params=ToyScenarioParams(*(() if params is None else (params,))),
                  kind="toy")
    return scenario_rig(sc)


def as_rig(obj, overrides: Sequence[str] = ()) -> Rig:
    """A :class:`Rig` from a Rig, an ``emt`` scenario or a scenario name / TOML path."""
    if isinstance(obj, Rig):
        return obj
    return scenario_rig(obj, overrides)


def check_run(result, n_min: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, v_ab, i_ab)`` of a runner's result as arrays, checked for shape and finiteness.

    Raises
    ------
    RuntimeError
        If the run is too short or contains a non-finite value (e.g. it diverged).
    """
    if getattr(result, "diverged", False):
        raise RuntimeError(f"run diverged at t = {getattr(result, 't_stop', float('nan')):.6g}"
                           f" s (state {getattr(result, 'diverged_state', '?')})")
    t = np.asarray(result.t, dtype=float)
    v = np.asarray(result.v_ab, dtype=complex)
    i = np.asarray(result.i_ab, dtype=complex)
    if not (t.shape == v.shape == i.shape) or t.size < n_min:
        raise RuntimeError(f"run returned {t.size} samples, expected at least {n_min}")
    if not (np.isfinite(v).all() and np.isfinite(i).all()):
        raise RuntimeError("run returned non-finite waveforms (diverged?)")
    return t, v, i
