"""Time-domain runs: the Python wrapper around the kernels.

:func:`simulate` runs the grid-connected rig from its operating point; :func:`simulate_device`
runs the DFIG alone against an ideal source (the sweep's rig). After a run the wrapper
reports divergence (time and state named; waveforms up to then kept) and checks the DC-link
energy balance ``0.5 C (V_dc(t)^2 - V_dc(0)^2) = int (P_gsc - P_rsc) dt``.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence

import numpy as np

from apsam.errors import InputError

from . import kernel
from . import model as m
from .equilibrium import OperatingPoint, operating_point
from .events import event_table
from .packing import state_scales
from .scenario import Scenario

#: Relative tolerance of the DC energy balance: trapezoidal integration of the decimated
#: power (step <= 250 us) of signals whose fastest components are <= 1 kHz is accurate to
#: well below 1e-3 of the energy exchanged.
ENERGY_RTOL = 1e-3


@dataclasses.dataclass(frozen=True)
class SimResult:
    """Waveforms of a grid-connected run.

    Attributes
    ----------
    t : ndarray (n,)
        Time, s.
    channels : Mapping[str, ndarray]
        ``i_a, i_b, i_c`` (A, current from the terminal into the grid), ``p_w``, ``q_var``
        (delivered to the grid), ``v_dc`` (V), ``f_pll_hz``, the bus-frame dq quantities
        (``v_t_d``, ``i_g_d``, ...) and every state by name (SI).
    diverged : bool
        True if the run stopped early.
    diverged_state : str or None
        Name of the state that left its bound or became non-finite.
    t_stop : float
        Time the run ended, s.
    dc_energy_error : float
        Relative DC-link energy-balance error (see the module docstring).
    meta : Mapping
        Scenario, overrides, step, events.
    """

    t: np.ndarray
    channels: Mapping[str, np.ndarray]
    diverged: bool
    diverged_state: str | None
    t_stop: float
    dc_energy_error: float
    meta: Mapping = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class DeviceRun:
    """A device-rig run: stationary-frame space vectors (current into the DFIG).

    Attributes
    ----------
    t : ndarray (n,)
        Time, s.
    v_ab, i_ab : ndarray (n,), complex
        Terminal voltage (V) and current into the DFIG (A), stationary frame.
    diverged : bool
    diverged_state : str or None
    t_stop : float
    """

    t: np.ndarray
    v_ab: np.ndarray
    i_ab: np.ndarray
    diverged: bool = False
    diverged_state: str | None = None
    t_stop: float = 0.0


def _run(run, x0, p, events, tones, dt, t_end, decimate, bounds):
    if not (np.isfinite(t_end) and t_end > 0):
        raise InputError(f"t_end must be > 0 s, got {t_end!r}")
    if not (np.isfinite(dt) and 0 < dt <= 50e-6):
        raise InputError(f"dt must be in (0, 5e-05] s, got {dt!r}")
    decimate = int(decimate)
    if decimate < 1:
        raise InputError(f"decimate must be >= 1, got {decimate!r}")
    n_steps = round(t_end / dt)
    out_t, out_x, out_aux, status = kernel.allocate(n_steps, decimate)
    rows = run(np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(p, dtype=float),
               events, np.ascontiguousarray(tones, dtype=float), 0.0, float(dt), n_steps,
               decimate, bounds, out_t, out_x, out_aux, status)
    bad = int(status[1])
    name = m.STATE_NAMES[bad] if bad >= 0 else None
    if name is not None:
        warnings.warn(f"run diverged at t = {status[2]:.6g} s: state {name} is non-finite "
                      "or past its bound", RuntimeWarning, stacklevel=3)
    return out_t[:rows], out_x[:rows], out_aux[:rows], name, float(status[2])


def _bounds(scenario: Scenario) -> np.ndarray:
    return scenario.params.solver.bound_pu * state_scales(scenario.params)


def dc_energy_error(t, x, aux, c_f) -> float:
    """Relative DC-link energy-balance error of a run (see the module docstring)."""
    if t.size < 2:
        return 0.0
    e = 0.5 * c_f * (x[:, m.X_VDC] ** 2 - x[0, m.X_VDC] ** 2)
    pw = aux[:, m.A_P_GSC] - aux[:, m.A_P_RSC]
    dt = np.diff(t)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * dt * (pw[1:] + pw[:-1]))])
    scale = np.concatenate([[0.0], np.cumsum(0.5 * dt * (np.abs(aux[1:, m.A_P_GSC])
                                                          + np.abs(aux[:-1, m.A_P_GSC])))])
    scale = max(float(scale[-1]), 1e-300)
    return float(np.max(np.abs(e - integral)) / scale)


def simulate(scenario: Scenario, t_end: float, *, dt: float | None = None,
             events: Sequence = (), decimate: int | None = None,
             op: OperatingPoint | None = None) -> SimResult:
    """Run the grid-connected rig from its operating point.

    Parameters
    ----------
    scenario : Scenario
    t_end : float
        End time, s.
    dt : float, optional
        RK4 step, s (default ``solver.dt_s``; at most 50 us).
    events : sequence
        :class:`emt.events.ParameterStep`, :class:`emt.events.VoltageDip` or
        ``"group.field=value@t"`` strings.
    decimate : int, optional
        Keep every n-th step (default ``solver.decimate``).
    op : OperatingPoint, optional
        A precomputed operating point of ``scenario``.

    Returns
    -------
    SimResult
    """
    sv = scenario.params.solver
    dt = sv.dt_s if dt is None else float(dt)
    decimate = sv.decimate if decimate is None else decimate
    op = operating_point(scenario.params) if op is None else op
    p = op.p_grid
    table = event_table(scenario.params, events, ir_ref=complex(p[m.P_IRD_REF],
                                                                p[m.P_IRQ_REF]),
                        icq_ref=p[m.P_ICQ_REF], v_src=op.v_bus, tm=p[m.P_TM])
    t, x, aux, bad, t_stop = _run(kernel.run_grid, op.x0, p, table, m.empty_tones(), dt,
                                  t_end, decimate, _bounds(scenario))
    err = dc_energy_error(t, x, aux, scenario.params.dclink.c_f)
    if bad is None and err > ENERGY_RTOL:
        warnings.warn(f"DC-link energy balance off by {err:.2g} (relative)", RuntimeWarning,
                      stacklevel=2)
    return SimResult(t=t, channels=channels(t, x, aux, p[m.P_W1]), diverged=bad is not None,
                     diverged_state=bad, t_stop=t_stop, dc_energy_error=err,
                     meta={**scenario.meta(), "dt_s": dt, "decimate": int(decimate),
                           "events": [str(e) for e in events]})


def channels(t, x, aux, w1) -> dict:
    """Named output channels from the kernel's state and aux rows (SI)."""
    rot = np.exp(1j * w1 * t)
    ig = (aux[:, m.A_IG_D] + 1j * aux[:, m.A_IG_Q]) * rot
    vt = aux[:, m.A_VT_D] + 1j * aux[:, m.A_VT_Q]
    igdq = aux[:, m.A_IG_D] + 1j * aux[:, m.A_IG_Q]
    s = 1.5 * vt * np.conj(igdq)
    out = {
        "i_a": ig.real,
        "i_b": (ig * np.exp(-2j * math.pi / 3)).real,
        "i_c": (ig * np.exp(2j * math.pi / 3)).real,
        "p_w": s.real,
        "q_var": s.imag,
        "v_dc": x[:, m.X_VDC].copy(),
        "f_pll_hz": aux[:, m.A_W_PLL] / (2 * math.pi),
    }
    for k, name in enumerate(m.AUX_NAMES):
        out.setdefault(name, aux[:, k].copy())
    for k, name in enumerate(m.STATE_NAMES):
        out.setdefault(name, x[:, k].copy())
    return out


def simulate_device(scenario: Scenario, t_end: float, *, dt: float,
                    tones_hz: Sequence[float] = (), tone_phasors: Sequence[complex] = (),
                    t_record: float = 0.0, decimate: int = 1,
                    op: OperatingPoint | None = None) -> DeviceRun:
    """Run the DFIG alone against an ideal three-phase source.

    The source is the grid-connected operating point's terminal voltage (same angle, bus
    frame) plus ``sum_k tone_phasors[k] exp(j 2 pi tones_hz[k] t)`` (space vectors, V;
    frequencies may be negative). The run starts from the device's equilibrium against that
    source, which is the grid-connected one, so without tones it stays put.

    Parameters
    ----------
    scenario : Scenario
    t_end : float
        End time, s.
    dt : float
        RK4 step, s (<= 50 us).
    tones_hz : sequence of float
        Tone frequencies, Hz (stationary frame).
    tone_phasors : sequence of complex
        Tone amplitudes (space vector, V) at t = 0.
    t_record : float
        Only samples with ``t >= t_record`` are returned, s.
    decimate : int
        Keep every n-th step.
    op : OperatingPoint, optional
        Precomputed operating point of ``scenario``.

    Returns
    -------
    DeviceRun
        Stationary-frame ``v_ab`` and ``i_ab`` (current into the DFIG).
    """
    f = np.atleast_1d(np.asarray(tones_hz, dtype=float))
    a = np.atleast_1d(np.asarray(tone_phasors, dtype=complex))
    if f.shape != a.shape:
        raise InputError(f"tones_hz has {f.size} values but tone_phasors has {a.size}")
    if not (np.isfinite(f).all() and np.isfinite(a).all()):
        raise InputError("tones must be finite")
    tones = np.column_stack([f, a.real, a.imag]) if f.size else m.empty_tones()
    op = operating_point(scenario.params) if op is None else op
    t, _x, aux, bad, t_stop = _run(kernel.run_device, op.x0, op.p_device, np.zeros((0, 3)),
                                  tones, float(dt), t_end, decimate, _bounds(scenario))
    keep = t >= t_record - 1e-12
    t = t[keep]
    rot = np.exp(1j * op.p_device[m.P_W1] * t)
    v = (aux[keep, m.A_VT_D] + 1j * aux[keep, m.A_VT_Q]) * rot
    i = -(aux[keep, m.A_IG_D] + 1j * aux[keep, m.A_IG_Q]) * rot
    return DeviceRun(t=t, v_ab=v, i_ab=i, diverged=bad is not None, diverged_state=bad,
                     t_stop=t_stop)
