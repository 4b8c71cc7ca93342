"""Fixed-step integrators of the model (numba, plain arrays, preallocated outputs).

Method: classical 4th-order Runge-Kutta (global error O(dt^4)). The default step of 20 us
(``solver.dt_s``) is justified by the spectrum of the linearised closed loop: the fastest
eigenvalues have |lambda| ~ 610 1/s (paper-sim) and ~ 800 1/s (paper-hil), so
|lambda dt| <= 0.016 at 20 us and <= 0.04 at the 50 us limit, far inside RK4's stability
region (|lambda dt| < 2.78) and in its accurate range: ``benchmarks/bench_emt.py`` measures
a state error of ~1e-12 pu after 0.2 s of a perturbed run at 20 us against a DOP853
reference. Eliminating the terminal voltage algebraically (no artificial node capacitor)
is what keeps the model non-stiff. Output waveforms (abc) are rebuilt from the dq states,
so the 50 Hz carrier does not constrain the step.

Numba's cache checks only the timestamp of the file defining a kernel, not of the functions
it inlines from :mod:`emt.devices.dfig.model` and :mod:`emt.stepping`;
:func:`emt.jit_cache.drop_stale` therefore removes the cached kernels when any of those
sources changes (a hash kept beside the cache).

Events and tones: tables as in :mod:`emt.stepping` (parameter indices of
:mod:`emt.devices.dfig.model`).

Divergence: after every step each state is checked for NaN/Inf and against ``bounds`` (the
absolute value); the run stops and ``status`` = ``[steps_done, state_index, t_stop]``
(``state_index = -1`` when the run completed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numba import njit

from emt.jit_cache import drop_stale
from emt.stepping import RENORM_STEPS, advance, apply_events, check_bounds, tone_setup, tones_at

from .model import N_AUX, N_STATES, P_W1, rhs_device_at, rhs_grid, source_fundamental

_HERE = Path(__file__).resolve().parent


drop_stale([_HERE / "kernel.py", _HERE / "model.py", _HERE.parents[1] / "stepping.py"],
           "dfig_kernel_sources.sha1")


# run_grid and run_device are the same RK4 loop around different right-hand sides. They are
# written out twice on purpose: a single loop taking the right-hand side as an argument (a
# numba first-class function) gives identical results at the same speed, but numba's cache
# does not reuse such specialisations across processes: measured 2.9 s of recompilation in
# every new process (every sweep worker, every CLI call) against 0.01 s for these two.
@njit(cache=True)
def run_grid(x0, p0, events, tones, t0, dt, n_steps, decimate, bounds,
             out_t, out_x, out_aux, status):
    """Integrate the grid-connected rig with RK4 (see the module docstring).

    Parameters
    ----------
    x0 : ndarray (N_STATES,)
        Initial state.
    p0 : ndarray (N_PARAMS,)
        Packed parameters (copied; events change the copy).
    events, tones : ndarray (m, 3), (n, 3)
        Parameter steps and source tones.
    t0, dt : float
        Start time and step, s.
    n_steps, decimate : int
        Number of steps; keep every ``decimate``-th state.
    bounds : ndarray (N_STATES,)
        Divergence bounds (absolute, SI).
    out_t, out_x, out_aux : ndarray (n_out,), (n_out, N_STATES), (n_out, N_AUX)
        Outputs, ``n_out = n_steps // decimate + 1``.
    status : ndarray (3,)
        Output: steps done, index of the diverged state (-1: none), stop time.

    Returns
    -------
    int
        Number of output rows written.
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
def run_device(x0, p0, events, tones, t0, dt, n_steps, decimate, bounds,
               out_t, out_x, out_aux, status):
    """Integrate the device rig (DFIG against an ideal source); as :func:`run_grid`.

    The tones are rotating phasors, not a cos and a sin per tone and RK4 stage: the
    stage times of a step are ``t, t + dt/2, t + dt/2, t + dt``, so each tone's phasor is
    advanced twice per step by its half-step rotation ``exp(j w dt/2)`` (two complex
    multiplies) and re-evaluated exactly every :data:`RENORM_STEPS` steps (module
    docstring of :data:`RENORM_STEPS`). Agrees with :func:`emt.devices.dfig.model.rhs_device` to
    round-off.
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
    nt = tones.shape[0]
    w1 = p[P_W1]
    wdq = np.empty(nt)
    hr = np.empty(nt)
    hi = np.empty(nt)
    zr = np.empty(nt)
    zi = np.empty(nt)
    tone_setup(tones, w1, dt, wdq, hr, hi)
    h2 = 0.5 * dt
    k_ev = apply_events(t0, dt, events, 0, p)
    tr, ti = tones_at(tones, t0, wdq, zr, zi)
    vd, vq = source_fundamental(p)
    rhs_device_at(x, p, vd + tr, vq + ti, k1, aux)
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
        # tr, ti: the tones at t; then at t + dt/2 and t + dt
        rhs_device_at(x, p, vd + tr, vq + ti, k1, aux)
        hr_, hi_ = advance(zr, zi, hr, hi)
        for i in range(n):
            xs[i] = x[i] + h2 * k1[i]
        rhs_device_at(xs, p, vd + hr_, vq + hi_, k2, aux)
        for i in range(n):
            xs[i] = x[i] + h2 * k2[i]
        rhs_device_at(xs, p, vd + hr_, vq + hi_, k3, aux)
        tr, ti = advance(zr, zi, hr, hi)
        for i in range(n):
            xs[i] = x[i] + dt * k3[i]
        rhs_device_at(xs, p, vd + tr, vq + ti, k4, aux)
        for i in range(n):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        bad = check_bounds(x, bounds)
        tn = t0 + (k + 1) * dt
        if bad >= 0 or (k + 1) % decimate == 0:
            rhs_device_at(x, p, vd + tr, vq + ti, k1, aux)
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
