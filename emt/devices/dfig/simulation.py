"""Time-domain runs: the Python wrapper around the kernels.

:func:`simulate` runs the grid-connected rig from its operating point; :func:`simulate_device`
runs the DFIG alone against an ideal source (the sweep's rig). After a run the wrapper
reports divergence (time and state named; waveforms up to then kept) and checks the DC-link
energy balance ``0.5 C (V_dc(t)^2 - V_dc(0)^2) = int (P_gsc - P_rsc) dt``.

Runs of any length: :func:`simulate_stream` integrates in chunks of a bounded number of rows
(the kernel continues from the last state and time of the previous chunk, so the result is
the one-piece run's, bit for bit in the states) and hands each chunk to a sink
(:mod:`emt.recording`: in memory, NPZ parts on disk, or nothing); the divergence check, the
energy balance and the converters' run-time limits (:func:`.ratings.run_extremes`) are
carried across chunks. Its memory does not grow with the run's length. :func:`simulate`
keeps everything in memory and refuses, before it starts, a record that would not fit.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from emt.errors import InputError
from emt.recording import WORK_BYTES_PER_ROW, MemorySink, RecordEstimate, human_bytes
from emt.scenario import Scenario
from emt.seam import TerminalRun
from emt.stepping import tone_table

from . import kernel
from . import model as m
from .channels import _record_names, channel_names, channels
from .equilibrium import OperatingPoint, operating_point
from .events import event_table
from .packing import state_scales
from .params import Params
from .run_checks import ENERGY_RTOL, RunChecks, dc_energy_error

__all__ = ["ENERGY_RTOL", "RunSummary", "SimResult", "channel_names", "channels",
           "dc_energy_error", "estimate_record", "simulate", "simulate_device",
           "simulate_stream"]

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


def _params(scenario_or_params) -> Params:
    """The DFIG parameters of a scenario, or the parameters themselves (the seam's calls)."""
    return getattr(scenario_or_params, "params", scenario_or_params)


def _meta(scenario_or_params) -> dict:
    meta = getattr(scenario_or_params, "meta", None)
    return meta() if callable(meta) else {}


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
    return _params(scenario).solver.bound_pu * state_scales(_params(scenario))


@dataclasses.dataclass(frozen=True)
class RunSummary:
    """How a streamed run ended (:func:`simulate_stream`).

    Attributes
    ----------
    status : str
        ``complete``, ``diverged`` or ``interrupted``.
    t_stop : float
        Time of the last step done (and recorded), s.
    steps : int
        Integration steps done.
    rows : int
        Rows handed to the sink.
    diverged_state : str or None
        Name of the state that left its bound or became non-finite.
    dc_energy_error : float
        Relative DC-link energy-balance error over the whole run (module docstring).
    extremes : Mapping
        :func:`emt.devices.dfig.ratings.run_extremes` over the whole run.
    warnings : list of str
        Named run-time warnings (divergence, energy balance, DC voltage, modulation).
    """

    status: str
    t_stop: float
    steps: int
    rows: int
    diverged_state: str | None
    dc_energy_error: float
    extremes: Mapping
    warnings: list

    def to_json(self) -> dict:
        return {"status": self.status, "t_stop": self.t_stop, "steps": self.steps,
                "rows": self.rows, "diverged_state": self.diverged_state,
                "dc_energy_error": self.dc_energy_error, "extremes": dict(self.extremes),
                "warnings": list(self.warnings)}


def _steps(t_end, dt, decimate) -> tuple[float, int, int]:
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise InputError(f"t_end must be > 0 s, got {t_end!r}")
    if not (np.isfinite(dt) and 0 < dt <= 50e-6):
        raise InputError(f"dt must be in (0, 5e-05] s, got {dt!r}")
    if (isinstance(decimate, float) and decimate != int(decimate)) or int(decimate) < 1:
        raise InputError(f"decimate must be an integer >= 1, got {decimate!r}")
    return float(dt), round(t_end / dt), int(decimate)


def estimate_record(scenario: Scenario, t_end: float, *, dt: float | None = None,
                    decimate: int | None = None, record=None) -> RecordEstimate:
    """What :func:`simulate_stream` will record, without running anything.

    Raises
    ------
    InputError
        Bad ``t_end``, ``dt``, ``decimate`` or channel names.
    """
    sv = _params(scenario).solver
    dt, n_steps, decimate = _steps(t_end, sv.dt_s if dt is None else float(dt),
                                   sv.decimate if decimate is None else decimate)
    return RecordEstimate(n_steps=n_steps, decimate=decimate,
                          rows=n_steps // decimate + 1, channels=_record_names(record))


def simulate_stream(scenario: Scenario, t_end: float, sink, *, dt: float | None = None,
                    events: Sequence = (), decimate: int | None = None,
                    op: OperatingPoint | None = None, record=None,
                    rows_per_chunk: int | None = None,
                    should_stop: Callable[[], bool] | None = None) -> RunSummary:
    """Run the grid-connected rig in chunks, handing each chunk's rows to ``sink``.

    Parameters
    ----------
    scenario, t_end, dt, events, decimate, op
        As :func:`simulate`.
    sink : object
        ``sink.write(t, {channel: values})`` per chunk (see :mod:`emt.recording`).
        The sink is not closed here.
    record : sequence of str, optional
        Channels to record (default all of :func:`channel_names`). The checks use the
        kernel's full state whatever is recorded.
    rows_per_chunk : int, optional
        Rows per chunk (default: :data:`emt.recording.MEMORY_BUDGET_BYTES` worth).
    should_stop : callable, optional
        Asked between chunks; True ends the run with status ``interrupted``. A
        ``KeyboardInterrupt`` between or during chunks does the same.

    Returns
    -------
    RunSummary
    """
    params = _params(scenario)
    est = estimate_record(scenario, t_end, dt=dt, decimate=decimate, record=record)
    dt = params.solver.dt_s if dt is None else float(dt)
    rows_per_chunk = _rows_per_chunk(rows_per_chunk, est.rows)
    op, p, table = _grid_inputs(params, events, op)
    run = _Chunks(op.x0, p, table, _bounds(scenario), dt, est.n_steps, est.decimate,
                  rows_per_chunk * est.decimate)
    checks = RunChecks(params.dclink.c_f)
    rows_out, state, bad_name = 0, "complete", None
    try:
        while True:
            t, xs, aux, bad = run.integrate()
            checks.update(t, xs, aux)
            sink.write(t, channels(t, xs, aux, p[m.P_W1], est.channels))
            rows_out += t.size
            run.commit()
            if bad >= 0:
                bad_name, state = m.STATE_NAMES[bad], "diverged"
                break
            if run.done >= est.n_steps:
                break
            if should_stop is not None and should_stop():
                state = "interrupted"
                break
    except KeyboardInterrupt:
        state = "interrupted"
    t_stop = run.t_stop
    err, extremes, notes = checks.finish(bad_name, t_stop)
    return RunSummary(status=state, t_stop=t_stop, steps=run.done, rows=rows_out,
                      diverged_state=bad_name, dc_energy_error=err, extremes=extremes,
                      warnings=notes)


def _rows_per_chunk(rows_per_chunk: int | None, rows: int) -> int:
    """Rows per chunk of a streamed run of ``rows`` rows (default: the memory budget's)."""
    from emt.recording import MEMORY_BUDGET_BYTES

    if rows_per_chunk is None:
        rows_per_chunk = max(1024, MEMORY_BUDGET_BYTES // WORK_BYTES_PER_ROW)
    return max(1, min(int(rows_per_chunk), rows))


def _grid_inputs(params: Params, events, op: OperatingPoint | None):
    """``(op, packed parameters, event table)`` of a grid-connected run."""
    op = operating_point(params) if op is None else op
    p = np.ascontiguousarray(op.p_grid, dtype=float)
    table = event_table(params, events, ir_ref=complex(p[m.P_IRD_REF], p[m.P_IRQ_REF]),
                        icq_ref=p[m.P_ICQ_REF], v_src=op.v_bus, tm=p[m.P_TM])
    return op, p, table


class _Chunks:
    """The grid-connected kernel run chunk by chunk: each chunk continues from the last
    state and step of the previous one, in one set of output arrays (the memory of a run
    is that of one chunk)."""

    def __init__(self, x0, p, table, bounds, dt: float, n_steps: int, decimate: int,
                 chunk_steps: int):
        self.p, self.table, self.bounds, self.dt = p, table, bounds, dt
        self.n_steps, self.decimate, self.chunk_steps = n_steps, decimate, chunk_steps
        self.tones = m.empty_tones()
        self.buffers = kernel.allocate(min(chunk_steps, n_steps), decimate)
        self.x = np.ascontiguousarray(x0, dtype=float)
        self.done = 0       # steps done and handed on
        self.t_stop = 0.0   # time of the last step handed on, s
        self._rows = 0

    def integrate(self):
        """Integrate the next chunk: ``(t, states, aux, diverged state index or -1)`` of
        its new rows (views of the output arrays, valid until the next call)."""
        out_t, out_x, out_aux, status = self.buffers
        n = min(self.chunk_steps, self.n_steps - self.done)
        self._rows = rows = kernel.run_grid(self.x, self.p, self.table, self.tones,
                                            self.done * self.dt, self.dt, n, self.decimate,
                                            self.bounds, out_t, out_x, out_aux, status)
        # after the first chunk, row 0 repeats the previous chunk's last row
        sl = slice(0 if self.done == 0 else 1, rows)
        # the kernel's t0 + k dt differs from the one-piece run's (done + k) dt in the
        # last bit; the step count is exact, so rebuild t from it
        t = np.rint(out_t[sl] / self.dt) * self.dt
        return t, out_x[sl], out_aux[sl], int(status[1])

    def commit(self) -> None:
        """The chunk was handed on: the next one starts from its last state."""
        _, out_x, _, status = self.buffers
        self.done += int(status[0])
        self.t_stop = self.done * self.dt
        self.x = out_x[self._rows - 1].copy()


def _memory_limit() -> int:
    """Half of the memory available now (MemAvailable), or 4 GiB if unknown, bytes."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024 // 2
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):
        return 4 * 2**30


def simulate(scenario: Scenario, t_end: float, *, dt: float | None = None,
             events: Sequence = (), decimate: int | None = None,
             op: OperatingPoint | None = None, record=None) -> SimResult:
    """Run the grid-connected rig from its operating point, keeping the record in memory.

    Parameters
    ----------
    scenario : Scenario
    t_end : float
        End time, s.
    dt : float, optional
        RK4 step, s (default ``solver.dt_s``; at most 50 us).
    events : sequence
        :class:`.events.ParameterStep`, :class:`.events.VoltageDip` or
        ``"group.field=value@t"`` strings.
    decimate : int, optional
        Keep every n-th step (default ``solver.decimate``).
    op : OperatingPoint, optional
        A precomputed operating point of ``scenario``.
    record : sequence of str, optional
        Channels to keep (default all of :func:`channel_names`).

    Returns
    -------
    SimResult

    Raises
    ------
    InputError
        Bad arguments, or a record larger than half the memory available (the message
        gives the estimate; :func:`simulate_stream` with an on-disk sink has no such limit).
    """
    est = estimate_record(scenario, t_end, dt=dt, decimate=decimate, record=record)
    limit = _memory_limit()
    if est.work_bytes > limit:
        raise InputError(f"simulate: the run would record {est.describe()} and need "
                         f"about {human_bytes(est.work_bytes)} of memory, more than half the "
                         f"memory available ({human_bytes(2 * limit)}); stream it to disk "
                         "(emt.devices.dfig.simulation.simulate_stream, apsam simulate --out DIR), "
                         "decimate more or record fewer channels")
    sv = _params(scenario).solver
    dt = sv.dt_s if dt is None else float(dt)
    sink = MemorySink(est.channels)
    # one chunk: the kernel's arrays are the record (no joining of parts)
    summary = simulate_stream(scenario, t_end, sink, dt=dt, events=events,
                              decimate=est.decimate, op=op, record=record,
                              rows_per_chunk=est.rows + 1)
    if summary.status == "interrupted":
        raise KeyboardInterrupt
    if summary.diverged_state is not None:
        warnings.warn(f"run diverged at t = {summary.t_stop:.6g} s: state "
                      f"{summary.diverged_state} is non-finite or past its bound",
                      RuntimeWarning, stacklevel=2)
    elif summary.dc_energy_error > ENERGY_RTOL:
        warnings.warn(f"DC-link energy balance off by {summary.dc_energy_error:.2g} "
                      "(relative)", RuntimeWarning, stacklevel=2)
    t, chans = sink.arrays()
    return SimResult(t=t, channels=chans, diverged=summary.diverged_state is not None,
                     diverged_state=summary.diverged_state, t_stop=summary.t_stop,
                     dc_energy_error=summary.dc_energy_error,
                     meta={**_meta(scenario), "dt_s": dt, "decimate": int(est.decimate),
                           "events": [str(e) for e in events],
                           "warnings": list(summary.warnings)})


def simulate_device(scenario: Scenario, t_end: float, *, dt: float,
                    tones_hz: Sequence[float] = (), tone_phasors: Sequence[complex] = (),
                    t_record: float = 0.0, decimate: int = 1,
                    op: OperatingPoint | None = None) -> TerminalRun:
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
    TerminalRun
        Stationary-frame ``v_ab`` and ``i_ab`` (current into the DFIG).
    """
    tones = tone_table(tones_hz, tone_phasors)
    op = operating_point(_params(scenario)) if op is None else op
    t, _x, aux, bad, t_stop = _run(kernel.run_device, op.x0, op.p_device, np.zeros((0, 3)),
                                  tones, float(dt), t_end, decimate, _bounds(scenario))
    keep = t >= t_record - 1e-12
    t = t[keep]
    rot = np.exp(1j * op.p_device[m.P_W1] * t)
    v = (aux[keep, m.A_VT_D] + 1j * aux[keep, m.A_VT_Q]) * rot
    i = -(aux[keep, m.A_IG_D] + 1j * aux[keep, m.A_IG_Q]) * rot
    return TerminalRun(t=t, v_ab=v, i_ab=i, diverged=bad is not None, diverged_state=bad,
                     t_stop=t_stop)
