"""Injection design and extraction: which runs a sweep makes, and Y from their spectra.

The two injections (design.md item 2; seed eq. TF_obtain)
------------------------------------------------------------
The MSD model at ``fp`` acts on ``[X(fp), conj(X(2 f1 - fp))]``. Two linearly independent
injections per fp are a positive-sequence tone at ``fp`` (run "a", MSD voltage ``[u, 0]``)
and one at its coupled frequency ``2 f1 - fp`` (run "b", ``[0, conj(u)]``). Stacking the
measured MSD vectors as columns,

    Y(fp) = [I_a  I_b] [U_a  U_b]^-1,

with every entry taken from the FFT of the measured stationary-frame space vectors
``v_ab``, ``i_ab`` (never the injected values: a real rig measures both).

The same two runs give the model at the mirror frequency: the MSD vector at ``2 f1 - fp``
is the swapped conjugate of the one at ``fp``, so ``Y(2 f1 - fp) = P conj(Y(fp)) P`` holds
by construction (design.md; :func:`apsam.msd.mirror_matrix`).

Fewer runs, same answer (each a switch of :class:`InjectionDesign`)
------------------------------------------------------------------------
* ``mirror``: fp and ``2 f1 - fp`` share one pair of runs (one side of f1 suffices). Exact:
  the mirrored value is computed from the very runs that would have been repeated.
* ``multitone``: one pair of runs carries many fp: run "a" holds a tone at every member
  ``fp_k`` with ``fp_k > f1``, run "b" one at every ``2 f1 - fp_k``. The measured bins
  ``{fp_k, 2 f1 - fp_k}`` of distinct pairs never coincide. For a weakly nonlinear device,
  members are chosen so that no second-order product of two tones (of any sign, with the
  fundamental) lands on a measured bin: with ``d_k = fp_k - f1`` the dq-frame offsets, no
  ``|d_k|`` equals ``|d_i| + |d_j|`` or ``||d_i| - |d_j||`` (``i = j`` included). Tones get
  amplitude ``amplitude / sqrt(n)`` so the RMS of the multitone equals the single tone's,
  with Schroeder phases to keep its crest factor low.
* ``adaptive_step``: each run's integration step is chosen from its highest frequency
  (``points_per_cycle`` samples per period, never above the device's ``dt_max_s``), its
  FFT window is the shortest holding an integer number of periods of f1 and of its own
  tones (a run of 10 Hz-spaced tones needs 0.1 s, not the plan's 1 s), and its waveforms
  are recorded decimated to a rate just fast enough for its bins.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from fractions import Fraction

import numpy as np

from apsam.errors import InputError
from apsam.msd import mirror_matrix

from .plan import FrequencyPlan, frac_gcd


@dataclasses.dataclass(frozen=True)
class InjectionDesign:
    """How the sweep injects.

    Parameters
    ----------
    amplitude_pu : float
        Tone amplitude, per unit of the device's rated voltage (space-vector peak); the
        seed's engineering limit is 0.05 pu.
    settle_s : float
        Time from the start of a run (at the operating point, tones on at t = 0) to the
        start of its FFT window, s: the injection transient must have decayed.
    mirror, multitone, adaptive_step : bool
        The run-saving tricks (module docstring).
    max_tones : int
        Most fp per multitone run.
    points_per_cycle : float
        Integration steps per period of a run's highest frequency (``adaptive_step``).
    cond_warn : float
        Warn when the condition number of the MSD voltage matrix ``[U_a U_b]`` exceeds this.
    """

    amplitude_pu: float = 0.01
    settle_s: float = 0.5
    mirror: bool = True
    multitone: bool = True
    adaptive_step: bool = True
    max_tones: int = 96
    points_per_cycle: float = 40.0
    cond_warn: float = 1e3

    def __post_init__(self):
        if not (math.isfinite(self.amplitude_pu) and 0 < self.amplitude_pu <= 0.2):
            raise InputError(f"--amplitude must be in (0, 0.2] pu, got {self.amplitude_pu}")
        if not (math.isfinite(self.settle_s) and self.settle_s >= 0):
            raise InputError(f"settle time must be >= 0 s, got {self.settle_s}")
        if self.max_tones < 1:
            raise InputError(f"max_tones must be >= 1, got {self.max_tones}")
        if not self.points_per_cycle >= 8:
            raise InputError(f"points_per_cycle must be >= 8, got {self.points_per_cycle}")

    def to_meta(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One time-domain run of the rig.

    Parameters
    ----------
    index : int
        Position in the sweep's run list (also the checkpoint key).
    tones_hz : tuple of Fraction
        Injected tone frequencies, Hz (stationary frame, may be negative).
    amplitudes_pu : tuple of float
        Tone magnitudes, pu of rated voltage.
    phases_rad : tuple of float
        Tone phases, rad.
    bins_hz : tuple of Fraction
        Frequencies whose spectra are kept (each tone and its coupled frequency), Hz.
    window_s : Fraction
        FFT window, s.
    dt_s : float
        Integration step, s (``window_s / dt_s`` is an integer).
    settle_s : float
        Start of the window, s (a whole number of recorded samples).
    decimate : int
        Keep every ``decimate``-th step (the window is a whole number of samples).
    """

    index: int
    tones_hz: tuple[Fraction, ...]
    amplitudes_pu: tuple[float, ...]
    phases_rad: tuple[float, ...]
    bins_hz: tuple[Fraction, ...]
    window_s: Fraction
    dt_s: float
    settle_s: float
    decimate: int = 1

    @property
    def sample_s(self) -> float:
        """Sampling interval of the recorded waveforms, s."""
        return self.dt_s * self.decimate

    @property
    def n_window(self) -> int:
        """Samples in the FFT window."""
        return round(float(self.window_s) / self.sample_s)

    @property
    def t_end_s(self) -> float:
        return self.settle_s + float(self.window_s)

    def key(self) -> dict:
        """JSON-ready identity of the run (checkpoint)."""
        return {
            "index": self.index,
            "tones_hz": [str(f) for f in self.tones_hz],
            "amplitudes_pu": list(self.amplitudes_pu),
            "phases_rad": list(self.phases_rad),
            "window_s": str(self.window_s),
            "dt_s": self.dt_s,
            "settle_s": self.settle_s,
            "decimate": self.decimate,
        }


@dataclasses.dataclass(frozen=True)
class SweepDesign:
    """All runs of a sweep and how the plan's frequencies are read from them.

    ``sources[k] = (fp_measured, run_a, run_b, mirrored)`` for plan frequency ``k``: the
    response at plan frequency k is ``Y(fp_measured)`` from the two runs, mirrored when
    ``mirrored`` (then ``plan.freqs[k] = 2 f1 - fp_measured``).
    """

    plan: FrequencyPlan
    design: InjectionDesign
    runs: tuple[RunSpec, ...]
    sources: tuple[tuple[Fraction, int, int, bool], ...]

    def to_meta(self) -> dict:
        dts = sorted({r.dt_s for r in self.runs})
        wins = sorted({r.window_s for r in self.runs})
        decs = sorted({r.decimate for r in self.runs})
        return {
            "n_runs": len(self.runs),
            "dt_s": {"min": dts[0], "max": dts[-1]},
            "decimate": {"min": decs[0], "max": decs[-1]},
            "window_s": [str(w) for w in wins],
            "simulated_s": float(sum(r.t_end_s for r in self.runs)),
        }


def _conflicts(d: Fraction, others: set[Fraction]) -> bool:
    """True when offset ``d`` (> 0) and the set ``others`` (> 0) would put a second-order
    product on a measured bin (module docstring): ``d`` already there, ``2 d`` there, or
    some ``a`` with ``d - a`` or ``a + d`` there (``d = a + b``, ``b - a = d``)."""
    if d in others or 2 * d in others:
        return True
    return any((d - a) in others or (a + d) in others for a in others)


def pack_offsets(offsets: list[Fraction], max_tones: int) -> list[list[Fraction]]:
    """Greedy first-fit of positive dq offsets into groups free of second-order collisions.

    Offsets are taken in increasing order, so each group spans a narrow band (its runs
    then get a step suited to their highest tone).
    """
    groups: list[set[Fraction]] = []
    for d in sorted(offsets):
        for g in groups:
            if len(g) < max_tones and not _conflicts(d, g):
                g.add(d)
                break
        else:
            groups.append({d})
    return [sorted(g) for g in groups]


def merge_window_classes(classes: dict[Fraction, list[Fraction]], max_tones: int,
                         settle_s: float) -> dict[Fraction, list[Fraction]]:
    """Merge window classes (window s -> offsets) so the simulated time is least.

    A class costs one run pair of ``settle_s + window`` per group that
    :func:`pack_offsets` makes of it. Every subset of the windows (the longest always
    kept; there are only a handful) is tried, each offset going to the shortest kept
    window that is a whole multiple of its own.
    """
    windows = sorted(classes)
    longest = windows[-1]
    if any((longest / w).denominator != 1 for w in windows):
        return {w: list(ds) for w, ds in classes.items()}
    others = windows[:-1]
    best, best_cost = None, math.inf
    for mask in range(1 << len(others)):
        kept = [w for k, w in enumerate(others) if mask >> k & 1] + [longest]
        trial: dict[Fraction, list[Fraction]] = {}
        for w, ds in classes.items():
            home = min(v for v in kept if (v / w).denominator == 1)
            trial.setdefault(home, []).extend(ds)
        c = sum(len(pack_offsets(ds, max_tones)) * (settle_s + float(w))
                for w, ds in trial.items())
        if c < best_cost - 1e-12:
            best, best_cost = trial, c
    return best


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
    f1 = plan.f1_hz
    # the measured representative of each plan frequency is the member of {fp, 2 f1 - fp}
    # above f1; its pair of runs also yields the other one
    rep_of = {fp: (fp if fp > f1 else 2 * f1 - fp) for fp in plan.freqs}
    if design.mirror:
        offsets = sorted({rep - f1 for rep in rep_of.values()})
        # one entry per offset; every plan frequency maps onto one of them
        jobs = [[d] for d in offsets]
    else:
        # every plan frequency gets runs of its own, even when its mirror is also planned
        jobs = [[rep_of[fp] - f1] for fp in plan.freqs]
    if design.multitone and design.adaptive_step:
        # pack each window class apart: tones on a 10 Hz grid then share a 0.1 s window
        classes: dict[Fraction, list[Fraction]] = {}
        for (d,) in jobs:
            classes.setdefault(1 / frac_gcd([f1, f1 + d]), []).append(d)
        classes = merge_window_classes(classes, design.max_tones, design.settle_s)
        groups = [g for key in sorted(classes)
                  for g in pack_offsets(classes[key], design.max_tones)]
    elif design.multitone:
        groups = pack_offsets([j[0] for j in jobs], design.max_tones)
    else:
        groups = jobs
    runs: list[RunSpec] = []
    group_of_job: list[tuple[int, int]] = []
    for g in groups:
        n = len(g)
        amp = design.amplitude_pu / n
        phases = _schroeder_phases(n)
        tones_a = tuple(f1 + d for d in g)
        tones_b = tuple(f1 - d for d in g)
        bins = tuple(sorted(tones_a + tones_b))
        if design.adaptive_step:
            window = 1 / frac_gcd([f1, *tones_a])
            f_top = float(max(abs(b) for b in bins))
            dt_target = min(dt_max_s, 1.0 / (design.points_per_cycle * f_top))
        else:
            window = plan.window_s
            dt_target = dt_s
        dt = _step_for(window, dt_target)
        dec = _decimation(window, dt, float(max(abs(b) for b in bins)), f1) \
            if design.adaptive_step else 1
        # the window starts on a recorded sample of the integration grid
        settle = math.ceil(design.settle_s / (dt * dec) - 1e-9) * dt * dec
        ia = len(runs)
        for tones in (tones_a, tones_b):
            runs.append(RunSpec(len(runs), tones, (amp,) * n, tuple(phases), bins, window,
                                dt, settle, dec))
        group_of_job.append((ia, ia + 1))
    run_pair = {}
    for g, (ra, rb) in zip(groups, group_of_job, strict=True):
        for d in g:
            run_pair.setdefault(d, []).append((ra, rb))
    sources = []
    used: dict[Fraction, int] = {}
    for fp in plan.freqs:
        rep = rep_of[fp]
        d = rep - f1
        pairs = run_pair[d]
        if design.mirror:
            ra, rb = pairs[0]
        else:
            # without the mirror trick, plan frequencies sharing an offset use their own runs
            k = used.get(d, 0)
            used[d] = k + 1
            ra, rb = pairs[k]
        sources.append((rep, ra, rb, fp != rep))
    return SweepDesign(plan, design, tuple(runs), tuple(sources))


def tone_phasors(spec: RunSpec, v_base: float) -> np.ndarray:
    """Complex tone phasors (V, space vector) of a run, for rated voltage ``v_base`` (V)."""
    a = np.asarray(spec.amplitudes_pu) * v_base
    return a * np.exp(1j * np.asarray(spec.phases_rad))


def spectra_at(t: np.ndarray, x: np.ndarray, freqs_hz, t_start: float, window_s: Fraction,
               dt_s: float) -> np.ndarray:
    """Two-sided spectrum ``X(f) = (1/N) sum_n x(t_n) exp(-j 2 pi f t_n)`` at exact bins.

    ``x`` is a complex space vector sampled at ``t`` (s); the window is the ``N`` samples
    from ``t_start`` (s) on, ``N = window / dt``. Every ``f`` must be a multiple of
    ``1 / window`` (exact Fractions), so a steady sinusoid ``a exp(j 2 pi f t)`` gives
    exactly ``a`` and the other tones nothing (no leakage). Times are absolute, so
    spectra of different signals and runs share one phase reference.

    Raises
    ------
    ValueError
        If the samples do not cover the window on the step grid, or a bin is off-grid.
    """
    n = round(float(window_s) / dt_s)
    t = np.asarray(t, dtype=float)
    k0 = int(np.searchsorted(t, t_start - 0.25 * dt_s))
    if k0 + n > t.size:
        raise ValueError(f"run has {t.size - k0} samples from t = {t_start} s, the window "
                         f"needs {n}")
    tw = t[k0:k0 + n]
    if abs(tw[0] - t_start) > 0.25 * dt_s or abs(tw[-1] - tw[0] - (n - 1) * dt_s) > \
            0.25 * dt_s:
        raise ValueError("run samples are not on the expected step grid")
    spec = np.fft.fft(np.asarray(x)[k0:k0 + n]) / n
    out = np.empty(len(freqs_hz), dtype=complex)
    for m, f in enumerate(freqs_hz):
        cycles = Fraction(f) * Fraction(window_s)
        if cycles.denominator != 1:
            raise ValueError(f"bin {f} Hz is not a multiple of 1/{window_s} Hz")
        if abs(float(f)) >= 0.5 * n / float(window_s):
            raise ValueError(f"bin {f} Hz is beyond the Nyquist frequency of the run")
        # the FFT's phase is referred to tw[0]; refer it to t = 0
        out[m] = spec[int(cycles) % n] * np.exp(-2j * np.pi * float(f) * tw[0])
    return out


def msd_vector(spec_by_bin: dict, fp: Fraction, f1: Fraction) -> np.ndarray:
    """``[X(fp), conj(X(2 f1 - fp))]`` from a run's spectra keyed by exact bin."""
    return np.array([spec_by_bin[fp], np.conj(spec_by_bin[2 * f1 - fp])])


def admittance_from_pair(va: dict, ia: dict, vb: dict, ib: dict, fp: Fraction,
                         f1: Fraction) -> tuple[np.ndarray, float]:
    """``Y(fp) = [I_a I_b][U_a U_b]^-1`` (seed eq. TF_obtain) and ``cond([U_a U_b])``."""
    u = np.column_stack([msd_vector(va, fp, f1), msd_vector(vb, fp, f1)])
    i = np.column_stack([msd_vector(ia, fp, f1), msd_vector(ib, fp, f1)])
    return i @ np.linalg.inv(u), float(np.linalg.cond(u))


def assemble(sd: SweepDesign, spectra: dict[int, tuple[dict, dict]]) -> tuple[
        np.ndarray, np.ndarray, list[dict]]:
    """The response at every plan frequency whose two runs are in ``spectra``.

    Parameters
    ----------
    sd : SweepDesign
    spectra : dict
        ``run index -> (V, I)``, each a dict ``exact bin (Hz) -> complex spectrum``.

    Returns
    -------
    ok : ndarray of bool, shape (n,)
        Plan frequencies that could be computed.
    matrix : ndarray, shape (n, 2, 2)
        MSD admittance, S (NaN where not ok).
    ill : list of dict
        Plan frequencies whose voltage matrix was ill-conditioned (also warned about).
    """
    f1 = sd.plan.f1_hz
    n = len(sd.plan)
    ok = np.zeros(n, dtype=bool)
    mat = np.full((n, 2, 2), np.nan + 0j)
    ill = []
    for k, (rep, ra, rb, mirrored) in enumerate(sd.sources):
        if ra not in spectra or rb not in spectra:
            continue
        (va, ia), (vb, ib) = spectra[ra], spectra[rb]
        y, cond = admittance_from_pair(va, ia, vb, ib, rep, f1)
        mat[k] = mirror_matrix(y) if mirrored else y
        ok[k] = True
        if cond > sd.design.cond_warn:
            ill.append({"freq_hz": str(sd.plan.freqs[k]), "cond": cond})
    if ill:
        warnings.warn(f"{len(ill)} frequencies have an ill-conditioned voltage matrix "
                      f"(cond > {sd.design.cond_warn:g}), first at {ill[0]['freq_hz']} Hz",
                      stacklevel=2)
    return ok, mat, ill


def add_noise(spectra: dict[int, tuple[dict, dict]], rel: float, seed: int) -> dict:
    """Measurement noise on the kept spectra, seeded per run (order-independent).

    Every kept bin ``X`` of a run's voltage (and, separately, current) spectrum becomes
    ``X + rel * s * (n1 + j n2) / sqrt(2)``, with ``n1, n2`` standard normal from
    ``numpy.random.default_rng([seed, run index])`` and ``s`` the RMS magnitude of that
    signal's kept bins in the run: noise relative to the signal level of the measurement.
    """
    out = {}
    for idx in sorted(spectra):
        rng = np.random.default_rng([int(seed), int(idx)])
        noisy = []
        for part in spectra[idx]:
            keys = sorted(part)
            vals = np.array([part[k] for k in keys])
            s = np.sqrt(np.mean(np.abs(vals) ** 2))
            z = rng.standard_normal((2, vals.size))
            vals = vals + rel * s * (z[0] + 1j * z[1]) / np.sqrt(2.0)
            noisy.append(dict(zip(keys, vals, strict=True)))
        out[idx] = tuple(noisy)
    return out
