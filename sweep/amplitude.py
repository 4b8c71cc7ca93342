"""Amplitude design (issue 30): per run pair and axis, the largest perturbation that stays
linear within a target, decided by the linearity check.

Each run of a pair drives one axis of the two-injection matrix (run "a" the
positive-sequence tones, column 0 of ``Y`` in the measured frame; run "b" column 1, the
source being ideal, so ``U`` is near diagonal). Starting from ``amplitude_max`` (pu, the
seed's engineering limit 0.05 by default), every run is measured with its half-amplitude
repeat; a run whose column error ``4/3 ||Y(a) - Y(a/2)|| / ||Y(a)||`` (largest over its
points) exceeds ``target`` is measured again at a smaller amplitude, from the third-order
law ``e ~ a^2`` (``a' = 0.8 a sqrt(target / e)``, between ``a / 8`` and ``a / 2``), for at
most ``rounds`` rounds or down to ``amplitude_max / 256``; a run that fails (diverges) is
tried again at a quarter of its amplitude. The device's ratings enter
only as the cap ``amplitude_max`` (and :class:`InjectionDesign`'s 0.2 pu): the linearity
check decides, a limiter reached shows as a large column error.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from .executor import execute
from .extraction import assemble
from .specs import RunSpec, SweepDesign

__all__ = ["design_amplitudes"]

#: Smallest amplitude the design goes down to, as a share of ``amplitude_max``.
FLOOR = 1 / 256


def _spectra(rec: dict):
    v = np.array(rec["v"], dtype=float)
    i = np.array(rec["i"], dtype=float)
    return v[:, 0] + 1j * v[:, 1], i[:, 0] + 1j * i[:, 1]


def _measured_frame(sd: SweepDesign, y: np.ndarray) -> np.ndarray:
    """``Y`` in the frame of its runs (column 0 from run a, 1 from run b): the mirrored
    points un-mirrored (``P conj(Y) P`` is an involution)."""
    out = y.copy()
    mir = np.array([s[3] for s in sd.sources], dtype=bool)
    out[mir] = np.conj(y[mir][:, ::-1, ::-1])
    return out


def column_errors(sd: SweepDesign, main: dict, half: dict) -> dict[int, float]:
    """Run index -> the largest ``4/3 ||Y(a)[:, j] - Y(a/2)[:, j]|| / ||Y(a)[:, j]||`` over
    its points (``j`` the run's axis); NaN where a run or its repeat failed."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok, y, _ = assemble(sd, main)
        okh, yh, _ = assemble(sd, half)
    ya, yb = _measured_frame(sd, y), _measured_frame(sd, yh)
    err: dict[int, float] = {r.index: 0.0 for r in sd.runs}
    for k, (_, ra, rb, _) in enumerate(sd.sources):
        for j, r in enumerate((ra, rb)):
            if not (ok[k] and okh[k]):
                err[r] = float("nan")
                continue
            e = 4 / 3 * np.linalg.norm(ya[k, :, j] - yb[k, :, j]) / np.linalg.norm(ya[k, :, j])
            err[r] = max(err[r], float(e))
    return err


def _scaled(r: RunSpec, scale: float, index: int | None = None) -> RunSpec:
    return dataclasses.replace(r, index=r.index if index is None else index,
                               amplitudes_pu=tuple(a * scale for a in r.amplitudes_pu))


def design_amplitudes(rig, sd: SweepDesign, *, target: float, rounds: int = 4,
                      **run_kw) -> tuple[SweepDesign, dict, dict[int, RunSpec], dict]:
    """Measure ``sd`` with the amplitude of every run chosen by the linearity check.

    Parameters
    ----------
    rig : Rig
    sd : SweepDesign
        The design at the largest amplitude (its runs' ``amplitudes_pu``).
    target : float
        Largest column error of the linearity check a run may keep (relative).
    rounds : int
        Most measurement rounds.
    run_kw
        To :func:`sweep.executor.execute`.

    Returns
    -------
    design : SweepDesign
        The runs at their chosen amplitudes (same indices).
    records : dict
        Main run index -> its record at the chosen amplitude; and ``half[index]`` below.
    half : dict
        Main run index -> the half-amplitude repeat's spec (its record is in ``records``
        under that spec's index, ``len(sd.runs) + index``).
    summary : dict
        Per round: runs measured and their errors; the chosen scale per run; the runs left
        above the target (at the floor or out of rounds).
    """
    n = len(sd.runs)
    scale = {r.index: 1.0 for r in sd.runs}
    runs = list(sd.runs)
    half: dict[int, RunSpec] = {}
    records: dict[int, dict] = {}
    todo = [r.index for r in sd.runs]
    history = []
    err: dict[int, float] = {}
    spent = 0.0
    for rnd in range(rounds):
        specs = []
        for k in todo:
            runs[k] = _scaled(sd.runs[k], scale[k])
            half[k] = _scaled(runs[k], 0.5, n + k)
            specs += [runs[k], half[k]]
        spent += sum(s.t_end_s for s in specs)
        for rec in execute(rig, specs, **run_kw):
            if rec["status"] == "ok":
                records[rec["index"]] = rec
            else:
                records.pop(rec["index"], None)
        cur = dataclasses.replace(sd, runs=tuple(runs))
        main = {k: _spectra(records[k]) for k in range(n) if k in records}
        hs = {k: _spectra(records[n + k]) for k in range(n) if n + k in records}
        err = column_errors(cur, main, hs)
        history.append({"round": rnd, "runs": len(todo),
                        "errors": {str(k): err[k] for k in todo}})
        nxt = []
        for k in todo:
            e = err[k]
            if not (e <= target) and scale[k] > FLOOR:
                # a failed run (diverged: the extreme of nonlinearity) comes down by 4
                step = (min(0.5, max(0.125, 0.8 * np.sqrt(target / e))) if np.isfinite(e)
                        else 0.25)
                scale[k] = max(FLOOR, scale[k] * step)
                nxt.append(k)
        todo = nxt
        if not todo:
            break
    over = [k for k in range(n) if not (err.get(k, np.nan) <= target)]
    summary = {"target": target, "rounds": history, "simulated_s": spent,
               "relative": spent / sum(r.t_end_s for r in sd.runs),
               "scale": {str(k): scale[k] for k in range(n)},
               "amplitude_pu": {str(k): float(sum(runs[k].amplitudes_pu))
                                for k in range(n)},
               "above_target": over}
    if over:
        warnings.warn(f"amplitude design: {len(over)} runs still above the linearity target "
                      f"{target:g} (at the floor or out of rounds)", stacklevel=3)
    return dataclasses.replace(sd, runs=tuple(runs)), records, half, summary
