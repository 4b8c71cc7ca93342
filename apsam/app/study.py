"""Parameter studies: an adaptive sweep and an APSAM assessment per operating point.

A study is the cartesian product of ``--grid-param`` axes (``group.field=a:b:step`` or
``group.field=v1,v2,...``, exact decimals) applied as scenario overrides. Each point is one task,
:func:`study_point`: a whole adaptive sweep (run with one worker inside the task), its assessment
on the scenario's grid and, with ``truth``, the linearised closed-loop eigenvalue beside it: a
scenario name and a few strings in, a small JSON-ready dict out (Dask's task model, no state).
On a network scenario (``settings["device"]``) the sweep is that device's at its terminal and
the grid the network seen from it (:mod:`apsam.app.network_study`).

Tasks run on the local process pool of :mod:`sweep.executor` (the one a command's sweeps share) or
on a Dask cluster (its :func:`sweep.executor.dask_client`); each finished point goes to a
checkpoint (one JSON line, :mod:`sweep.checkpoint`) so ``resume`` continues a study without
recomputing finished points. A point whose task raised is recorded (``status = "failed"``, its
error) and retried on resume.

A study returns its records and writes its data files (CSV, JSON); the command line draws the maps
(:mod:`apsam.app.cli.study`). An unresolved verdict is its own outcome, never agreement (the
comparison with the eigenvalues: :mod:`apsam.app.study_truth`, its names re-exported here)."""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import sys
import time
import warnings
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

from apsam.app.study_truth import (
    AGREE,
    DISAGREE,
    UNRESOLVED,
    _truth,
    _truth_fields,
    explain,
    point_outcome,
)
from apsam.errors import InputError
from sweep import checkpoint as ckpt
from sweep.plan import parse_freqs

#: File names inside the study directory.
CHECKPOINT_NAME = "study.partial.jsonl"
CSV_NAME = "study.csv"
JSON_NAME = "study.json"

#: Columns of the CSV, in order (after the parameter columns).
COLUMNS = ("index", "status", "stable", "resolved", "rhp_zeros", "sigma", "omega",
           "freq_hz", "sigma_unc", "omega_unc", "converged", "n_points", "n_runs", "rounds",
           "truth_stable", "truth_sigma", "truth_omega", "truth_osc_sigma",
           "pole_is_rightmost_oscillatory", "agree", "outcome", "note", "error", "wall_s")


def _decimal(v: Fraction) -> str:
    """Exact decimal text of a Fraction with a terminating expansion (via float's repr,
    which round-trips the decimals the user typed)."""
    return repr(float(v))


def parse_grid_param(text: str) -> tuple[str, tuple[str, ...]]:
    """``"group.field=a:b:step"`` or ``"group.field=v1,v2,..."`` -> (key, values as text).

    Raises
    ------
    InputError
        On a missing ``=``, an empty key or a bad value list, naming the option.
    """
    key, sep, spec = str(text).partition("=")
    key = key.strip()
    if not sep or not key or "." not in key:
        raise InputError(f"--grid-param {text!r}: expected group.field=a:b:step or "
                         "group.field=v1,v2,...")
    try:
        values = parse_freqs(spec)
    except InputError as exc:
        raise InputError(f"--grid-param {key}: {str(exc).replace('--freqs', 'values')}") \
            from None
    seen, out = set(), []
    for v in values:
        if v not in seen:
            seen.add(v)
            out.append(_decimal(v))
    return key, tuple(out)


def grid_points(axes: Sequence[tuple[str, Sequence[str]]]) -> list[dict[str, str]]:
    """Cartesian product of the axes, the last axis fastest: ``[{key: value}, ...]``."""
    keys = [k for k, _ in axes]
    if len(set(keys)) != len(keys):
        raise InputError("--grid-param: a parameter is given twice")
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(vals for _, vals in axes))]



def _grid_of(rig, settings: dict):
    """The assessment's grid: ``settings["grid"] = [r_ohm, l_h, c_f or None]`` (SI) when
    given (a device without a scenario grid, e.g. the toy), else the scenario's."""
    if settings.get("grid") is not None:
        from apsam.grid import SeriesRLC

        r, l, c = settings["grid"]
        return SeriesRLC(float(r), float(l), None if c is None else float(c))
    from .adaptive import default_grid

    return default_grid(rig)


def study_point(index: int, scenario: str, overrides: Sequence[str], settings: dict) -> dict:
    """One operating point: adaptive sweep (one worker), assessment, optional truth.

    Parameters
    ----------
    index : int
        Position of the point in the grid.
    scenario : str
        Scenario name or TOML path.
    overrides : sequence of str
        ``group.field=value`` (the base overrides, then the point's).
    settings : dict
        ``tol_sigma`` (1/s), ``tol_omega`` (rad/s), ``max_points``, ``truth`` (bool), and
        optional ``fmin_hz``, ``fmax_hz``, ``df0_hz``, ``df_min_hz`` (Hz, text) and ``grid``
        (``[r_ohm, l_h, c_f]``, SI, for a device without a scenario grid).

    Returns
    -------
    dict
        JSON-ready: ``status`` "ok" with the verdict, critical pole (sigma 1/s, omega rad/s),
        sweep size and (with truth) the eigenvalue and outcome; or ``status`` "failed" with
        ``error``. Never raises for a failure of the point itself.
    """
    from sweep.executor import describe_failure

    start = time.perf_counter()
    rec: dict = {"index": int(index), "overrides": list(overrides)}
    try:
        _assess_point(rec, scenario, overrides, settings)
    except Exception as exc:  # a failed point is reported, never dropped
        rec.update({"status": "failed", "error": describe_failure(exc)})
    rec["wall_s"] = time.perf_counter() - start
    return rec


def _assess_point(rec: dict, scenario: str, overrides: Sequence[str], settings: dict) -> None:
    """Add the fields of a finished point to ``rec`` (see :func:`study_point`): the adaptive
    sweep, its assessment and, with ``settings["truth"]``, the eigenvalue beside it. With
    ``settings["device"]`` the scenario is a network's (:mod:`apsam.app.network_study`)."""
    from sweep.rig import as_rig

    if settings.get("device") is not None:
        from .network_study import network_point

        rig, grid, truth, prov, outside = network_point(scenario, overrides, settings)
        rec["network"] = prov
    else:
        rig = as_rig(scenario, tuple(overrides))
        grid, truth, outside = _grid_of(rig, settings), None, None
    if outside is None:
        cp, a = _sweep_and_assess(rec, rig, grid, settings)
    else:
        cp, a = None, _no_verdict(rec, rig, outside)
    if settings.get("truth"):
        _truth_fields(rec, _truth(rig.device) if truth is None else truth, rig.f1_hz, cp, a)
        rec["note"] = explain(rec)


def _sweep_and_assess(rec: dict, rig, grid, settings: dict):
    """The adaptive sweep of ``rig`` (one worker) assessed on ``grid``: its fields into
    ``rec``; returns ``(critical pole or None, assessment)``."""
    from apsam.assess import assess

    from .adaptive import adaptive_sweep

    kw = {k: settings[k] for k in ("fmin_hz", "fmax_hz", "df0_hz", "df_min_hz")
          if settings.get(k) is not None}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        y = adaptive_sweep(rig, grid=grid, tol_sigma=settings["tol_sigma"],
                           tol_omega=settings["tol_omega"],
                           max_points=settings.get("max_points"), workers=1, quiet=True,
                           **kw)
        a = assess(y, grid)
    ad = y.meta["adaptive"]
    cp = a.critical_pole
    rec.update({
        "status": "ok", "stable": bool(a.stable), "resolved": bool(a.resolved),
        "rhp_zeros": None if a.rhp_zeros is None else int(a.rhp_zeros),
        "sigma": None if cp is None else float(cp.real),
        "omega": None if cp is None else float(cp.imag),
        "freq_hz": None if cp is None else float(cp.imag / (2 * math.pi)),
        "f1_hz": float(rig.f1_hz),
        "sigma_unc": None if cp is None or cp.uncertainty is None
        else float(cp.uncertainty[0]),
        "omega_unc": None if cp is None or cp.uncertainty is None
        else float(cp.uncertainty[1]),
        "converged": bool(ad["converged"]), "convergence": ad["reason"],
        "n_points": int(ad["n_points"]), "n_runs": int(y.meta["runs"]["n_runs"]),
        "rounds": len(ad["history"]), "history": ad["history"],
        "assessment_warnings": list(a.warnings),
        "warnings": sorted({str(w.message) for w in caught}),
    })
    return cp, a


def _no_verdict(rec: dict, rig, reason: str):
    """The fields of a point the criterion does not apply to (``reason``), unswept: not
    resolved, no verdict (``stable`` null), its own outcome; returns a stand-in assessment."""
    import types

    rec.update({"status": "ok", "stable": None, "resolved": False, "rhp_zeros": None,
                "sigma": None, "omega": None, "freq_hz": None, "f1_hz": float(rig.f1_hz),
                "sigma_unc": None, "omega_unc": None, "converged": False,
                "convergence": f"not swept: {reason}", "n_points": 0, "n_runs": 0,
                "rounds": 0, "history": [], "assessment_warnings": [reason], "warnings": []})
    return types.SimpleNamespace(resolved=False, stable=None)



# -- execution ---------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Task:
    """One point's task: the arguments of :func:`study_point`."""

    index: int
    scenario: str
    overrides: list
    settings: dict

    @property
    def args(self) -> tuple:
        return (self.index, self.scenario, self.overrides, self.settings)


def _lost(task: _Task, error: str) -> dict:
    """The record of a point whose task was lost (its process died): reported, not dropped."""
    return {"index": task.index, "overrides": list(task.overrides), "status": "failed",
            "error": error}


def _run_local(tasks: list[_Task], workers: int):
    """The points in this process (one worker) or on the command's process pool
    (:mod:`sweep.executor`, shared with its sweeps), in completion order."""
    from sweep.executor import abandon_pool, drain, local_pool

    if workers <= 1:
        for t in tasks:
            yield study_point(*t.args)
        return
    pool = local_pool(workers)
    done = False
    try:
        futures = {pool.submit(study_point, *t.args): (t, []) for t in tasks}
        # study_point never raises: a failure here is a lost process, reported once
        for rec in drain(lambda t: pool.submit(study_point, *t.args), futures,
                          max_attempts=1):
            if rec.get("status") == "failed" and "errors" in rec:
                t = next(t for t in tasks if t.index == rec["index"])
                rec = _lost(t, rec["errors"][-1])
            yield rec
        done = True
    finally:
        if not done:
            # interrupted (or the consumer stopped): the points in progress and the queued
            # ones are not wanted; kill the workers rather than wait for them
            abandon_pool()


def _run_dask(tasks: list[_Task], scheduler):
    """The points on a Dask cluster (:func:`sweep.executor.dask_client`)."""
    from sweep.executor import cancel_quietly, dask_client, describe_failure

    with dask_client(scheduler) as client:
        import distributed

        futures = {client.submit(study_point, *t.args, pure=False): t for t in tasks}
        try:
            for fut in distributed.as_completed(list(futures)):
                t = futures[fut]
                try:
                    yield fut.result()
                except Exception as exc:  # a lost worker: report the point
                    yield _lost(t, describe_failure(exc))
        except BaseException:  # interrupted: no point of ours left queued on the cluster
            cancel_quietly(client, futures)
            raise


def _stream(tasks: list[_Task], executor: str, scheduler, workers: int | None):
    """The records of ``tasks`` as they finish, on ``executor``."""
    from sweep.executor import default_workers

    if executor == "dask":
        return _run_dask(tasks, scheduler)
    n = default_workers() if workers is None else int(workers)
    if n < 1:
        raise InputError(f"--workers must be >= 1, got {n}")
    return _run_local(tasks, min(n, max(1, len(tasks))))


def run_study(scenario: str, axes: Sequence[tuple[str, Sequence[str]]], out_dir, *,
              overrides: Sequence[str] = (), tol_sigma: float = 0.01, tol_omega: float = 0.2,
              max_points: int | None = None, truth: bool = False, executor: str = "local",
              scheduler=None, workers: int | None = None, resume: bool = False,
              quiet: bool = True, sweep_settings: dict | None = None) -> list[dict]:
    """Run a parameter study (``apsam study``) and write its data into ``out_dir``.

    Parameters
    ----------
    scenario : str
        Scenario name or TOML path (every task loads it itself).
    axes : sequence of (key, values)
        From :func:`parse_grid_param`.
    out_dir : path-like
        Existing or new directory: ``study.csv``, ``study.json`` and, while the study runs,
        the checkpoint ``study.partial.jsonl``. (The stability maps are drawn from the
        records by the caller: :func:`apsam.app.cli.study.write_figures`.)
    overrides : sequence of str
        Base overrides applied before each point's.
    tol_sigma, tol_omega, max_points
        Adaptive sweep settings (1/s, rad/s, points).
    truth : bool
        Compare with the linearised closed-loop eigenvalues.
    executor : {"local", "dask"}
    scheduler : str or distributed.Client, optional
    workers : int, optional
        Local processes (default: all cores).
    resume : bool
        Continue from the checkpoint (its finished points are not recomputed; failed ones are
        retried).
    quiet : bool
        No progress bar.
    sweep_settings : dict, optional
        ``fmin_hz``, ``fmax_hz``, ``df0_hz``, ``df_min_hz`` for the adaptive sweeps, ``grid``
        (see :func:`study_point`).

    Returns
    -------
    list of dict
        One record per grid point, in grid order (failed points included).
    """
    from sweep.executor import EXECUTORS

    if executor not in EXECUTORS:
        raise InputError(f"--executor must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    points = grid_points(axes)
    settings = {"tol_sigma": float(tol_sigma), "tol_omega": float(tol_omega),
                "max_points": max_points, "truth": bool(truth), **(sweep_settings or {})}
    header = {"scenario": str(scenario), "overrides": list(overrides),
              "axes": [[k, list(v)] for k, v in axes], "settings": settings}
    part = out / CHECKPOINT_NAME
    done = _finished_points(part, header, resume)
    tasks = [_Task(i, str(scenario), [*overrides, *(f"{k}={v}" for k, v in p.items())],
                   settings)
             for i, p in enumerate(points) if i not in done]
    stream = _stream(tasks, executor, scheduler, workers)
    results = _record_all(stream, part, header, done, len(points), resume=resume,
                          quiet=quiet)
    records = []
    for i, p in enumerate(points):
        rec = dict(results.get(i, {"index": i, "status": "failed",
                                   "error": "no result (task lost)"}))
        rec["params"] = dict(p)
        records.append(rec)
    write_results(out, header, records)
    if all(r["status"] == "ok" for r in records):
        part.unlink(missing_ok=True)
    return records


def _finished_points(part: Path, header: dict, resume: bool) -> dict[int, dict]:
    """The finished points of the checkpoint ``part`` (with ``resume``; failed points are
    retried); InputError when a checkpoint exists and ``resume`` is not set."""
    done: dict[int, dict] = {}
    if resume and part.exists():
        fp = ckpt.fingerprint(header)
        done = {k: r for k, r in ckpt.load(part, fp).items() if r.get("status") == "ok"}
    elif part.exists() and not resume:
        raise InputError(f"{part}: a study checkpoint exists; use --resume to continue it "
                         "or delete it")
    return done


def _record_all(stream, part: Path, header: dict, done: dict, n_points: int, *,
                resume: bool, quiet: bool) -> dict[int, dict]:
    """Every record of ``stream`` into the checkpoint as it finishes, with a progress bar;
    returns index -> record (``done`` included)."""
    from tqdm import tqdm

    results = dict(done)
    with ckpt.Checkpoint(part, ckpt.fingerprint(header), header, resume=resume) as writer, \
            tqdm(total=n_points, initial=len(done), disable=quiet, desc="study",
                 unit="point", file=sys.stderr) as bar:
        for rec in stream:
            writer.append(rec)
            results[int(rec["index"])] = rec
            bar.update(1)
    return results


def summary(records: Sequence[dict]) -> dict:
    """Counts: points, ok, failed, converged, and (with truth) the outcomes ``agree``,
    ``disagree``, ``unresolved_with_truth`` (never agreement), ``agreement_rate`` (over every
    point with truth) and ``agreement_rate_resolved`` (over the resolved ones, or None)."""
    ok = [r for r in records if r["status"] == "ok"]
    out = {"points": len(records), "ok": len(ok), "failed": len(records) - len(ok),
           "converged": sum(bool(r.get("converged")) for r in ok),
           "resolved": sum(bool(r.get("resolved")) for r in ok),
           "apsam_stable": sum(bool(r.get("stable")) for r in ok)}
    with_truth = [(r, point_outcome(r)) for r in ok if "agree" in r]
    if with_truth:
        n = {o: sum(x == o for _, x in with_truth) for o in (AGREE, DISAGREE, UNRESOLVED)}
        resolved = n[AGREE] + n[DISAGREE]

        def listed(o):
            return [{"index": r["index"], "params": r["params"], "note": r.get("note", "")}
                    for r, x in with_truth if x == o]
        out.update({"truth_stable": sum(r["truth_stable"] for r, _ in with_truth),
                    "pole_is_rightmost_oscillatory": sum(
                        bool(r.get("pole_is_rightmost_oscillatory")) for r, _ in with_truth),
                    "agree": n[AGREE], "disagree": n[DISAGREE], "resolved_with_truth": resolved,
                    "unresolved_with_truth": n[UNRESOLVED],
                    "agreement_rate": n[AGREE] / len(with_truth),
                    "agreement_rate_resolved": n[AGREE] / resolved if resolved else None,
                    "disagreements": listed(DISAGREE), "unresolved": listed(UNRESOLVED)})
    return out


def write_results(out: Path, header: dict, records: Sequence[dict]) -> None:
    """``study.json`` (header, summary, every record) and ``study.csv`` (one row a point)."""
    doc = {"format": "apsam-study", "version": 1, **header, "summary": summary(records),
           "points": list(records)}
    (out / JSON_NAME).write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n",
                                 encoding="utf-8")
    keys = [k for k, _ in header["axes"]]
    with (out / CSV_NAME).open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([*keys, *COLUMNS])
        for r in records:
            w.writerow([*(r["params"][k] for k in keys),
                        *("" if r.get(c) is None else r.get(c) for c in COLUMNS)])


def without_timing(records: Sequence[dict]) -> list[dict]:
    """The records with every wall time removed: what must be identical between a local
    and a distributed run of the same study."""
    out = []
    for r in records:
        r = {k: v for k, v in r.items() if k != "wall_s"}
        if "history" in r:
            r["history"] = [{k: v for k, v in h.items() if k != "wall_s"}
                            for h in r["history"]]
        out.append(r)
    return out
