"""The rig: a device under test behind an ideal source, as the sweep sees it.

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

from apsam.errors import InputError


@dataclasses.dataclass(frozen=True)
class Rig:
    """A device under test.

    Parameters
    ----------
    runner : callable
        ``runner(device, t_end, *, dt, tones_hz, tone_phasors, t_record, decimate, op)``;
        must be picklable (a module-level function) for the process pool and Dask.
    device : object
        First argument of ``runner`` (an ``emt`` scenario, a :class:`sweep.toy.ToyDevice`).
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

    def run(self, t_end: float, *, dt: float, tones_hz, tone_phasors, t_record: float = 0.0,
            decimate: int = 1):
        return self.runner(self.device, t_end, dt=dt, tones_hz=list(tones_hz),
                           tone_phasors=list(tone_phasors), t_record=t_record,
                           decimate=decimate, op=self.op)

    def warm_up(self) -> None:
        """A few steps with one tone, so any JIT compilation (or cache load) happens here
        and not inside the first task."""
        self.run(10 * self.dt_s, dt=self.dt_s, tones_hz=[self.f1_hz + 1.0],
                 tone_phasors=[1e-3 * self.v_base_v])


def toy_rig(device=None, **meta) -> Rig:
    """A :class:`Rig` around :mod:`sweep.toy` (default toy parameters if ``device`` is
    None)."""
    from .toy import make_toy, simulate_toy

    dev = device if device is not None else make_toy()
    p = dev.params
    info = {"device": "toy", "toy_params": {k: (str(v) if isinstance(v, complex) else v)
                                             for k, v in dataclasses.asdict(p).items()}}
    info.update(meta)
    return Rig(simulate_toy, dev, p.f1_hz, p.v_rated_v, p.dt_s, p.dt_max_s, p.settle_s,
               None, info, TOY_STEP_CPU_S, TOY_TONE_CPU_S)


#: CPU s per step of the toy (one tone) and per further tone: 0.5 us and 0.11 us, measured
#: (min of 5 runs of 0.5 s at 20 us, 1 and 20 tones) on the project's 2-core machine.
TOY_STEP_CPU_S = 5e-7
TOY_TONE_CPU_S = 1.1e-7
#: The same for ``emt.simulate_device`` (rotating-phasor tones): 0.28 us and 3 ns.
EMT_STEP_CPU_S = 2.8e-7
EMT_TONE_CPU_S = 3e-9


#: Settling time of an EMT run before the FFT window, s. Measured on paper-sim, Krp = 0.15,
#: against the linearised admittance: 0.5 s leaves 1.6e-3 of ||Y|| near f1 (injection
#: transient of the slow loops), 1.0 s below 1e-3, 1.5 s 7e-5 (then the 1 % amplitude's
#: nonlinearity dominates). Multitone runs need the 1.5 s: their transients add up.
EMT_SETTLE_S = 1.5
#: Largest RK4 step ``emt.simulate_device`` accepts, s (its documented limit).
EMT_DT_MAX_S = 50e-6


def emt_rig(scenario, overrides: Sequence[str] = ()) -> Rig:
    """A :class:`Rig` around ``emt.simulate_device`` for a scenario (name, TOML path or an
    ``emt`` Scenario object) with ``group.field=value`` overrides.

    The rig reads only the scenario's fundamental (``machine.f_rated_hz``), rated voltage
    (``machine.v_rated_v``, line-line rms, so the space-vector peak is ``v sqrt(2/3)``)
    and solver step (``solver.dt_s``); the operating point is solved once here and handed
    to every run. Nothing of the linearisation is used.
    """
    import emt
    from emt.packing import bases

    if isinstance(scenario, (str, Path)):
        scenario = emt.load_scenario(str(scenario), overrides=tuple(overrides))
    elif overrides:
        scenario = scenario.with_overrides(overrides)
    params = scenario.params
    f1 = float(params.machine.f_rated_hz)
    v_base = bases(params).v_peak
    dt = float(params.solver.dt_s)
    op = emt.operating_point(scenario)
    meta = {"device": "emt", **scenario.meta()}
    # adaptive steps go up to emt's documented limit; on the paper scenarios the seed-plan
    # error did not change between 20 and 50 us (it is set by the settling transient and the
    # tones' nonlinearity, see EMT_SETTLE_S)
    return Rig(emt.simulate_device, scenario, f1, v_base, dt, max(dt, EMT_DT_MAX_S),
               EMT_SETTLE_S, op, meta, EMT_STEP_CPU_S, EMT_TONE_CPU_S)


#: Scenario name of the sweep's own toy device (:mod:`sweep.toy`), overrides ``toy.field=v``.
TOY_SCENARIO = "toy"


def toy_from_overrides(overrides: Sequence[str] = ()) -> Rig:
    """The toy rig with ``toy.field=value`` overrides of :class:`sweep.toy.ToyParams`.

    Raises
    ------
    InputError
        On a malformed override, an unknown field or a non-numeric value.
    """
    from .toy import ToyParams, make_toy

    fields = {f.name: f for f in dataclasses.fields(ToyParams)}
    changes = {}
    for item in overrides:
        key, sep, value = str(item).partition("=")
        group, dot, name = key.strip().partition(".")
        if not sep or not dot or group != "toy":
            raise InputError(f"--set {item!r}: expected toy.field=value for the toy scenario")
        if name not in fields:
            raise InputError(f"--set {item!r}: the toy has no parameter {name!r}")
        try:
            num = complex(value) if name == "i_ref_a" else float(value)
        except ValueError:
            raise InputError(f"--set {item!r}: {value!r} is not a number") from None
        changes[name] = num
    try:
        params = ToyParams(**changes)
    except (TypeError, ValueError) as exc:
        raise InputError(f"toy parameters: {exc}") from None
    return toy_rig(make_toy(params), scenario=TOY_SCENARIO, overrides=list(overrides))


def as_rig(obj, overrides: Sequence[str] = ()) -> Rig:
    """A :class:`Rig` from a Rig, a toy device, ``"toy"``, an ``emt`` scenario or a
    scenario name / TOML path."""
    from .toy import ToyDevice

    if isinstance(obj, Rig):
        return obj
    if isinstance(obj, ToyDevice):
        return toy_rig(obj)
    if isinstance(obj, str) and obj == TOY_SCENARIO:
        return toy_from_overrides(overrides)
    return emt_rig(obj, overrides)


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
