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
by construction (design.md; :func:`sweep.result.mirror_pair`).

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
  amplitude ``amplitude / n``, so the multitone's peak never exceeds the single tone's, with
  Schroeder phases to keep its crest factor low.
* ``adaptive_step``: each run's integration step is chosen from its highest frequency
  (``points_per_cycle`` samples per period, never above the device's ``dt_max_s``), its
  FFT window is the shortest holding an integer number of periods of f1 and of its own
  tones (a run of 10 Hz-spaced tones needs 0.1 s, not the plan's 1 s), and its waveforms
  are recorded decimated to a rate just fast enough for its bins.

Planning in exact integers
--------------------------
Every frequency is an integer multiple of the plan's grid (:attr:`FrequencyPlan.grid`, the
gcd of the plan and f1), so offsets, windows (``1 / (grid * gcd(f1, d))``), collision tests
and bins are integer arithmetic: the multitone packing is a first-fit over a table of pair
sums (:func:`_pack_ints`, compiled), and the window classes are merged by a local search
whose packings are memoised (:func:`merge_window_classes`). 8000 points plan in ~0.02 s
(the rational planner took minutes), with the same runs as before on the seed and uniform
plans (tests/test_sweep_plan.py).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from fractions import Fraction

import numpy as np

from .errors import InputError
from .plan import FrequencyPlan, frac_gcd
from .result import mirror_pair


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

    Frequencies are exact integers on the sweep's grid ``grid_hz`` (a tone at
    ``k * grid_hz`` Hz), so the planner and the extraction never do rational arithmetic.

    Parameters
    ----------
    index : int
        Position in the sweep's run list (also the checkpoint key).
    grid_hz : Fraction
        The sweep's frequency grid, Hz (the plan's resolution).
    tone_k : tuple of int
        Injected tone frequencies in units of ``grid_hz`` (stationary frame, may be
        negative).
    amplitudes_pu : tuple of float
        Tone magnitudes, pu of rated voltage.
    phases_rad : tuple of float
        Tone phases, rad.
    bin_k : tuple of int
        Frequencies whose spectra are kept (each tone and its coupled frequency), in units
        of ``grid_hz``, increasing.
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
    grid_hz: Fraction
    tone_k: tuple[int, ...]
    amplitudes_pu: tuple[float, ...]
    phases_rad: tuple[float, ...]
    bin_k: tuple[int, ...]
    window_s: Fraction
    dt_s: float
    settle_s: float
    decimate: int = 1

    @property
    def tones_hz(self) -> tuple[Fraction, ...]:
        """Injected tone frequencies, Hz (exact)."""
        return tuple(self.grid_hz * k for k in self.tone_k)

    @property
    def bins_hz(self) -> tuple[Fraction, ...]:
        """Kept bins, Hz (exact)."""
        return tuple(self.grid_hz * k for k in self.bin_k)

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
            "grid_hz": str(self.grid_hz),
            "tone_k": list(self.tone_k),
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

    ``sources[k] = (rep_k, run_a, run_b, mirrored)`` for plan frequency ``k``: the response
    at plan frequency k is ``Y(rep_k * grid_hz)`` from the two runs, mirrored when
    ``mirrored`` (then ``plan.freqs[k] = 2 f1 - rep_k * grid_hz``).
    """

    plan: FrequencyPlan
    design: InjectionDesign
    runs: tuple[RunSpec, ...]
    sources: tuple[tuple[int, int, int, bool], ...]
    grid_hz: Fraction = Fraction(1)

    def source_hz(self, k: int) -> Fraction:
        """The measured frequency (Hz, exact) of plan frequency ``k``."""
        return self.grid_hz * self.sources[k][0]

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


def _pack_ints(values: list[int], max_tones: int) -> list[list[int]]:
    """First-fit of positive integer offsets (sorted, repeats allowed) into groups free of
    second-order collisions, in exact integers.

    Taken in increasing order, a new offset ``d`` is larger than every member of a group,
    so of the collisions of the module docstring only ``d = a + b`` (members ``a, b``,
    ``a = b`` included) and ``d`` already a member can occur: a group is its members and
    their pairwise sums. First-fit over the groups equals filling one group at a time from
    the sorted leftovers (an offset joins the first group it fits, and what fits a group
    depends only on that group's smaller members). Packing is scale-invariant, so the
    offsets are divided by their gcd first; then a compiled loop over a boolean table of
    sums (:func:`sweep.packing.first_fit`) when the range is modest, Python sets
    otherwise.
    """
    if not values:
        return []
    values = sorted(values)
    if values[0] <= 0:
        raise ValueError("offsets must be positive")
    q = math.gcd(*values)
    if values[-1] // q > 1 << 24:
        return _pack_sets(values, max_tones)
    from .packing import first_fit

    arr = np.array(values, dtype=np.int64) // q
    grp = np.empty(arr.size, dtype=np.int64)
    n = first_fit(arr, max_tones, grp)
    groups: list[list[int]] = [[] for _ in range(n)]
    for v, g in zip(values, grp.tolist(), strict=True):
        groups[g].append(v)
    return groups


def _pack_sets(values: list[int], max_tones: int) -> list[list[int]]:
    rest = values
    groups = []
    while rest:
        members: list[int] = []
        sums: set[int] = set()
        left = []
        for d in rest:
            if len(members) < max_tones and d not in sums and (not members or
                                                               d > members[-1]):
                sums.update(a + d for a in members)
                sums.add(2 * d)
                members.append(d)
            else:
                left.append(d)
        groups.append(members)
        rest = left
    return groups


def _grid(values) -> tuple[Fraction, list[int]]:
    """The common grid (Hz) of exact decimals and each value as an integer multiple of it."""
    g = frac_gcd(values)
    if g == 0:
        return Fraction(1), [0 for _ in values]
    gn, gd = g.numerator, g.denominator
    return g, [Fraction(v).numerator * gd // (gn * Fraction(v).denominator) for v in values]


def pack_offsets(offsets: list[Fraction], max_tones: int) -> list[list[Fraction]]:
    """Greedy first-fit of positive dq offsets (Hz) into groups free of second-order
    collisions (module docstring), in increasing order, so each group spans a narrow band
    (its runs then get a step suited to their highest tone). Exact: the offsets are put on
    their common grid and packed as integers (:func:`_pack_ints`)."""
    g, ks = _grid(offsets)
    return [[g * k for k in grp] for grp in _pack_ints(ks, max_tones)]


def _packed(ks: list[int], max_tones: int, memo: dict) -> list[list[int]]:
    key = tuple(ks)
    groups = memo.get(key)
    if groups is None:
        groups = memo[key] = _pack_ints(list(ks), max_tones)
    return groups


def merge_window_classes(classes: dict[int, list[int]], max_tones: int, settle_s: float,
                         unit_s: Fraction) -> dict[int, list[int]]:
    """Merge window classes so the simulated time is least (near-optimal, greedy).

    Parameters
    ----------
    classes : dict
        ``c -> offsets`` (integers on the plan's grid): the offsets whose runs need a
        window of ``unit_s / c`` s. A class ``c'`` can join a class ``c`` dividing it (its
        window is a whole multiple of the class's own).
    max_tones : int
    settle_s : float
        Settling time of every run, s.
    unit_s : Fraction
        Window of class 1, s (the inverse of the plan's grid).

    Returns
    -------
    dict
        Kept class -> its offsets packed into groups (:func:`_pack_ints`).

    Notes
    -----
    A class costs one run pair of ``settle_s + window`` per group that :func:`_pack_ints`
    makes of it. Each offset goes to the longest-``c`` (shortest-window) kept class that
    divides its own, the longest window (smallest ``c``) always kept. Rather than every
    subset of the windows (each a re-pack of the whole plan), the kept set is improved
    greedily from both ends, all windows kept (dropping the one that saves most while one
    does) and only the longest (adding the one that saves most while one does), and the
    cheaper result is taken; a class's packing is computed once per distinct content.
    """
    keys = sorted(classes)
    base = keys[0]
    memo: dict = {}
    if any(c % base for c in keys):
        return {c: _packed(sorted(ds), max_tones, memo) for c, ds in classes.items()}
    by_c = {c: sorted(ds) for c, ds in classes.items()}

    def homes(kept):
        trial: dict[int, list[int]] = {}
        for c in keys:
            home = max(h for h in kept if c % h == 0)
            trial.setdefault(home, []).extend(by_c[c])
        for ds in trial.values():
            ds.sort()
        return trial

    def lower(trial):
        # a pack needs at least ceil(n / max_tones) groups (exact where already packed)
        low = 0.0
        for h, ds in trial.items():
            g = memo.get(tuple(ds))
            low += (len(g) if g is not None else -(-len(ds) // max_tones)) * run_s[h]
        return low

    def cost(trial):
        return sum(len(_packed(ds, max_tones, memo)) * run_s[h] for h, ds in trial.items())

    run_s = {c: settle_s + float(unit_s / c) for c in keys}
    results = []
    best_all = math.inf
    # from only the longest window first: its cost bounds the other start's moves
    for start in (frozenset([base]), frozenset(keys)):
        kept, best = start, cost(homes(start))
        while True:
            moves = ([kept - {c} for c in kept if c != base]
                     + [kept | {c} for c in keys if c not in kept])
            trials = [(lower(t), sorted(k), t) for k in moves for t in [homes(k)]]
            trials.sort(key=lambda x: (x[0], x[1]))
            trial_best, trial_kept = best, None
            for low, k, t in trials:
                if low >= min(trial_best, best_all) - 1e-12:
                    break
                c = cost(t)
                if c < trial_best - 1e-12:
                    trial_best, trial_kept = c, frozenset(k)
            if trial_kept is None:
                break
            best, kept = trial_best, trial_kept
        results.append((best, sorted(kept)))
        best_all = min(best_all, best)
    _, kept = min(results)
    out = homes(frozenset(kept))
    return {h: _packed(sorted(ds), max_tones, memo) for h, ds in out.items()}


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
    unit = 1 / grid  # window of the plan's grid, s
    # the measured representative of each plan frequency is the member of {fp, 2 f1 - fp}
    # above f1; its pair of runs also yields the other one. Offsets d = rep - f1 > 0.
    offs = [k - f1k if k > f1k else f1k - k for k in ks]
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
    runs: list[RunSpec] = []
    run_pair: dict[int, list[tuple[int, int]]] = {}
    f_grid = float(grid)
    f1 = float(plan.f1_hz)
    for g in groups:
        n = len(g)
        amp = design.amplitude_pu / n
        phases = tuple(_schroeder_phases(n))
        tones_a = tuple(f1k + d for d in g)
        tones_b = tuple(f1k - d for d in g)
        bins = tuple(sorted(tones_a + tones_b))
        f_top = max(abs(bins[0]), abs(bins[-1])) * f_grid
        if design.adaptive_step:
            window = unit / math.gcd(f1k, *g)
            dt_target = min(dt_max_s, 1.0 / (design.points_per_cycle * f_top))
        else:
            window = unit
            dt_target = dt_s
        dt = _step_for(window, dt_target)
        dec = _decimation(window, dt, f_top, f1) if design.adaptive_step else 1
        # the window starts on a recorded sample of the integration grid
        settle = math.ceil(design.settle_s / (dt * dec) - 1e-9) * dt * dec
        ia = len(runs)
        for tones in (tones_a, tones_b):
            runs.append(RunSpec(len(runs), grid, tones, (amp,) * n, phases, bins, window,
                                dt, settle, dec))
        for d in g:
            run_pair.setdefault(d, []).append((ia, ia + 1))
    sources = []
    used: dict[int, int] = {}
    for k, d in zip(ks, offs, strict=True):
        pairs = run_pair[d]
        if design.mirror:
            ra, rb = pairs[0]
        else:
            # without the mirror trick, plan frequencies sharing an offset use their own runs
            u = used.get(d, 0)
            used[d] = u + 1
            ra, rb = pairs[u]
        sources.append((f1k + d, ra, rb, k < f1k))
    return SweepDesign(plan, design, tuple(runs), tuple(sources), grid)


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


def assemble(sd: SweepDesign, spectra: dict[int, tuple[np.ndarray, np.ndarray]]) -> tuple[
        np.ndarray, np.ndarray, list[dict]]:
    """The response at every plan frequency whose two runs are in ``spectra``.

    ``Y(fp) = [I_a I_b][U_a U_b]^-1`` (seed eq. TF_obtain), each column the MSD vector
    ``[X(fp), conj(X(2 f1 - fp))]`` of a run, for all frequencies at once.

    Parameters
    ----------
    sd : SweepDesign
    spectra : dict
        ``run index -> (V, I)``, each an array of the complex spectra at the run's
        ``bin_k`` (in that order).

    Returns
    -------
    ok : ndarray of bool, shape (n,)
        Plan frequencies that could be computed.
    matrix : ndarray, shape (n, 2, 2)
        MSD admittance, S (NaN where not ok).
    ill : list of dict
        Plan frequencies whose voltage matrix was ill-conditioned (also warned about).
    """
    f1k = sd.plan.grid[2]
    n = len(sd.plan)
    ok = np.zeros(n, dtype=bool)
    mat = np.full((n, 2, 2), np.nan + 0j)
    pos: dict[int, dict[int, int]] = {}
    rows, u, i = [], [], []
    for k, (rep, ra, rb, _) in enumerate(sd.sources):
        if ra not in spectra or rb not in spectra:
            continue
        cols_u, cols_i = [], []
        for r in (ra, rb):
            where = pos.get(r)
            if where is None:
                where = pos[r] = {b: m for m, b in enumerate(sd.runs[r].bin_k)}
            v, c = spectra[r]
            a, b = where[rep], where[2 * f1k - rep]
            cols_u.append((v[a], np.conj(v[b])))
            cols_i.append((c[a], np.conj(c[b])))
        rows.append(k)
        u.append(cols_u)
        i.append(cols_i)
    ill = []
    if rows:
        # stacked as [column][row] -> transpose to (n, 2 rows, 2 columns)
        um = np.transpose(np.array(u, dtype=complex), (0, 2, 1))
        im = np.transpose(np.array(i, dtype=complex), (0, 2, 1))
        y = im @ np.linalg.inv(um)
        cond = np.linalg.cond(um)
        mirrored = np.array([sd.sources[k][3] for k in rows])
        y[mirrored] = mirror_pair(y[mirrored])
        mat[rows] = y
        ok[rows] = True
        for k, c in zip(rows, cond, strict=True):
            if c > sd.design.cond_warn:
                ill.append({"freq_hz": str(sd.plan.freqs[k]), "cond": float(c)})
    if ill:
        warnings.warn(f"{len(ill)} frequencies have an ill-conditioned voltage matrix "
                      f"(cond > {sd.design.cond_warn:g}), first at {ill[0]['freq_hz']} Hz",
                      stacklevel=2)
    return ok, mat, ill


def add_noise(spectra: dict[int, tuple[np.ndarray, np.ndarray]], rel: float,
              seed: int) -> dict:
    """Measurement noise on the kept spectra, seeded per run (order-independent).

    Every kept bin ``X`` of a run's voltage (and, separately, current) spectrum (arrays in
    increasing bin order) becomes ``X + rel * s * (n1 + j n2) / sqrt(2)``, with ``n1, n2``
    standard normal from ``numpy.random.default_rng([seed, run index])`` and ``s`` the RMS
    magnitude of that signal's kept bins in the run: noise relative to the signal level of
    the measurement.
    """
    out = {}
    for idx in sorted(spectra):
        rng = np.random.default_rng([int(seed), int(idx)])
        noisy = []
        for vals in spectra[idx]:
            vals = np.asarray(vals, dtype=complex)
            s = np.sqrt(np.mean(np.abs(vals) ** 2))
            z = rng.standard_normal((2, vals.size))
            noisy.append(vals + rel * s * (z[0] + 1j * z[1]) / np.sqrt(2.0))
        out[idx] = tuple(noisy)
    return out
