"""Background rejection (issue 30): a zero-injection baseline subtracted at every tone bin.

A distorted grid (the scenario's ``[background]`` table, :attr:`sweep.rig.Rig.background`)
adds its harmonics and interharmonics to the source of every run. Each distinct time grid
of the sweep's runs (step, decimation, settling, window) gets one baseline run: the same
source without the injected tones. Its spectra at each run's kept bins (and at the
``windows`` check's earlier windows) are subtracted from the run's, which removes the
background's response, its leakage (an interharmonic off the window's grid) and its own
switching-on transient (the same in both runs), to first order: what is left is the
background's mixing with the injection, which the bins' ratio bounds (a warning where the
background at a tone bin is not small against the response, :data:`BACKGROUND_WARN`).
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from .specs import RunSpec

__all__ = ["BACKGROUND_WARN", "baseline_runs", "subtract"]

#: Warn where the baseline's current at a tone bin exceeds this share of the run's.
BACKGROUND_WARN = 0.1


def _grid_key(r: RunSpec) -> tuple:
    return (r.dt_s, r.decimate, r.settle_s, r.window_s, r.windows)


def baseline_runs(runs, start: int) -> tuple[list[RunSpec], dict[int, int]]:
    """One zero-injection run per distinct time grid of ``runs``, indexed from ``start``,
    and ``run index -> baseline index``. A baseline keeps the union of its runs' bins."""
    by_key: dict[tuple, list[RunSpec]] = {}
    for r in runs:
        by_key.setdefault(_grid_key(r), []).append(r)
    specs, of = [], {}
    for members in by_key.values():
        r0 = members[0]
        bins = tuple(sorted({b for m in members for b in m.bin_k}))
        spec = dataclasses.replace(r0, index=start + len(specs), tone_k=(), amplitudes_pu=(),
                                   phases_rad=(), bin_k=bins)
        specs.append(spec)
        for m in members:
            of[m.index] = spec.index
    return specs, of


def _arr(pairs) -> np.ndarray:
    a = np.asarray(pairs, dtype=float)
    return a[:, 0] + 1j * a[:, 1]


def _pairs(z) -> list[list[float]]:
    return [[float(x.real), float(x.imag)] for x in z]


def subtract(records: dict, runs: dict, of: dict[int, int]) -> tuple[dict, dict]:
    """The records with their baseline's spectra subtracted at their bins, and a summary.

    Parameters
    ----------
    records : dict
        Run index -> finished record (runs and baselines).
    runs : dict
        Run index -> RunSpec of the runs to correct.
    of : dict
        Run index -> its baseline's index (:func:`baseline_runs`).

    Returns
    -------
    records : dict
        The corrected runs (a run whose baseline failed is left out: it cannot be
        corrected, and an uncorrected run would be a confident wrong point).
    summary : dict
        ``max_ratio`` (largest ``|I_baseline| / |I_run|`` at a tone bin), ``n_large``
        (tone bins above :data:`BACKGROUND_WARN`), ``missing`` (runs left out).
    """
    out, worst, large, missing = {}, 0.0, 0, []
    for k, rec in records.items():
        if k not in runs:
            continue
        b = records.get(of.get(k))
        if b is None:
            missing.append(k)
            continue
        spec = runs[k]
        pos = _positions(b, spec)
        new = dict(rec)
        for key in ("v", "i"):
            new[key] = _pairs(_arr(rec[key]) - _arr(b[key])[pos])
        if rec.get("windows") and b.get("windows"):
            new["windows"] = [
                {"shift": w["shift"],
                 **{key: _pairs(_arr(w[key]) - _arr(wb[key])[pos]) for key in ("v", "i")}}
                for w, wb in zip(rec["windows"], b["windows"], strict=True)]
        tone = [spec.bin_k.index(t) for t in spec.tone_k]
        ri = np.abs(_arr(b["i"])[pos][tone]) / np.maximum(np.abs(_arr(rec["i"])[tone]),
                                                          1e-300)
        if ri.size:
            worst = max(worst, float(ri.max()))
            large += int(np.sum(ri > BACKGROUND_WARN))
        out[k] = new
    if large:
        warnings.warn(f"the background is not small against the response at {large} tone "
                      f"bins (baseline current up to {worst:.3g} of the run's; subtracted, "
                      "its mixing with the injection is not)", stacklevel=3)
    return out, {"max_ratio": worst, "n_large": large, "limit": BACKGROUND_WARN,
                 "missing": missing}


def _positions(base: dict, spec: RunSpec) -> np.ndarray:
    """Positions of ``spec``'s bins in the baseline record's bins (exact strings)."""
    where = {s: m for m, s in enumerate(base["bins_hz"])}
    return np.array([where[str(f)] for f in spec.bins_hz], dtype=int)
