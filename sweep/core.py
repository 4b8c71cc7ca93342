"""The virtual frequency sweep: plan -> runs -> spectra -> Y_DFIG(j w) (seed III-A).

:func:`run_sweep` designs the runs (:mod:`sweep.injection`), takes the finished ones of a
checkpoint it resumes (:mod:`sweep.checkpoint`), executes the others
(:mod:`sweep.executor`), keeping each in the checkpoint as it finishes, and assembles the
MSD admittance with seed eq. TF_obtain (:mod:`sweep.extraction`); each step is a function
here (``_settings``, ``_fingerprint``, ``_resumed``, ``_execute``, ``_assemble``,
``_meta``).
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

import numpy as np

from . import checkpoint as ckpt
from .errors import InputError
from .executor import execute
from .injection import InjectionDesign, SweepDesign, add_noise, assemble, design_sweep
from .plan import FrequencyPlan, explicit_plan, make_plan, seed_plan
from .result import SweepResult
from .rig import Rig, as_rig


def resolve_plan(plan, f1_hz: float) -> FrequencyPlan:
    """A :class:`FrequencyPlan` from a plan, ``"seed"``, a ``--freqs`` spec string or a
    sequence of frequencies (Hz), checked against the rig's f1."""
    f1 = Fraction(repr(float(f1_hz)))
    if isinstance(plan, FrequencyPlan):
        if plan.f1_hz != f1:
            raise InputError(f"plan is for f1 = {plan.f1_hz} Hz but the device runs at "
                             f"{f1} Hz")
        return plan
    if isinstance(plan, str):
        return seed_plan(f1) if plan == "seed" else explicit_plan(plan, f1)
    return make_plan(list(plan), f1, "explicit")


def _spectra_of(record: dict, spec) -> tuple[np.ndarray, np.ndarray]:
    """A run record's spectra as arrays in the order of ``spec.bin_k`` (the checkpoint's
    fingerprint already ties the record to this run; the bin count is checked)."""
    v = np.array(record["v"], dtype=float)
    i = np.array(record["i"], dtype=float)
    n = len(spec.bin_k)
    if v.shape != (n, 2) or i.shape != (n, 2) or len(record.get("bins_hz", ())) != n:
        raise InputError(f"run {spec.index}: its record holds {len(v)} bins, the run "
                         f"keeps {n}")
    return v[:, 0] + 1j * v[:, 1], i[:, 0] + 1j * i[:, 1]


def run_sweep(scenario_or_runner, plan="seed", *, amplitude: float = 0.01,
              settle_s: float | None = None, workers: int | None = None,
              executor: str = "local", scheduler=None, noise: float = 0.0, seed: int = 0,
              mirror: bool = True, multitone: bool = True, adaptive_step: bool = True,
              max_tones: int = 96, points_per_cycle: float = 40.0,
              overrides: Sequence[str] = (), checkpoint=None, resume: bool = False,
              quiet: bool = True, in_process: bool | None = None) -> SweepResult:
    """Measure the MSD admittance of a device by a virtual frequency sweep.

    Parameters
    ----------
    scenario_or_runner : Rig, emt Scenario, or scenario name / TOML path
        The device under test (see :func:`sweep.rig.as_rig`).
    plan : FrequencyPlan, "seed", str or sequence
        The frequencies (see :func:`resolve_plan`).
    amplitude : float
        Tone amplitude, pu of rated voltage (default 0.01).
    settle_s : float, optional
        Settling time before the FFT window, s (default: the device's).
    workers : int, optional
        Local processes (default all cores; 1 = in this process).
    executor : {"local", "dask"}
    scheduler : str or distributed.Client, optional
        Dask scheduler (``executor="dask"``).
    noise : float
        Relative measurement noise on the spectra (0: none), see
        :func:`sweep.injection.add_noise`.
    seed : int
        Seed of the noise.
    mirror, multitone, adaptive_step : bool
        Run-saving tricks (:mod:`sweep.injection`).
    max_tones : int
        Most perturbation frequencies per multitone run.
    points_per_cycle : float
        Steps per period of a run's highest frequency (``adaptive_step``).
    overrides : sequence of str
        ``group.field=value`` for a scenario given by name.
    checkpoint : path-like, optional
        Checkpoint file (one JSON line per finished run); None keeps results in memory.
    resume : bool
        Continue from ``checkpoint`` without recomputing its finished runs.
    quiet : bool
        No progress bar.
    in_process : bool, optional
        Local executor: force this process (True) or a pool (False); default: whichever
        the estimated cost says is faster (:func:`sweep.executor.execute`).

    Returns
    -------
    SweepResult
        MSD admittance (S) at the plan's frequencies whose runs succeeded; ``meta`` lists
        the settings, the runs' steps and windows, and any failed frequencies.
    """
    rig: Rig = as_rig(scenario_or_runner, overrides)
    fplan, design = _settings(rig, plan, amplitude=amplitude, settle_s=settle_s,
                              mirror=mirror, multitone=multitone,
                              adaptive_step=adaptive_step, max_tones=max_tones,
                              points_per_cycle=points_per_cycle)
    if not (np.isfinite(noise) and noise >= 0):
        raise InputError(f"--noise must be >= 0, got {noise}")
    sd = design_sweep(fplan, design, dt_s=rig.dt_s, dt_max_s=rig.dt_max_s)
    fp = _fingerprint(rig, fplan, sd)
    records = _resumed(checkpoint, fp) if resume else {}
    failures = _execute(rig, sd, records, checkpoint, fp, fplan, resume=resume, quiet=quiet,
                        workers=workers, executor=executor, scheduler=scheduler,
                        in_process=in_process)
    ok, mat, ill, failed = _assemble(sd, records, failures, noise=noise, seed=seed)
    meta = _meta(rig, design, fplan, sd, ill, failed, noise=noise, seed=seed)
    return SweepResult(fplan.freq_hz[ok], mat[ok], f1_hz=rig.f1_hz, meta=meta)


def _settings(rig: Rig, plan, *, amplitude, settle_s, mirror, multitone, adaptive_step,
              max_tones, points_per_cycle) -> tuple[FrequencyPlan, InjectionDesign]:
    """The plan and the injection settings of a sweep on ``rig``."""
    fplan = resolve_plan(plan, rig.f1_hz)
    design = InjectionDesign(amplitude_pu=float(amplitude),
                             settle_s=float(rig.settle_s if settle_s is None else settle_s),
                             mirror=mirror, multitone=multitone, adaptive_step=adaptive_step,
                             max_tones=max_tones, points_per_cycle=points_per_cycle)
    return fplan, design


def _fingerprint(rig: Rig, fplan: FrequencyPlan, sd: SweepDesign) -> str:
    """Checkpoint fingerprint of the sweep: device, plan, voltage base and every run."""
    settings = {"device": rig.meta, "plan": fplan.to_meta(),
                "plan_freqs": [str(f) for f in fplan.freqs], "v_base_v": rig.v_base_v,
                "runs": [r.key() for r in sd.runs]}
    return ckpt.fingerprint(settings)


def _resumed(checkpoint, fp: str) -> dict[int, dict]:
    """The finished runs of ``checkpoint`` (none if there is no such file)."""
    if checkpoint is None or not Path(checkpoint).exists():
        return {}
    return {k: r for k, r in ckpt.load(checkpoint, fp).items() if r.get("status") == "ok"}


class _NoBar:
    """Stands in for tqdm's bar when the sweep is quiet (and spares importing it)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def update(self, n: int = 1) -> None:
        pass


def _progress(total: int, initial: int, quiet: bool):
    if quiet:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc="sweep", unit="run", file=sys.stderr)


def _execute(rig: Rig, sd: SweepDesign, records: dict[int, dict], checkpoint, fp: str,
             fplan: FrequencyPlan, *, resume: bool, quiet: bool, **run_kw) -> dict[int, dict]:
    """Run what ``records`` lacks, adding each finished run to ``records`` (and to the
    checkpoint); returns the failed runs' records by index. ``run_kw`` goes to
    :func:`sweep.executor.execute`."""
    todo = [r for r in sd.runs if r.index not in records]
    writer = (ckpt.Checkpoint(checkpoint, fp, {"device": rig.meta, "plan": fplan.to_meta()},
                              resume=resume) if checkpoint is not None else None)
    failures: dict[int, dict] = {}
    try:
        with _progress(len(sd.runs), len(sd.runs) - len(todo), quiet) as bar:
            if todo:
                for rec in execute(rig, todo, **run_kw):
                    if writer is not None:
                        writer.append(rec)
                    if rec["status"] == "ok":
                        records[rec["index"]] = rec
                    else:
                        failures[rec["index"]] = rec
                    bar.update(1)
    finally:
        if writer is not None:
            writer.close()
    return failures


def _assemble(sd: SweepDesign, records: dict[int, dict], failures: dict[int, dict], *,
              noise: float, seed: int) -> tuple[np.ndarray, np.ndarray, list, list]:
    """``(ok, matrix, ill-conditioned, failed frequencies)`` from the runs' records."""
    spectra = {k: _spectra_of(r, sd.runs[k]) for k, r in records.items()}
    if noise > 0:
        spectra = add_noise(spectra, float(noise), int(seed))
    ok, mat, ill = assemble(sd, spectra)
    fplan = sd.plan
    failed = []
    for k in np.flatnonzero(~ok):
        _, ra, rb, _ = sd.sources[k]
        errs = [e for r in (ra, rb) for e in failures.get(r, {}).get("errors", [])]
        failed.append({"freq_hz": str(fplan.freqs[k]), "runs": [ra, rb], "errors": errs})
    if failed:
        warnings.warn(f"{len(failed)} of {len(fplan)} frequencies failed (first: "
                      f"{failed[0]['freq_hz']} Hz: {failed[0]['errors'][:1]})", stacklevel=3)
    return ok, mat, ill, failed


def _meta(rig: Rig, design: InjectionDesign, fplan: FrequencyPlan, sd: SweepDesign,
          ill: list, failed: list, *, noise: float, seed: int) -> dict:
    """The sweep's ``meta``: settings, runs, noise, ill-conditioned and failed points."""
    return {
        "source": "apsam sweep",
        **rig.meta,
        "amplitude_pu": design.amplitude_pu,
        "settle_s": design.settle_s,
        "plan": fplan.to_meta(),
        "tricks": {"mirror": design.mirror, "multitone": design.multitone,
                   "adaptive_step": design.adaptive_step, "max_tones": design.max_tones,
                   "points_per_cycle": design.points_per_cycle},
        "runs": sd.to_meta(),
        "v_base_v": rig.v_base_v,
        "noise": {"rel": float(noise), "seed": int(seed),
                  "where": "added to the kept FFT bins of v_ab and i_ab of every run"},
        "ill_conditioned": ill,
        "failed": failed,
    }
