"""The settling time chosen by the ``windows`` check (``run_sweep(settle_s="auto")``).

A fixed settling time is a guess about the device under test: the injection transient of
each run must have decayed before its FFT window, and how fast it decays is the device's
(a grey box's) own. The ``windows`` check measures what is left of it in each run
(:func:`sweep.uncertainty.window_transient`): the relative error ``e`` at every point and
the ratio ``r`` by which the transient grows per window shift ``delta`` going earlier. A run
whose points carry more than ``target`` is measured again, with its check repeats, with the
settling time that decay predicts reaches the target: ``delta ln(e / target) / ln r`` more
(times :data:`MARGIN`; where no decay is seen, ``r <= MIN_DECAY``, the settling time is
doubled), for at most ``rounds`` rounds and up to ``max_factor`` times the initial settling
time. Only those runs grow longer; the matrix is then measured from the longer runs and the
``windows`` check's bars are those of the final runs.

Why it matters: the seed's DFIG has a real dq mode near -2 1/s; a run with tones within a
few hertz of f1 (a long window: 20 s for 0.05 Hz) still carries its transient after the
scenario's 1.5 s, 3.5e-4 of ||Y|| on a wind-farm turbine (1.7e-6 at 4.5 s). Elsewhere the
same device settles within 1.5 s, so a longer fixed settling time for every run would
spend simulated seconds where none are needed.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np

from .executor import execute
from .extraction import assemble
from .specs import RunSpec
from .uncertainty import MIN_DECAY, CheckPlan, window_transient

__all__ = ["MARGIN", "MAX_FACTOR", "ROUNDS", "TARGET", "settle_by_windows"]

#: Default transient left in a run's window, relative to the entry (the rig's accuracy on
#: the seed plan elsewhere: 1e-5 to 1e-4 of ||Y||).
TARGET = 1e-4
#: Longest settling time, as a multiple of the initial one.
MAX_FACTOR = 8.0
#: Most rounds of longer runs.
ROUNDS = 3
#: Factor on the predicted extra settling time (the decay is measured over two shifts and
#: extrapolated: a single mode's rate is assumed).
MARGIN = 1.25


def _spectra(rec: dict) -> tuple[np.ndarray, np.ndarray]:
    v = np.array(rec["v"], dtype=float)
    i = np.array(rec["i"], dtype=float)
    return v[:, 0] + 1j * v[:, 1], i[:, 0] + 1j * i[:, 1]


def needed_settle(cplan: CheckPlan, records: dict, target: float,
                  max_settle: dict[int, float]) -> dict[int, float]:
    """Main run index -> the settling time (s) it needs for ``target``, for the runs whose
    points' transient exceeds it and can still grow (below ``max_settle``)."""
    design = cplan.design
    n = len(design.runs)
    main = {k: _spectra(r) for k, r in records.items() if k < n}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the sweep's own assembly gives the warnings
        ok, y, _ = assemble(design, main)
    err, ratio = window_transient(design, records, y)
    need: dict[int, float] = {}
    for k, (_, ra, rb, _) in enumerate(design.sources):
        if not ok[k]:
            continue
        j = np.unravel_index(int(np.argmax(err[k])), err[k].shape)
        e, r = float(err[k][j]), float(ratio[k][j])
        if not e > target:
            continue
        for run in (ra, rb):
            spec = design.runs[run]
            if not spec.windows:
                continue
            delta = spec.windows[0] * spec.sample_s
            if math.isfinite(r) and r > MIN_DECAY:
                extra = MARGIN * delta * math.log(e / target) / math.log(r)
            else:
                extra = spec.settle_s  # no decay seen over the shifts: double
            s = min(spec.settle_s + max(extra, delta), max_settle[run])
            if s > spec.settle_s * (1.0 + 1e-9):
                need[run] = max(need.get(run, 0.0), s)
    return need


def _on_grid(settle_s: float, spec: RunSpec) -> float:
    """``settle_s`` up to a whole number of recorded samples (the window starts on one)."""
    return math.ceil(settle_s / spec.sample_s - 1e-9) * spec.sample_s


def settle_by_windows(rig, cplan: CheckPlan, records: dict, failures: dict, *,
                      target: float = TARGET, max_factor: float = MAX_FACTOR,
                      rounds: int = ROUNDS, **run_kw) -> tuple[CheckPlan, dict, dict, dict]:
    """Measure again, with longer settling times, the runs of a finished sweep whose
    transient exceeds ``target`` (module docstring).

    Parameters
    ----------
    rig : Rig
    cplan : CheckPlan
        The sweep's check plan (its design with the ``windows`` check's windows).
    records, failures : dict
        Run index -> record of the finished / failed runs (updated in place).
    target : float
        Relative transient a run may keep.
    max_factor : float
        Longest settling time, as a multiple of each run's initial one.
    rounds : int
        Most rounds of longer runs.
    run_kw
        To :func:`sweep.executor.execute`.

    Returns
    -------
    cplan : CheckPlan
        With the longer runs (main runs and their check repeats).
    records, failures : dict
        As given, the longer runs' records in place of the shorter ones (a longer run
        that fails keeps the shorter run's record; it is listed).
    summary : dict
        ``target``, per round the runs measured again and their settling times, the runs
        left above the target, the simulated seconds added and their share (JSON-ready).
    """
    design = cplan.design
    max_settle = {r.index: max_factor * r.settle_s for r in design.runs}
    repeats: dict[int, list[int]] = {}
    for table in (cplan.amplitude, cplan.step):
        for k, idx in table.items():
            repeats.setdefault(k, []).append(idx)
    checks = {r.index: r for r in cplan.runs}
    base_s = sum(r.t_end_s for r in cplan.all_runs)
    history, kept, added = [], [], 0.0
    for rnd in range(rounds):
        need = needed_settle(cplan, records, target, max_settle)
        if not need:
            break
        runs = list(design.runs)
        specs: list[RunSpec] = []
        for k, s in sorted(need.items()):
            runs[k] = dataclasses.replace(runs[k], settle_s=_on_grid(s, runs[k]))
            specs.append(runs[k])
            for idx in repeats.get(k, ()):
                checks[idx] = dataclasses.replace(checks[idx], settle_s=runs[k].settle_s)
                specs.append(checks[idx])
        design = dataclasses.replace(design, runs=tuple(runs))
        cplan = dataclasses.replace(cplan, design=design,
                                    runs=tuple(checks[r.index] for r in cplan.runs))
        added += sum(sp.t_end_s for sp in specs)
        for rec in execute(rig, specs, **run_kw):
            if rec["status"] == "ok":
                records[rec["index"]] = rec
                failures.pop(rec["index"], None)
            else:
                kept.append(rec["index"])
        history.append({"round": rnd, "runs": len(need),
                        "settle_s": {str(k): runs[k].settle_s for k in sorted(need)}})
    unbounded = dict.fromkeys(max_settle, math.inf)
    left = sorted(needed_settle(cplan, records, target, unbounded)) if history else []
    summary = {"target": target, "max_factor": max_factor, "rounds": history,
               "above_target": left, "kept_shorter_run": kept,
               "simulated_s_added": added, "relative": added / base_s if base_s else 0.0}
    if left:
        warnings.warn(f"settling: {len(left)} runs still carry more than {target:g} of "
                      f"transient after {len(history)} rounds (at {max_factor:g}x their "
                      "settling time or out of rounds)", stacklevel=3)
    return cplan, records, failures, summary
