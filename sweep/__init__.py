"""Virtual frequency sweep: the grey-box measurement of Y_DFIG(j w) (seed section III-A).

The DFIG alone (or any device with a runner of ``emt.simulate_device``'s signature) against
an ideal source at its grid-connected operating point; two injections per perturbation
frequency, ``Y = [I1 I2][U1 U2]^-1`` (seed eq. TF_obtain) from the FFT of the measured
stationary-frame space vectors. Never reads the linearised model.

Public API::

    run_sweep(scenario_or_runner, plan="seed", *, amplitude=0.01, settle_s=None,
              workers=None, executor="local", scheduler=None, noise=0.0, seed=0,
              mirror=True, multitone=True, adaptive_step=True, ...) -> FrequencyResponse
    seed_plan(f1_hz), uniform_plan(df_hz, fmin_hz, fmax_hz, f1_hz), explicit_plan(spec, f1_hz),
    parse_freqs(spec) -> list[Fraction]
    Rig, as_rig(obj, overrides), emt_rig(scenario, overrides), toy_rig(device)

Modules: :mod:`sweep.plan` (frequency plans), :mod:`sweep.injection` (run design, FFT
extraction, TF_obtain), :mod:`sweep.rig` (device under test), :mod:`sweep.executor`
(in-process, process pool, Dask), :mod:`sweep.checkpoint` (JSON-lines checkpoint),
:mod:`sweep.core` (:func:`run_sweep`), :mod:`sweep.toy` (exact test device),
:mod:`sweep.cli` (``apsam sweep``).
"""

from .core import resolve_plan, run_sweep
from .injection import InjectionDesign
from .plan import FrequencyPlan, explicit_plan, parse_freqs, seed_plan, uniform_plan
from .rig import Rig, as_rig, emt_rig, toy_rig

__all__ = [
    "FrequencyPlan",
    "InjectionDesign",
    "Rig",
    "as_rig",
    "emt_rig",
    "explicit_plan",
    "parse_freqs",
    "resolve_plan",
    "run_sweep",
    "seed_plan",
    "toy_rig",
    "uniform_plan",
]
