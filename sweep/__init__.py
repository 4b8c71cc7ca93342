"""Virtual frequency sweep: the grey-box measurement of a device's Y(j w) (seed section
III-A).

Any device behind ``emt``'s seam against an ideal source at its grid-connected operating
point; two injections per perturbation frequency, ``Y = [I1 I2][U1 U2]^-1`` (seed eq.
TF_obtain) from the FFT of the measured stationary-frame space vectors. Never reads the
linearised model. Imports :mod:`emt` only (its time-domain runs), returns plain arrays
(:class:`sweep.result.SweepResult`).

Public API::

    run_sweep(scenario_or_rig, plan="seed", *, amplitude=0.01 (or "auto"), settle_s=None,
              workers=None, executor="local", scheduler=None, noise=0.0, seed=0,
              mirror=True, multitone=True, adaptive_step=True, ...,
              checks="default", baseline=None) -> SweepResult
              (.uncertainty: per-entry rms relative error, :mod:`sweep.uncertainty`)
    seed_plan(f1_hz), uniform_plan(df_hz, fmin_hz, fmax_hz, f1_hz), explicit_plan(spec, f1_hz),
    parse_freqs(spec) -> list[Fraction]
    Rig, as_rig(obj, overrides), scenario_rig(scenario, overrides)

Modules: :mod:`sweep.plan` (frequency plans), :mod:`sweep.specs` (the injection design's
types), :mod:`sweep.tone_groups` (collision-free packing of tones into runs),
:mod:`sweep.injection` (the run design), :mod:`sweep.extraction` (FFT bins, noise, eq.
TF_obtain), :mod:`sweep.rig` (device under test), :mod:`sweep.executor` (in-process,
process pool, Dask), :mod:`sweep.checkpoint` (JSON-lines checkpoint),
:mod:`sweep.uncertainty` (per-point error bars from the rig's own checks),
:mod:`sweep.background` (zero-injection baseline), :mod:`sweep.amplitude` (amplitude
design), :mod:`sweep.core` (:func:`run_sweep`), :mod:`sweep.result`, :mod:`sweep.errors`.
"""

from emt.lazy import lazy_exports

#: Public name -> submodule defining it. Imported on first use (PEP 562), so that
#: ``apsam --help`` does not pay for numba through :mod:`sweep.rig`. No public name equals a
#: submodule's name (the submodule attribute would shadow it once imported).
_EXPORTS = {
    "resolve_plan": "core", "run_sweep": "core",
    "InjectionDesign": "injection",
    "FrequencyPlan": "plan", "explicit_plan": "plan", "parse_freqs": "plan",
    "seed_plan": "plan", "uniform_plan": "plan",
    "Rig": "rig", "as_rig": "rig", "scenario_rig": "rig", "toy_rig": "rig",
    "SweepResult": "result",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
