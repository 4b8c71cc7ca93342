"""Pieces every device's fixed-step (RK4) kernel shares: divergence check, event table and
the rotating tone phasors of the sweep rig. Plain numba functions on arrays.

Events: a table ``(m, 3)`` of ``[t_s, parameter_index, new_value]`` sorted by time; an event
is applied before the first step starting at or after ``t_s - dt/2``. Tones: an ``(n, 3)``
table ``[f_hz, re_V, im_V]`` of stationary-frame space-vector tones added to the rig's
source; in the rig's dq frame (rotating at ``w1``) tone k is ``a_k exp(j (2 pi f_k - w1) t)``.

Tone phasors are advanced by a precomputed half-step rotation (RK4's stage times of a step
are ``t, t + dt/2, t + dt/2, t + dt``) instead of a cos and a sin per tone and stage, and
re-evaluated exactly every :data:`RENORM_STEPS` steps.

Numba's cache keys a kernel on its own file only; a kernel calling these functions from
another file keeps a stale copy when this file changes, so each device's kernel module
checks a hash of its sources (``emt.jit_cache.drop_stale``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .errors import InputError

#: Steps between exact re-evaluations (cos, sin) of the rotating tone phasors. Each
#: complex multiply adds ~1e-16 relative error to a phasor's magnitude and phase; 4096
#: steps keep the drift below 1e-12 of the tone (far below the 1e-6 of ||Y|| the sweep is
#: held to, see tests/test_sweep_kernel.py).
RENORM_STEPS = 4096


def tone_table(tones_hz, tone_phasors) -> np.ndarray:
    """The kernels' ``(n, 3)`` table ``[f_hz, re_V, im_V]`` of a rig's tones (frequencies in
    Hz, stationary frame, negative allowed; complex space-vector phasors in V at t = 0).

    Raises
    ------
    InputError
        If the two sequences differ in length or hold a non-finite value.
    """
    f = np.atleast_1d(np.asarray(tones_hz, dtype=float))
    a = np.atleast_1d(np.asarray(tone_phasors, dtype=complex))
    if f.shape != a.shape:
        raise InputError(f"tones_hz has {f.size} values but tone_phasors has {a.size}")
    if not (np.isfinite(f).all() and np.isfinite(a).all()):
        raise InputError("tones must be finite")
    return np.column_stack([f, a.real, a.imag]) if f.size else np.zeros((0, 3))


@njit(cache=True)
def check_bounds(x, bounds):
    """Index of the first state that is non-finite or past ``|x| <= bounds``, else -1."""
    for i in range(x.shape[0]):
        v = x[i]
        if not (abs(v) <= bounds[i]):  # also true for NaN
            return i
    return -1


@njit(cache=True)
def apply_events(t, dt, events, k_ev, p):
    """Apply the events due before the step at ``t`` to ``p`` (in place); next event index."""
    while k_ev < events.shape[0] and events[k_ev, 0] <= t + 0.5 * dt:
        p[int(events[k_ev, 1])] = events[k_ev, 2]
        k_ev += 1
    return k_ev


@njit(cache=True)
def tone_setup(tones, w1, dt, wdq, hr, hi):
    """Fill each tone's dq-frame angular frequency ``wdq`` and half-step rotation
    ``hr + j hi = exp(j wdq dt/2)``."""
    for k in range(tones.shape[0]):
        wdq[k] = 2.0 * math.pi * tones[k, 0] - w1
        hr[k] = math.cos(0.5 * dt * wdq[k])
        hi[k] = math.sin(0.5 * dt * wdq[k])


@njit(cache=True)
def tones_at(tones, t, wdq, zr, zi):
    """Exact dq-frame tone phasors at time ``t`` into ``zr, zi`` (V); return their sum."""
    sr = 0.0
    si = 0.0
    for k in range(tones.shape[0]):
        ang = wdq[k] * t
        c = math.cos(ang)
        s = math.sin(ang)
        zr[k] = tones[k, 1] * c - tones[k, 2] * s
        zi[k] = tones[k, 1] * s + tones[k, 2] * c
        sr += zr[k]
        si += zi[k]
    return sr, si


@njit(cache=True)
def advance(zr, zi, hr, hi):
    """Rotate every phasor by its half-step rotation (in place); return the sum."""
    sr = 0.0
    si = 0.0
    for k in range(zr.shape[0]):
        a = zr[k] * hr[k] - zi[k] * hi[k]
        b = zr[k] * hi[k] + zi[k] * hr[k]
        zr[k] = a
        zi[k] = b
        sr += a
        si += b
    return sr, si
