"""Injection design and extraction: which runs a sweep makes, and Y from their spectra.

Two linearly independent injections per ``fp`` (seed eq. TF_obtain): run "a", a
positive-sequence tone at ``fp`` (MSD voltage ``[u, 0]``), and run "b", one at ``2 f1 - fp``
(``[0, conj(u)]``); then ``Y(fp) = [I_a  I_b] [U_a  U_b]^-1`` with every entry from the FFT
of the measured stationary-frame space vectors ``v_ab``, ``i_ab`` (never the injected
values), and ``Y(2 f1 - fp) = P conj(Y(fp)) P`` from the same runs. Three switches of
:class:`InjectionDesign` save runs without changing the answer: ``mirror`` (``fp`` and
``2 f1 - fp`` share one pair of runs), ``multitone`` (one pair of runs carries many ``fp``,
chosen so that no second-order product of two tones lands on a measured bin) and
``adaptive_step`` (each run's step, FFT window and recording rate from its own tones). Every
frequency is an integer multiple of the plan's grid (:attr:`FrequencyPlan.grid`), so the
planning is exact integer arithmetic.

Layout: the types are in :mod:`sweep.specs`, the packing in :mod:`sweep.tone_groups`, the
FFT extraction and assembly in :mod:`sweep.extraction`; this module designs the runs
(:func:`design_sweep`) and re-exports the others' public names.

The injections derived, the run-saving rules and the planner's measured cost:
``docs/sweep.md``.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .extraction import add_noise, assemble, spectra_at
from .plan import FrequencyPlan, frac_gcd
from .specs import InjectionDesign, RunSpec, SweepDesign
from .tone_groups import (
    _pack_ints,
    _pack_sets,  # noqa: F401 (importable from here, as before the split)
    merge_window_classes,
    pack_offsets,
    split_groups,
)

__all__ = ["InjectionDesign", "RunSpec", "SweepDesign", "add_noise", "assemble",
           "design_sweep", "merge_window_classes", "pack_offsets", "spectra_at",
           "tone_phasors"]


def _schroeder_phases(n: int) -> list[float]:
    """Schroeder phases ``-pi k (k - 1) / n``: a low crest factor for ``n`` equal tones."""
    return [float(-math.pi * k * (k - 1) / n % (2 * math.pi)) for k in range(n)]


def _step_for(window_s: Fraction, dt_target: float) -> float:
    """Largest step ``<= dt_target`` dividing ``window_s`` into a whole number of steps."""
    n = max(1, math.ceil(float(window_s) / dt_target - 1e-9))
    return float(window_s) / n


def _decimation(window_s: Fraction, dt_s: float, f_top_hz: float, f1_hz) -> int:
    """Largest recording decimation that divides the window's steps and keeps the
    Nyquist frequency above ``2 f_top + f1`` (so second-order products of the tones do
    not alias onto measured bins)."""
    steps = round(float(window_s) / dt_s)
    bound = max(1, int(1.0 / (2.0 * dt_s * (2.0 * f_top_hz + float(f1_hz)))))
    return max(d for d in range(1, min(bound, steps) + 1) if steps % d == 0)


def design_sweep(plan: FrequencyPlan, design: InjectionDesign, *, dt_s: float,
                 dt_max_s: float) -> SweepDesign:
    """The runs of a sweep over ``plan``.

    Parameters
    ----------
    plan : FrequencyPlan
    design : InjectionDesign
    dt_s : float
        The device's default integration step, s (used by every run without
        ``adaptive_step``).
    dt_max_s : float
        The largest step the device model tolerates, s (cap of ``adaptive_step``).
    """
    grid, ks, f1k = plan.grid
    # the measured representative of each plan frequency is the member of {fp, 2 f1 - fp}
    # above f1; its pair of runs also yields the other one. Offsets d = rep - f1 > 0.
    offs = [k - f1k if k > f1k else f1k - k for k in ks]
    groups = _tone_groups(offs, f1k, grid, design)
    runs, run_pair = _group_runs(groups, plan, design, dt_s=dt_s, dt_max_s=dt_max_s)
    sources = _sources(ks, offs, f1k, run_pair, mirror=design.mirror)
    return SweepDesign(plan, design, tuple(runs), tuple(sources), grid)


def _tone_groups(offs: list[int], f1k: int, grid: Fraction,
                 design: InjectionDesign) -> list[list[int]]:
    """The offsets ``d`` (grid units) measured together, one group per pair of runs."""
    unit = 1 / grid  # window of the plan's grid, s
    if design.mirror:
        # one entry per offset; every plan frequency maps onto one of them
        jobs = sorted(set(offs))
    else:
        # every plan frequency gets runs of its own, even when its mirror is also planned
        jobs = list(offs)
    if design.multitone and design.adaptive_step:
        # pack each window class apart: tones on a 10 Hz grid then share a 0.1 s window.
        # Class c = gcd(f1, f1 + d) / grid: its window is unit / c.
        classes: dict[int, list[int]] = {}
        for d in jobs:
            classes.setdefault(math.gcd(f1k, d), []).append(d)
        packed = merge_window_classes(classes, design.max_tones, design.settle_s, unit)
        groups = [grp for c in sorted(packed, reverse=True) for grp in packed[c]]
    elif design.multitone:
        groups = _pack_ints(jobs, design.max_tones)
    else:
        groups = [[d] for d in jobs]
    if design.avoid_hz:
        # offsets off the plan's grid cannot land exactly on a bin: nothing to avoid
        avoid = {int(k) for k in (Fraction(repr(float(a))) / grid for a in design.avoid_hz)
                 if k.denominator == 1 and k > 0}
        groups = split_groups(groups, avoid)
    return groups


def _group_runs(groups: list[list[int]], plan: FrequencyPlan, design: InjectionDesign, *,
                dt_s: float, dt_max_s: float) -> tuple[list[RunSpec], dict]:
    """The pair of runs "a", "b" of every group, and offset -> its groups' run pairs."""
    grid, _, f1k = plan.grid
    runs: list[RunSpec] = []
    run_pair: dict[int, list[tuple[int, int]]] = {}
    for g in groups:
        n = len(g)
        amp = design.amplitude_pu / n
        phases = tuple(_schroeder_phases(n))
        tones_a = tuple(f1k + d for d in g)
        tones_b = tuple(f1k - d for d in g)
        bins = tuple(sorted(tones_a + tones_b))
        window, dt, settle, dec = _run_timing(g, bins, plan, design, dt_s=dt_s,
                                              dt_max_s=dt_max_s)
        ia = len(runs)
        for tones in (tones_a, tones_b):
            runs.append(RunSpec(len(runs), grid, tones, (amp,) * n, phases, bins, window,
                                dt, settle, dec))
        for d in g:
            run_pair.setdefault(d, []).append((ia, ia + 1))
    return runs, run_pair


def _run_timing(g: list[int], bins: tuple[int, ...], plan: FrequencyPlan,
                design: InjectionDesign, *, dt_s: float,
                dt_max_s: float) -> tuple[Fraction, float, float, int]:
    """``(window, step, settle, decimation)`` of the runs of group ``g`` (kept ``bins``)."""
    grid, _, f1k = plan.grid
    unit = 1 / grid  # window of the plan's grid, s
    f_top = max(abs(bins[0]), abs(bins[-1])) * float(grid)
    if design.adaptive_step:
        window = unit / math.gcd(f1k, *g)
        dt_target = min(dt_max_s, 1.0 / (design.points_per_cycle * f_top))
    else:
        window = unit
        dt_target = dt_s
    if design.periodic_hz:
        # a background must be periodic in the window too: else it and its mixing
        # with the tones leak onto every bin (the window grows to the common period)
        g_hz = frac_gcd([1 / window, plan.f1_hz,
                         *(Fraction(repr(float(f))) for f in design.periodic_hz)])
        window = 1 / g_hz
    dt = _step_for(window, dt_target)
    dec = _decimation(window, dt, f_top, float(plan.f1_hz)) if design.adaptive_step else 1
    # the window starts on a recorded sample of the integration grid
    settle = math.ceil(design.settle_s / (dt * dec) - 1e-9) * dt * dec
    return window, dt, settle, dec


def _sources(ks: tuple[int, ...], offs: list[int], f1k: int, run_pair: dict, *,
             mirror: bool) -> list[tuple[int, int, int, bool]]:
    """Per plan frequency ``(measured k, run a, run b, mirrored)``."""
    sources = []
    used: dict[int, int] = {}
    for k, d in zip(ks, offs, strict=True):
        pairs = run_pair[d]
        if mirror:
            ra, rb = pairs[0]
        else:
            # without the mirror trick, plan frequencies sharing an offset use their own runs
            u = used.get(d, 0)
            used[d] = u + 1
            ra, rb = pairs[u]
        sources.append((f1k + d, ra, rb, k < f1k))
    return sources


def tone_phasors(spec: RunSpec, v_base: float) -> np.ndarray:
    """Complex tone phasors (V, space vector) of a run, for rated voltage ``v_base`` (V)."""
    a = np.asarray(spec.amplitudes_pu) * v_base
    return a * np.exp(1j * np.asarray(spec.phases_rad))
