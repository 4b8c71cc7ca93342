"""Fixed-step RK4 loops of the VSC (numba, plain arrays, preallocated outputs).

Same contract as the DFIG's kernels (:mod:`emt.stepping` for the event table, the tones and
the divergence check): ``status = [steps_done, state_index, t_stop]`` with
``state_index = -1`` when the run completed; the function returns the rows written.

Step: the fastest eigenvalue is the reference delay's Pade pole ``-2/T`` (about
-2.2e5 1/s at T = 9.2 us); the next are the measurement filter (-5e3 1/s) and the current
loop (about -1e3 1/s). RK4 is stable for ``|lambda dt| < 2.78``, so ``dt < 1.39 T``; the
default 5 us gives 1.09, where the Pade mode (a heavily damped real mode that the tones
barely excite) is still integrated stably; everything the admittance depends on has
``|lambda dt| <= 0.03``. ``tests/test_vsc2l.py`` checks the sweep rig against the exact
admittance at this step.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numba import njit

from emt import stepping
from emt.jit_cache import drop_stale
from emt.stepping import RENORM_STEPS, advance, apply_events, check_bounds, tone_setup, tones_at

from .model import N_AUX, N_STATES, P_W1, rhs_grid, rhs_terminal_at, source_fundamental

# numba loads a cached kernel lazily (at its first call), so this runs before any load
_HERE = Path(__file__).resolve().parent
drop_stale([_HERE / "kernel.py", _HERE / "model.py", Path(stepping.__file__).resolve()],
           "vsc2l_kernel_sources.sha1")


# Two loops written out (not one taking the right-hand side as an argument): numba's cache
# does not reuse first-class-function specialisations across processes (emt's DFIG kernel
# measured 2.9 s of recompilation per process against 0.01 s).
@njit(cache=True)
def run_grid(x0, p0, events, tones, t0, dt, n_steps, decimate, bounds,
             out_t, out_x, out_aux, status):
    """Integrate the grid-connected rig with RK4.

    Parameters
    ----------
    x0, p0 : ndarray (N_STATES,), (N_PARAMS,)
        Initial state; packed parameters (copied; events change the copy).
    events, tones : ndarray (m, 3), (n, 3)
        Parameter steps ``[t_s, index, value]`` and bus tones ``[f_hz, re_V, im_V]``.
    t0, dt : float
        Start time and step, s.
    n_steps, decimate : int
        Number of steps; keep every ``decimate``-th state.
    bounds : ndarray (N_STATES,)
        Divergence bounds (absolute).
    out_t, out_x, out_aux : ndarray
        Outputs with ``n_steps // decimate + 1`` rows at least.
    status : ndarray (3,)
        Output: steps done, diverged state index (-1: none), stop time.
    """
    n = x0.shape[0]
    p = p0.copy()
    x = x0.copy()
    xs = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    aux = np.empty(out_aux.shape[1])
    k_ev = apply_events(t0, dt, events, 0, p)
    rhs_grid(t0, x, p, tones, k1, aux)
    out_t[0] = t0
    out_x[0, :] = x
    out_aux[0, :] = aux
    row = 1
    status[0] = 0.0
    status[1] = -1.0
    status[2] = t0
    h2 = 0.5 * dt
    for k in range(n_steps):
        t = t0 + k * dt
        k_ev = apply_events(t, dt, events, k_ev, p)
        rhs_grid(t, x, p, tones, k1, aux)
        for i in range(n):
            xs[i] = x[i] + h2 * k1[i]
        rhs_grid(t + h2, xs, p, tones, k2, aux)
        for i in range(n):
            xs[i] = x[i] + h2 * k2[i]
        rhs_grid(t + h2, xs, p, tones, k3, aux)
        for i in range(n):
            xs[i] = x[i] + dt * k3[i]
        rhs_grid(t + dt, xs, p, tones, k4, aux)
        for i in range(n):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        bad = check_bounds(x, bounds)
        tn = t0 + (k + 1) * dt
        if bad >= 0 or (k + 1) % decimate == 0:
            rhs_grid(tn, x, p, tones, k1, aux)
            out_t[row] = tn
            out_x[row, :] = x
            out_aux[row, :] = aux
            row += 1
        if bad >= 0:
            status[0] = k + 1
            status[1] = bad
            status[2] = tn
            return row
    status[0] = n_steps
    status[2] = t0 + n_steps * dt
    return row


@njit(cache=True)
def run_terminal(x0, p0, events, tones, t0, dt, n_steps, decimate, bounds,
                 out_t, out_x, out_aux, status):
    """Integrate the terminal rig (the VSC against an ideal PCC source); as
    :func:`run_grid`, with the tones as rotating phasors (:mod:`emt.stepping`)."""
    n = x0.shape[0]
    p = p0.copy()
    x = x0.copy()
    xs = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    aux = np.empty(out_aux.shape[1])
    nt = tones.shape[0]
    wdq = np.empty(nt)
    hr = np.empty(nt)
    hi = np.empty(nt)
    zr = np.empty(nt)
    zi = np.empty(nt)
    tone_setup(tones, p[P_W1], dt, wdq, hr, hi)
    h2 = 0.5 * dt
    k_ev = apply_events(t0, dt, events, 0, p)
    tr, ti = tones_at(tones, t0, wdq, zr, zi)
    vd, vq = source_fundamental(p)
    rhs_terminal_at(x, p, vd + tr, vq + ti, k1, aux)
    out_t[0] = t0
    out_x[0, :] = x
    out_aux[0, :] = aux
    row = 1
    status[0] = 0.0
    status[1] = -1.0
    status[2] = t0
    for k in range(n_steps):
        t = t0 + k * dt
        if k > 0 and k % RENORM_STEPS == 0:
            tr, ti = tones_at(tones, t, wdq, zr, zi)
        k_ev = apply_events(t, dt, events, k_ev, p)
        vd, vq = source_fundamental(p)
        rhs_terminal_at(x, p, vd + tr, vq + ti, k1, aux)
        hr_, hi_ = advance(zr, zi, hr, hi)
        for i in range(n):
            xs[i] = x[i] + h2 * k1[i]
        rhs_terminal_at(xs, p, vd + hr_, vq + hi_, k2, aux)
        for i in range(n):
            xs[i] = x[i] + h2 * k2[i]
        rhs_terminal_at(xs, p, vd + hr_, vq + hi_, k3, aux)
        tr, ti = advance(zr, zi, hr, hi)
        for i in range(n):
            xs[i] = x[i] + dt * k3[i]
        rhs_terminal_at(xs, p, vd + tr, vq + ti, k4, aux)
        for i in range(n):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        bad = check_bounds(x, bounds)
        tn = t0 + (k + 1) * dt
        if bad >= 0 or (k + 1) % decimate == 0:
            rhs_terminal_at(x, p, vd + tr, vq + ti, k1, aux)
            out_t[row] = tn
            out_x[row, :] = x
            out_aux[row, :] = aux
            row += 1
        if bad >= 0:
            status[0] = k + 1
            status[1] = bad
            status[2] = tn
            return row
    status[0] = n_steps
    status[2] = t0 + n_steps * dt
    return row


def allocate(n_steps: int, decimate: int):
    """Output arrays for a run: ``(out_t, out_x, out_aux, status)``."""
    n_out = n_steps // decimate + 2
    return (np.zeros(n_out), np.zeros((n_out, N_STATES)), np.zeros((n_out, N_AUX)),
            np.zeros(3))
