"""Compiled first-fit packing of integer dq offsets for multitone runs (see
:func:`sweep.injection._pack_ints`, which defines the rule and calls this).

A module of its own so that :mod:`sweep.injection` (and the planner) import numba only when a
plan is packed.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True)
def first_fit(values, max_tones, group):
    """Group index of each offset: first-fit, in increasing order, into groups free of
    ``d = a + b`` (members ``a, b``, ``a = b`` included) and of repeated members.

    Parameters
    ----------
    values : ndarray of int64, shape (n,)
        Positive offsets, increasing (repeats allowed).
    max_tones : int
        Most members per group.
    group : ndarray of int64, shape (n,)
        Output: the group of each offset (groups numbered in order of creation).

    Returns
    -------
    int
        Number of groups.

    Notes
    -----
    Filled one group at a time from the leftovers, which equals first-fit over the groups
    (what fits a group depends only on its members below the candidate). ``sums`` holds
    the pairwise sums of the current group's members and is cleared entry by entry.
    """
    n = values.shape[0]
    for i in range(n):
        group[i] = -1
    sums = np.zeros(2 * values[n - 1] + 2, dtype=np.bool_)
    members = np.empty(max_tones, dtype=np.int64)
    first = 0
    g = 0
    left = n
    while left > 0:
        while group[first] >= 0:
            first += 1
        m = 0
        last = -1
        for i in range(first, n):
            if group[i] >= 0:
                continue
            d = values[i]
            if d == last or sums[d]:
                continue
            for j in range(m):
                sums[members[j] + d] = True
            sums[2 * d] = True
            members[m] = d
            m += 1
            last = d
            group[i] = g
            left -= 1
            if m == max_tones:
                break
        for j in range(m):
            for k in range(j, m):
                sums[members[j] + members[k]] = False
        g += 1
    return g
