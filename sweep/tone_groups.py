"""Packing a sweep's tones into multitone runs, in exact integers (:mod:`sweep.injection`,
"Planning in exact integers"): first-fit into groups free of second-order collisions, and
the merge of window classes that makes the simulated time least."""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from .plan import frac_gcd

__all__ = ["merge_window_classes", "pack_offsets", "split_groups"]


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
    memo: dict = {}
    if any(c % keys[0] for c in keys):
        return {c: _packed(sorted(ds), max_tones, memo) for c, ds in classes.items()}
    merge = _ClassMerge(classes, max_tones, settle_s, unit_s, memo)
    results = []
    best_all = math.inf
    # from only the longest window first: its cost bounds the other start's moves
    for start in (frozenset([keys[0]]), frozenset(keys)):
        best, kept = merge.descend(start, best_all)
        results.append((best, sorted(kept)))
        best_all = min(best_all, best)
    _, kept = min(results)
    out = merge.homes(frozenset(kept))
    return {h: _packed(sorted(ds), max_tones, memo) for h, ds in out.items()}


class _ClassMerge:
    """The local search of :func:`merge_window_classes` over sets of kept classes."""

    def __init__(self, classes: dict[int, list[int]], max_tones: int, settle_s: float,
                 unit_s: Fraction, memo: dict):
        self.keys = sorted(classes)
        self.by_c = {c: sorted(ds) for c, ds in classes.items()}
        self.max_tones = max_tones
        self.memo = memo
        self.run_s = {c: settle_s + float(unit_s / c) for c in self.keys}

    def homes(self, kept) -> dict[int, list[int]]:
        """Kept class -> the sorted offsets of every class it is the home of."""
        trial: dict[int, list[int]] = {}
        for c in self.keys:
            home = max(h for h in kept if c % h == 0)
            trial.setdefault(home, []).extend(self.by_c[c])
        for ds in trial.values():
            ds.sort()
        return trial

    def lower(self, trial) -> float:
        """Lower bound of :meth:`cost`: a pack needs at least ``ceil(n / max_tones)``
        groups (exact where already packed)."""
        low = 0.0
        for h, ds in trial.items():
            g = self.memo.get(tuple(ds))
            low += (len(g) if g is not None else -(-len(ds) // self.max_tones)) * self.run_s[h]
        return low

    def cost(self, trial) -> float:
        """Simulated seconds of ``trial``'s runs (one pair per packed group)."""
        return sum(len(_packed(ds, self.max_tones, self.memo)) * self.run_s[h]
                   for h, ds in trial.items())

    def descend(self, start: frozenset, best_all: float) -> tuple[float, frozenset]:
        """Best single moves from ``start`` while one saves: ``(cost, kept)`` at the end."""
        kept, best = start, self.cost(self.homes(start))
        while True:
            move = self._best_move(kept, best, best_all)
            if move is None:
                return best, kept
            best, kept = move

    def _best_move(self, kept: frozenset, best: float, best_all: float):
        """The cheapest set one class away from ``kept`` (dropping or adding one) if it
        costs less than ``best``, as ``(cost, kept)``; else None. Candidates are tried in
        increasing lower bound, and stop when that bound reaches the best found."""
        base = self.keys[0]
        moves = ([kept - {c} for c in kept if c != base]
                 + [kept | {c} for c in self.keys if c not in kept])
        trials = [(self.lower(t), sorted(k), t) for k in moves for t in [self.homes(k)]]
        trials.sort(key=lambda x: (x[0], x[1]))
        trial_best, trial_kept = best, None
        for low, k, t in trials:
            if low >= min(trial_best, best_all) - 1e-12:
                break
            c = self.cost(t)
            if c < trial_best - 1e-12:
                trial_best, trial_kept = c, frozenset(k)
        return None if trial_kept is None else (trial_best, trial_kept)


def split_groups(groups: list[list[int]], avoid: set[int]) -> list[list[int]]:
    """Split packed groups so that no two members ``a != b`` have ``|a - b|`` or ``a + b``
    in ``avoid`` (integer offsets on the plan's grid): the bins ``f1 +- a`` and
    ``f1 +- b`` then never differ by an avoided offset. A subset of a collision-free group
    is collision-free, so each group is only split (first-fit, in increasing order), never
    merged with another; a member's own mirror (``2 a`` avoided) cannot be split off."""
    if not avoid:
        return [list(g) for g in groups]
    out = []
    for g in groups:
        subs: list[list[int]] = []
        for d in sorted(g):
            for sub in subs:
                if all(abs(d - a) not in avoid and d + a not in avoid for a in sub):
                    sub.append(d)
                    break
            else:
                subs.append([d])
        out.extend(subs)
    return out
