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
    adaptive_sweep(scenario_or_runner, *, tol_sigma=0.01, tol_omega=0.2, max_points=None,
                   grid=None, fmin_hz="-1000", fmax_hz="1000", ...) -> FrequencyResponse
    run_study(scenario, axes, out_dir, *, overrides=(), ...) -> list[dict]

Modules: :mod:`sweep.plan` (frequency plans), :mod:`sweep.injection` (run design, FFT
extraction, TF_obtain), :mod:`sweep.rig` (device under test), :mod:`sweep.executor`
(in-process, process pool, Dask), :mod:`sweep.checkpoint` (JSON-lines checkpoint),
:mod:`sweep.core` (:func:`run_sweep`), :mod:`sweep.adaptive` (:func:`adaptive_sweep`),
:mod:`sweep.study` (:func:`run_study`), :mod:`sweep.toy` (exact test device),
:mod:`sweep.cli` (``apsam sweep``), :mod:`sweep.cli_study` (``apsam study``).
"""

from apsam.lazy import lazy_exports

#: Public name -> submodule defining it. Imported on first use (PEP 562), so that
#: ``apsam --help`` does not pay for numba through :mod:`sweep.rig`. No public name equals a
#: submodule's name (the submodule attribute would shadow it once imported).
_EXPORTS = {
    "adaptive_sweep": "adaptive",
    "resolve_plan": "core", "run_sweep": "core",
    "InjectionDesign": "injection",
    "FrequencyPlan": "plan", "explicit_plan": "plan", "parse_freqs": "plan",
    "seed_plan": "plan", "uniform_plan": "plan",
    "Rig": "rig", "as_rig": "rig", "emt_rig": "rig", "toy_rig": "rig",
    "run_study": "study",
}

__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
