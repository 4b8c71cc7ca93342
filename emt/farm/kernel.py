"""Right-hand side and RK4 loop of a network with devices: every device and the network in
one jitted kernel (plain arrays; cost linear in the number of devices).

Frame and units: SI, space vectors of peak phase magnitude, the infinite bus's dq frame
``x_dq = x_ab exp(-j w1 t)`` (q leading d), as every device's own model.

State vector ``x`` (offsets in :class:`emt.farm.packing.FarmPack`):

* device k: its own states (``emt.devices.dfig.model``: ``N_STATES`` of them) at
  ``k * N_STATES``;
* branch j: its current ``i`` (A, on its ``to`` side, flowing from ``from`` to ``to``) and,
  with a series capacitor, that capacitor's voltage (V);
* bus b (not the infinite one): its voltage (V).

Equations (``w1`` the frame's speed; the ``j w1`` terms are the rotating frame's):

* branch: ``L di/dt = v_from / n - v_to - (R + j w1 L) i - v_c``,
  ``C dv_c/dt = i - j w1 C v_c``; ``n = tap v_kv(from) / v_kv(to)`` (ideal ratio on the
  ``from`` side), so the current leaving ``from`` is ``i / n`` (power-conserving);
* bus: ``C dv/dt = sum of currents in - G v - j w1 C v``;
* device k at bus b: its grid-connected right-hand side (``model.rhs_grid``: the device
  behind its own series branch, terminal voltage algebraic inside it) with its source voltage
  set to the bus voltage referred to its side, ``v_src = k_ref v_b``; it injects
  ``count k_ref i_g`` into bus b (``i_g`` its current into its branch, ``count`` identical
  units in parallel).

The device's source entries ``P_VSRC_D``, ``P_VSRC_Q`` of its packed row are overwritten
at every evaluation (the kernel's own copy of the rows in a run): this reuses the device's
right-hand side unchanged.

Tones on fixed-voltage buses (the infinite bus, the port buses of
:mod:`emt.farm.network_port`): row ``[bus, f_hz, re, im]`` of the ``tones`` table adds the
stationary-frame space vector ``(re + j im) exp(j 2 pi f t)`` (V) to that bus's voltage, i.e.
``(re + j im) exp(j (2 pi f - w1) t)`` in the dq frame (as the single-device rig's source,
``emt.devices.dfig.model._source``). The virtual multi-port sweep (``sweep.multiport``)
injects through them. With an empty table the arithmetic is the untoned kernel's.

Only what :mod:`emt.jacobian` differentiates is used (indexing, + - * /, comparisons on
integers; ``cos``/``sin`` of the time only, for the tones), so :mod:`emt.farm.linear`
linearises this very function.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numba import njit

from emt.devices.dfig.model import A_IG_D, A_IG_Q, N_AUX, N_STATES, P_VSRC_D, P_VSRC_Q, rhs_grid
from emt.jit_cache import drop_stale
from emt.stepping import check_bounds

_HERE = Path(__file__).resolve().parent
_DFIG = _HERE.parent / "devices" / "dfig"

drop_stale([_HERE / "kernel.py", _DFIG / "model.py", _HERE.parent / "stepping.py"],
           "farm_kernel_sources.sha1")

# integer columns of the topology tables
DEV_BUS = 0                    # dev_int: bus index
DEV_REF, DEV_GAIN = 0, 1       # dev_f: voltage referral k_ref, injection gain count*k_ref
BR_FROM, BR_TO, BR_X, BR_CAP = 0, 1, 2, 3   # br_int: buses, current offset, cap offset/-1
BR_R, BR_L, BR_INV_L, BR_INV_N, BR_INV_C = 0, 1, 2, 3, 4   # br_f
BUS_X = 0                      # bus_int: voltage offset, -1 for the infinite bus
BUS_INV_C, BUS_G, BUS_VD, BUS_VQ = 0, 1, 2, 3  # bus_f (fixed voltage: infinite bus)
TONE_BUS, TONE_F, TONE_RE, TONE_IM = 0, 1, 2, 3   # tones: bus (an integer), Hz, V, V
#: The devices' own source tones (none: a device's source is its bus voltage).
_NO_TONES = np.zeros((0, 3))


@njit(cache=True, inline="always")
def _bus_tones(t, tones, bus_int, w1, vb):
    """Add the tones (module docstring) to the voltages ``vb`` of fixed-voltage buses; a row
    naming a bus whose voltage is a state is skipped (callers refuse it). The rotation to
    the dq frame as the single-device rig's source (``emt.devices.dfig.model._source``)."""
    for k in range(tones.shape[0]):
        b = int(tones[k, TONE_BUS])
        if bus_int[b, BUS_X] < 0:
            ang = (2.0 * math.pi * tones[k, TONE_F] - w1) * t
            c = math.cos(ang)
            s = math.sin(ang)
            vb[b, 0] += tones[k, TONE_RE] * c - tones[k, TONE_IM] * s
            vb[b, 1] += tones[k, TONE_RE] * s + tones[k, TONE_IM] * c


@njit(cache=True, inline="always")
def farm_rhs(t, x, pdev, dev_int, dev_f, br_int, br_f, bus_int, bus_f, w1, tones,
             vb, inj, dx, aux):
    """``dx = f(t, x)`` of devices + network (see the module docstring).

    Parameters
    ----------
    t, w1 : float
        Time, s; frame speed, rad/s.
    x : ndarray (n,)
        State (SI).
    pdev : ndarray (n_dev, N_PARAMS)
        Packed device parameters; ``P_VSRC_*`` are overwritten here.
    dev_int, dev_f, br_int, br_f, bus_int, bus_f : ndarray
        Topology tables (column constants above).
    tones : ndarray (n_tones, 4)
        Tones on fixed-voltage buses, rows ``[bus, f_hz, re_V, im_V]`` (:func:`_bus_tones`).
    vb, inj : ndarray (n_bus, 2)
        Scratch: bus voltages and the currents into each bus, V, A.
    dx : ndarray (n,)
        Output: time derivatives.
    aux : ndarray (n_dev, N_AUX)
        Output: each device's algebraic outputs.
    """
    n_bus = bus_int.shape[0]
    for b in range(n_bus):
        o = bus_int[b, BUS_X]
        if o >= 0:
            vb[b, 0] = x[o]
            vb[b, 1] = x[o + 1]
        else:
            vb[b, 0] = bus_f[b, BUS_VD]
            vb[b, 1] = bus_f[b, BUS_VQ]
        inj[b, 0] = 0.0
        inj[b, 1] = 0.0
    _bus_tones(t, tones, bus_int, w1, vb)
    for k in range(dev_int.shape[0]):
        b = dev_int[k, DEV_BUS]
        o = k * N_STATES
        pk = pdev[k]
        kr = dev_f[k, DEV_REF]
        pk[P_VSRC_D] = kr * vb[b, 0]
        pk[P_VSRC_Q] = kr * vb[b, 1]
        ak = aux[k]
        rhs_grid(t, x[o:o + N_STATES], pk, _NO_TONES, dx[o:o + N_STATES], ak)
        g = dev_f[k, DEV_GAIN]
        inj[b, 0] += g * ak[A_IG_D]
        inj[b, 1] += g * ak[A_IG_Q]
    for j in range(br_int.shape[0]):
        fb = br_int[j, BR_FROM]
        tb = br_int[j, BR_TO]
        o = br_int[j, BR_X]
        oc = br_int[j, BR_CAP]
        r = br_f[j, BR_R]
        wl = w1 * br_f[j, BR_L]
        kn = br_f[j, BR_INV_N]
        i_d = x[o]
        i_q = x[o + 1]
        e_d = kn * vb[fb, 0] - vb[tb, 0] - r * i_d + wl * i_q
        e_q = kn * vb[fb, 1] - vb[tb, 1] - r * i_q - wl * i_d
        if oc >= 0:
            e_d = e_d - x[oc]
            e_q = e_q - x[oc + 1]
            ic = br_f[j, BR_INV_C]
            dx[oc] = ic * i_d + w1 * x[oc + 1]
            dx[oc + 1] = ic * i_q - w1 * x[oc]
        il = br_f[j, BR_INV_L]
        dx[o] = e_d * il
        dx[o + 1] = e_q * il
        inj[fb, 0] -= kn * i_d
        inj[fb, 1] -= kn * i_q
        inj[tb, 0] += i_d
        inj[tb, 1] += i_q
    for b in range(n_bus):
        o = bus_int[b, BUS_X]
        if o >= 0:
            ic = bus_f[b, BUS_INV_C]
            g = bus_f[b, BUS_G]
            dx[o] = ic * (inj[b, 0] - g * vb[b, 0]) + w1 * vb[b, 1]
            dx[o + 1] = ic * (inj[b, 1] - g * vb[b, 1]) - w1 * vb[b, 0]


@njit(cache=True)
def run_farm(x0, pdev0, dev_int, dev_f, br_int, br_f, bus_int, bus_f, w1, tones, t0, dt,
             n_steps, decimate, bounds, out_t, out_x, out_ig, status):
    """Integrate devices + network with classical RK4 (fixed step).

    Parameters as :func:`farm_rhs` (``tones`` its bus tone table, times absolute), plus:
    ``t0, dt`` start and step, s; ``n_steps``,
    ``decimate`` (keep every ``decimate``-th state); ``bounds`` (n,) divergence bounds
    (absolute, SI); outputs ``out_t`` (n_out,), ``out_x`` (n_out, n), ``out_ig``
    (n_out, n_dev, 2) each device's current into its branch (one unit, its side, A), and
    ``status`` = ``[steps done, diverged state or -1, stop time]``.

    The four stages run through one call of :func:`farm_rhs` (inlined once: five call
    sites would compile five copies of every device's right-hand side); a recorded row
    takes its outputs from the first stage of the next step, which evaluates the same
    state at the same time. ``x += dt/6 (k1 + 2 k2 + 2 k3 + k4)`` sums in that order.

    Returns
    -------
    int
        Number of output rows written.
    """
    n = x0.shape[0]
    n_dev = dev_int.shape[0]
    pdev = pdev0.copy()
    x = x0.copy()
    xs = x0.copy()
    kk = np.empty(n)
    acc = np.empty(n)
    aux = np.empty((n_dev, N_AUX))
    vb = np.empty((bus_int.shape[0], 2))
    inj = np.empty((bus_int.shape[0], 2))
    h2 = 0.5 * dt
    row = 0
    record = True            # the start is always recorded
    bad = -1
    status[1] = -1.0
    for step in range(n_steps + 1):
        t = t0 + step * dt
        for stage in range(4):
            ts = t if stage == 0 else (t + h2 if stage < 3 else t + dt)
            farm_rhs(ts, xs, pdev, dev_int, dev_f, br_int, br_f, bus_int, bus_f, w1, tones,
                     vb, inj, kk, aux)
            if stage == 0:
                if record:
                    out_t[row] = t
                    out_x[row, :] = x
                    for k in range(n_dev):
                        out_ig[row, k, 0] = aux[k, A_IG_D]
                        out_ig[row, k, 1] = aux[k, A_IG_Q]
                    row += 1
                if step == n_steps or bad >= 0:
                    status[0] = step
                    status[1] = bad
                    status[2] = t
                    return row
                for i in range(n):
                    acc[i] = kk[i]
                    xs[i] = x[i] + h2 * kk[i]
            elif stage < 3:
                a = h2 if stage == 1 else dt
                for i in range(n):
                    acc[i] += 2.0 * kk[i]
                    xs[i] = x[i] + a * kk[i]
            else:
                for i in range(n):
                    x[i] += dt / 6.0 * (acc[i] + kk[i])
                    xs[i] = x[i]
        bad = check_bounds(x, bounds)
        record = bad >= 0 or (step + 1) % decimate == 0
    return row
