"""The virtual frequency sweep: plan -> runs -> spectra -> Y_DFIG(j w) (seed III-A).

:func:`run_sweep` designs the runs (:mod:`sweep.injection`), takes the finished ones of a
checkpoint it resumes (:mod:`sweep.checkpoint`), executes the others
(:mod:`sweep.executor`), keeping each in the checkpoint as it finishes, and assembles the
MSD admittance with seed eq. TF_obtain (:mod:`sweep.extraction`), with the error bars of
its checks (:mod:`sweep.uncertainty`) and a background's baseline subtracted
(:mod:`sweep.background`); each step is a function here (``_amplitude_mode``, ``_design``,
``_measure``, ``_execute``, ``_assemble``, ``_meta``).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import warnings
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

import numpy as np

from . import checkpoint as ckpt
from .amplitude import design_amplitudes
from .background import baseline_runs, subtract
from .errors import InputError
from .executor import execute
from .injection import InjectionDesign, SweepDesign, add_noise, assemble, design_sweep
from .plan import FrequencyPlan, explicit_plan, make_plan, seed_plan
from .result import SweepResult
from .rig import Rig, as_rig
from .settling import TARGET as SETTLE_TARGET
from .settling import settle_by_windows
from .specs import RunSpec
from .uncertainty import BUDGETS, CHECKS, CheckPlan, estimate, plan_checks, resolve_checks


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
              quiet: bool = True, in_process: bool | None = None,
              checks="default", baseline: bool | None = None,
              avoid_background: bool | None = None, amplitude_max: float = 0.05,
              linear_target: float = 1e-3, check_budget: float | None = None,
              settle_target: float = SETTLE_TARGET) -> SweepResult:
    """Measure the MSD admittance of a device by a virtual frequency sweep.

    Parameters
    ----------
    scenario_or_runner : Rig, emt Scenario, or scenario name / TOML path
        The device under test (:func:`sweep.rig.as_rig`; ``overrides``, a sequence of
        ``group.field=value``, for a scenario given by name).
    plan : FrequencyPlan, "seed", str or sequence
        The frequencies (see :func:`resolve_plan`).
    amplitude : float or "auto"
        Tone amplitude, pu of rated voltage (default 0.01), shared by a run's tones;
        ``"auto"``: per run pair and axis by the linearity check (:mod:`sweep.amplitude`),
        from ``amplitude_max`` (pu, default 0.05) down to a column error below
        ``linear_target`` (default 1e-3); adds the amplitude check; no checkpoint, no background.
    settle_s, settle_target : float or "auto", float
        Settling time before the FFT window, s (default: the device's); ``"auto"``: longer
        where the windows check sees more than ``settle_target`` (1e-4) (:mod:`sweep.settling`).
    workers, executor, scheduler, in_process
        Where the runs execute (:func:`sweep.executor.execute`): ``workers`` local processes
        (default all cores), or ``executor="dask"`` on ``scheduler``.
    noise, seed : float, int
        Relative noise on the spectra (0: none) and its seed (:func:`add_noise`).
    mirror, multitone, adaptive_step, max_tones, points_per_cycle
        Run-saving tricks and their limits (:class:`InjectionDesign`).
    checkpoint, resume, quiet
        Checkpoint file (a JSON line per finished run; None: in memory), continued without
        recomputing its finished runs; no progress bar.
    checks, check_budget
        The rig's own checks behind the error bars (:mod:`sweep.uncertainty`: a preset of
        its ``PRESETS``, names of its ``CHECKS`` or None; they never change the matrix); the
        largest share of the main runs' simulated seconds the repeats add (default: the
        preset's ``BUDGETS``, else no limit).
    baseline : bool, optional
        Subtract a zero-injection baseline run per time grid of the runs at their bins
        (:mod:`sweep.background`); default: when the rig has a background.
    avoid_background : bool, optional
        Pack the tones clear of the background's dq offsets, every window holding whole
        periods of it (:attr:`InjectionDesign.avoid_hz`, ``periodic_hz``; more runs, longer
        windows); default: as ``baseline``.

    Returns
    -------
    SweepResult
        MSD admittance (S) where the runs succeeded; ``uncertainty`` the rms relative error
        of every entry (None without checks); ``meta`` settings, runs, failures, checks.
    """
    rig: Rig = as_rig(scenario_or_runner, overrides)
    auto, amplitude, checks = _amplitude_mode(rig, amplitude, checks, checkpoint, amplitude_max,
                                              baseline)
    settle_auto, settle_s, checks = _settle_mode(rig, settle_s, checks, baseline, settle_target)
    fplan, design, sd, baseline = _design(
        rig, plan, baseline, avoid_background, noise, amplitude=amplitude, settle_s=settle_s,
        mirror=mirror, multitone=multitone, adaptive_step=adaptive_step, max_tones=max_tones,
        points_per_cycle=points_per_cycle)
    run_kw = dict(workers=workers, executor=executor, scheduler=scheduler, in_process=in_process)
    sd, cplan, runs, of, records, failures, amp_design, settle_design = _measure(
        rig, fplan, sd, checks, auto=auto, target=linear_target, budget=check_budget,
        baseline=baseline, checkpoint=checkpoint, resume=resume, quiet=quiet, run_kw=run_kw,
        settle_target=settle_target if settle_auto else None)
    # the warnings of subtract, _assemble and estimate name the caller's line: called here
    measured = {r.index: r for r in cplan.all_runs}
    records, bg = subtract(records, measured, of) if baseline else (records, None)
    main = {k: r for k, r in records.items() if k < len(sd.runs)}
    ok, mat, ill, failed = _assemble(sd, main, failures, noise=noise, seed=seed)
    meta = _meta(rig, design, fplan, sd, ill, failed, noise=noise, seed=seed, baseline=baseline,
                 bg=bg, baselines=runs[len(measured):], amp_design=amp_design,
                 settle_design=settle_design)
    u = _bars(cplan, sd, main, records, mat, ok, meta, noise=noise, seed=seed)
    return SweepResult(fplan.freq_hz[ok], mat[ok], f1_hz=rig.f1_hz, meta=meta, uncertainty=u)


def _bars(cplan: CheckPlan, sd: SweepDesign, main: dict, records: dict, mat: np.ndarray,
          ok: np.ndarray, meta: dict, *, noise: float, seed: int) -> np.ndarray | None:
    """The checks' per-point bars (None without checks), their summary into ``meta``: from
    the noise-free matrix (the seeded noise is a check's, ``conditioning``)."""
    if not cplan.checks:
        return None
    clean = mat if noise == 0 else _assemble(sd, main, {}, noise=0.0, seed=seed)[1]
    u, meta["uncertainty"] = estimate(cplan, records, clean, ok, noise=float(noise))
    return u


def _amplitude_mode(rig: Rig, amplitude, checks, checkpoint, amplitude_max: float,
                    baseline=None):
    """``(auto, amplitude, checks)``: ``amplitude="auto"`` checked, starting at
    ``amplitude_max`` with the amplitude check added; a number passed through."""
    if not isinstance(amplitude, str):
        return False, amplitude, checks
    if amplitude != "auto":
        raise InputError(f"--amplitude must be a number or 'auto', got {amplitude!r}")
    if checkpoint is not None or rig.background or baseline:
        # the design rounds run outside the checkpointed executor, and a baseline's window
        # would have to follow each round's amplitudes: not built
        raise InputError("amplitude='auto' takes no checkpoint, no background and no "
                         "baseline (yet)")
    return True, amplitude_max, tuple(c for c in CHECKS
                                      if c in (*resolve_checks(checks), "amplitude"))


def _settle_mode(rig: Rig, settle_s, checks, baseline, target: float):
    """``(auto, settle_s, checks)``: ``settle_s="auto"`` checked, starting from the device's
    settling time with the ``windows`` check added; a number or None passed through."""
    if not isinstance(settle_s, str):
        return False, settle_s, checks
    if settle_s != "auto":
        raise InputError(f"--settle must be a number of seconds or 'auto', got {settle_s!r}")
    if not (math.isfinite(target) and target > 0):
        raise InputError(f"settle target must be > 0, got {target}")
    if baseline or rig.background:
        # a longer run would need its own zero-injection baseline: not built
        raise InputError("settle='auto' takes no background and no baseline (yet)")
    resolved = resolve_checks(checks)
    if "windows" in resolved:
        return True, None, checks  # a preset keeps its budget
    return True, None, tuple(c for c in CHECKS if c in (*resolved, "windows"))


def _design(rig: Rig, plan, baseline, avoid_background, noise,
            **settings) -> tuple[FrequencyPlan, InjectionDesign, SweepDesign, bool]:
    """``(plan, injection settings, main runs, baseline)`` of a sweep on ``rig``, the
    arguments checked; ``settings`` go to :func:`_settings`."""
    fplan, design = _settings(rig, plan, **settings)
    if baseline is None:
        baseline = bool(rig.background)
    if (baseline if avoid_background is None else avoid_background) and rig.background:
        design = dataclasses.replace(design, avoid_hz=background_offsets(rig),
                                     periodic_hz=tuple(f for f, _ in rig.background))
    if not (np.isfinite(noise) and noise >= 0):
        raise InputError(f"--noise must be >= 0, got {noise}")
    sd = design_sweep(fplan, design, dt_s=rig.dt_s, dt_max_s=rig.dt_max_s)
    return fplan, design, sd, baseline


def _measure(rig: Rig, fplan: FrequencyPlan, sd: SweepDesign, checks, *, auto: bool,
             target: float, budget, baseline, checkpoint, resume: bool, quiet: bool,
             run_kw: dict, settle_target: float | None = None):
    """The check runs and baselines of ``sd`` planned and every run executed; with
    ``settle_target``, the runs left above it measured again with longer settling times
    (:func:`sweep.settling.settle_by_windows`).

    Returns ``(design, check plan, runs, run -> its baseline, records, failures,
    amplitude design summary or None, settling summary or None)``; ``design`` is ``sd`` but
    for ``amplitude="auto"``, whose design measures the main runs as it chooses their
    amplitudes (:func:`_auto_amplitude`), and for longer settling times."""
    out = _measured(rig, fplan, sd, checks, auto=auto, target=target, budget=budget,
                    baseline=baseline, checkpoint=checkpoint, resume=resume, quiet=quiet,
                    run_kw=run_kw)
    if settle_target is None:
        return (*out, None)
    sd, cplan, runs, of, records, failures, amp_design = out
    cplan, records, failures, settled = settle_by_windows(
        rig, cplan, records, failures, target=settle_target, **run_kw)
    sd = dataclasses.replace(sd, runs=tuple(dataclasses.replace(r, windows=m.windows) for r, m
                                            in zip(cplan.design.runs, sd.runs, strict=True)))
    return sd, cplan, runs, of, records, failures, amp_design, settled


def _measured(rig: Rig, fplan: FrequencyPlan, sd: SweepDesign, checks, *, auto: bool,
              target: float, budget, baseline, checkpoint, resume: bool, quiet: bool,
              run_kw: dict):
    """:func:`_measure` but the settling."""
    if auto:
        sd, cplan, records, failures, amp_design = _auto_amplitude(
            rig, sd, checks, target=target, run_kw=run_kw)
        runs, of = _with_baselines(cplan.all_runs, baseline)
        return sd, cplan, runs, of, records, failures, amp_design
    if budget is None and isinstance(checks, str):
        budget = BUDGETS.get(checks)
    cplan = plan_checks(sd, checks, budget=budget)
    # the check runs follow the main ones (their indices too): without checks the runs,
    # hence the fingerprint and every record, are the sweep's as before checks existed
    runs, of = _with_baselines(cplan.all_runs, baseline)
    fp = _fingerprint(rig, fplan, runs)
    records = _resumed(checkpoint, fp) if resume else {}
    failures = _execute(rig, runs, records, checkpoint, fp, fplan, resume=resume,
                        quiet=quiet, **run_kw)
    return sd, cplan, runs, of, records, failures, None


def _with_baselines(runs: tuple[RunSpec, ...],
                    baseline) -> tuple[tuple[RunSpec, ...], dict[int, int]]:
    """``runs`` then their zero-injection baselines (if ``baseline``), and run index ->
    its baseline's index (:func:`sweep.background.baseline_runs`)."""
    if not baseline:
        return runs, {}
    bl, of = baseline_runs(runs, len(runs))
    return runs + tuple(bl), of


def _auto_amplitude(rig: Rig, sd: SweepDesign, checks, *, target: float, run_kw: dict):
    """``amplitude="auto"``: the amplitude design (:mod:`sweep.amplitude`) on the main runs
    (with the windows check's windows), then the other check runs at the chosen amplitudes.
    Returns ``(design, check plan, records, failures, summary)``."""
    checks = resolve_checks(checks)
    windowed = plan_checks(sd, [c for c in checks if c == "windows"]).design
    sd_a, recs, half, summary = design_amplitudes(rig, windowed, target=target, **run_kw)
    # the step repeats (from the chosen amplitudes) follow the main runs; the
    # half-amplitude repeats of the design's last round are renumbered after them
    rest = plan_checks(sd_a, [c for c in checks if c == "step"])
    n, m = len(sd_a.runs), len(rest.runs)
    halves = {k: dataclasses.replace(h, index=n + m + k) for k, h in half.items()}
    records = {k: r for k, r in recs.items() if k < n}
    for k, h in half.items():
        if h.index in recs:
            records[halves[k].index] = {**recs[h.index], "index": halves[k].index}
    cplan = CheckPlan(checks, sd_a, rest.runs + tuple(halves[k] for k in sorted(halves)),
                      {k: halves[k].index for k in halves}, rest.step)
    failures: dict[int, dict] = {}
    for rec in execute(rig, list(rest.runs), **run_kw):
        if rec["status"] == "ok":
            records[rec["index"]] = rec
        else:
            failures[rec["index"]] = rec
    for k in range(n):
        if k not in records:
            failures[k] = {"index": k, "status": "failed",
                           "errors": ["failed during the amplitude design"]}
    return sd_a, cplan, records, failures, summary


def background_offsets(rig: Rig) -> tuple[float, ...]:
    """The dq offsets (Hz) a distorted grid modulates the device's trajectory at: each
    background tone's ``|f_B - f1|`` and, to second order, their sums and differences (the
    products of two background tones are in the trajectory too)."""
    d = [f - rig.f1_hz for f, _ in rig.background]
    out = {abs(a) for a in d} | {abs(a + s * b) for a in d for b in d for s in (1, -1)}
    return tuple(sorted(x for x in out if x > 1e-9))


def _settings(rig: Rig, plan, *, amplitude, settle_s, mirror, multitone, adaptive_step,
              max_tones, points_per_cycle) -> tuple[FrequencyPlan, InjectionDesign]:
    """The plan and the injection settings of a sweep on ``rig``."""
    fplan = resolve_plan(plan, rig.f1_hz)
    design = InjectionDesign(amplitude_pu=float(amplitude),
                             settle_s=float(rig.settle_s if settle_s is None else settle_s),
                             mirror=mirror, multitone=multitone, adaptive_step=adaptive_step,
                             max_tones=max_tones, points_per_cycle=points_per_cycle)
    return fplan, design


def _fingerprint(rig: Rig, fplan: FrequencyPlan, runs: Sequence[RunSpec]) -> str:
    """Checkpoint fingerprint of the sweep: device, plan, voltage base and every run."""
    settings = {"device": rig.meta, "plan": fplan.to_meta(),
                "plan_freqs": [str(f) for f in fplan.freqs], "v_base_v": rig.v_base_v,
                "runs": [r.key() for r in runs]}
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


def _execute(rig: Rig, runs: Sequence[RunSpec], records: dict[int, dict], checkpoint,
             fp: str, fplan: FrequencyPlan, *, resume: bool, quiet: bool,
             **run_kw) -> dict[int, dict]:
    """Run what ``records`` lacks of ``runs``, adding each finished run to ``records`` (and
    to the checkpoint); returns the failed runs' records by index. ``run_kw`` goes to
    :func:`sweep.executor.execute`."""
    todo = [r for r in runs if r.index not in records]
    writer = (ckpt.Checkpoint(checkpoint, fp, {"device": rig.meta, "plan": fplan.to_meta()},
                              resume=resume) if checkpoint is not None else None)
    failures: dict[int, dict] = {}
    try:
        with _progress(len(runs), len(runs) - len(todo), quiet) as bar:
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
          ill: list, failed: list, *, noise: float, seed: int, baseline, bg: dict | None,
          baselines: Sequence[RunSpec], amp_design: dict | None,
          settle_design: dict | None = None) -> dict:
    """The sweep's ``meta``: settings, runs, noise, ill-conditioned and failed points, the
    background (its ``baselines`` run and ``bg``, their summary) and the amplitude design."""
    meta = {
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
    if bg is not None:
        bl_s = sum(r.t_end_s for r in baselines)
        bg.update(baseline_runs=len(baselines), baseline_simulated_s=bl_s,
                  relative=bl_s / sum(r.t_end_s for r in sd.runs))
    if rig.background or baseline:
        meta["background"] = {"tones": [[f, abs(a) / rig.v_base_v] for f, a in rig.background],
                              "subtracted": bool(baseline),
                              "avoided_hz": list(design.avoid_hz), **(bg or {})}
    if amp_design is not None:
        meta["amplitude_pu"] = "auto"
        meta["amplitude_design"] = amp_design
    if settle_design is not None:
        meta["settle_s"] = "auto"
        meta["settle_design"] = {"initial_s": design.settle_s, **settle_design}
    return meta
