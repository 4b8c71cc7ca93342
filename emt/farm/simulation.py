"""Time-domain runs of devices + network from the operating point of the whole.

The step must resolve the network's own modes (series L with shunt C): RK4 is stable for
``|lambda dt| < 2.78`` and accurate far inside; :func:`fastest_mode` gives ``|lambda|max`` of
the linearised whole so that a caller can check ``dt`` (``tests/test_farm.py`` does).

Runs of any length: :func:`simulate_stream` integrates in chunks of a bounded number of
recorded rows and hands each chunk's channels (:func:`record_channels`: per device its
current into its branch and its DC-link voltage, per bus its voltage) to a sink of
:mod:`emt.recording` (in memory, or NPZ parts on disk), as the single device's runs do; the
chunks continue each other exactly (same states, same steps), so the record is the one
run's whatever the chunk size.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from emt.errors import InputError

from .equilibrium import FarmOperatingPoint
from .packing import FarmPack

#: Divergence bound, in multiples of each state's scale.
BOUND_SCALES = 50.0


@dataclasses.dataclass(frozen=True)
class FarmRun:
    """A run: ``t`` (n,), s; ``x`` (n, n_states), SI; ``i_g`` (n, n_dev) complex, each
    device's current into its branch (one unit, on its own side, A); ``i_bus`` (n, n_dev)
    complex, what each entry injects into its bus (all its units, bus side, A);
    ``diverged``, ``diverged_state``, ``t_stop``."""

    t: np.ndarray
    x: np.ndarray
    i_g: np.ndarray
    i_bus: np.ndarray
    diverged: bool
    diverged_state: str | None
    t_stop: float


def simulate(fp: FarmPack, op: FarmOperatingPoint, t_end: float, *, dt: float = 20e-6,
             decimate: int = 1, x_start: np.ndarray | None = None,
             tones: np.ndarray | None = None, t0: float = 0.0) -> FarmRun:
    """Run devices + network with RK4 from ``x_start`` (default: the operating point).

    Parameters
    ----------
    t_end : float
        Duration, s (``round(t_end / dt)`` steps).
    tones : ndarray (n, 4), optional
        Tones on fixed-voltage buses, rows ``[bus, f_hz, re_V, im_V]``
        (:func:`.kernel.farm_rhs`); default none.
    t0 : float
        Time of the first row, s (the tones' phase reference is t = 0).

    Raises
    ------
    InputError
        For a non-positive ``t_end``, ``dt`` or ``decimate``.
    ValueError
        For a tone row on a bus whose voltage is a state, or not a bus.
    """
    from . import kernel as kn

    if not (t_end > 0 and dt > 0 and int(decimate) >= 1):
        raise InputError(f"simulate: t_end ({t_end!r} s), dt ({dt!r} s) must be > 0 and "
                         f"decimate ({decimate!r}) >= 1")
    tones = np.zeros((0, 4)) if tones is None else np.ascontiguousarray(tones, dtype=float)
    if tones.ndim != 2 or tones.shape[1] != 4:
        raise ValueError(f"tones must be (n, 4) rows [bus, f_hz, re, im], got {tones.shape}")
    if tones.size:
        bus = tones[:, kn.TONE_BUS]
        n_bus = fp.bus_int.shape[0]
        if not np.all((bus == np.round(bus)) & (bus >= 0) & (bus < n_bus)):
            raise ValueError("a tone names no bus")
        if np.any(fp.bus_int[bus.astype(np.int64), kn.BUS_X] >= 0):
            raise ValueError("a tone names a bus whose voltage is a state (tones go on "
                             "fixed-voltage buses only)")
    x0 = op.x0 if x_start is None else np.asarray(x_start, dtype=float)
    return _run(fp, op.pdev, x0, float(t0), dt, round(t_end / dt), int(decimate), tones)


def _run(fp: FarmPack, pdev, x0, t0: float, dt: float, n_steps: int, decimate: int,
         tones) -> FarmRun:
    """One call of :func:`.kernel.run_farm` (``n_steps`` steps from ``x0`` at ``t0``)."""
    from . import kernel as kn

    n_out = n_steps // decimate + 2
    out_t = np.zeros(n_out)
    out_x = np.zeros((n_out, x0.size))
    out_ig = np.zeros((n_out, len(fp.units), 2))
    status = np.zeros(3)
    bounds = BOUND_SCALES * fp.scales
    rows = kn.run_farm(x0, pdev, *fp.kernel_args(), tones, t0, dt, n_steps, decimate,
                       bounds, out_t, out_x, out_ig, status)
    ig = out_ig[:rows, :, 0] + 1j * out_ig[:rows, :, 1]
    bad = int(status[1])
    return FarmRun(t=out_t[:rows], x=out_x[:rows], i_g=ig, i_bus=ig * fp.dev_f[:, 1],
                   diverged=bad >= 0, diverged_state=fp.names[bad] if bad >= 0 else None,
                   t_stop=float(status[2]))


def record_channels(fp: FarmPack) -> tuple[str, ...]:
    """Channels of a network run's record: per device ``NAME.i_g_d``, ``NAME.i_g_q`` (its
    current into its branch, one unit, its side, A) and ``NAME.v_dc`` (DC-link voltage, V);
    per bus with a voltage state ``BUS.v_d``, ``BUS.v_q`` (V); dq frame of the infinite
    bus."""
    names = [f"{u.name}.{c}" for u in fp.units for c in ("i_g_d", "i_g_q", "v_dc")]
    names += [f"{bus.name}.{c}" for b, bus in enumerate(fp.network.buses)
              if fp.bus_int[b, 0] >= 0 for c in ("v_d", "v_q")]
    return tuple(names)


def _channels(fp: FarmPack, run: FarmRun, names: Sequence[str]) -> dict:
    from emt.devices.dfig.model import N_STATES, X_VDC

    out = {}
    for k, u in enumerate(fp.units):
        for c, val in (("i_g_d", lambda k=k: run.i_g[:, k].real),
                       ("i_g_q", lambda k=k: run.i_g[:, k].imag),
                       ("v_dc", lambda k=k: run.x[:, k * N_STATES + X_VDC])):
            if f"{u.name}.{c}" in names:
                out[f"{u.name}.{c}"] = np.ascontiguousarray(val())
    for b, bus in enumerate(fp.network.buses):
        o = fp.bus_int[b, 0]
        for c, j in (("v_d", 0), ("v_q", 1)):
            if o >= 0 and f"{bus.name}.{c}" in names:
                out[f"{bus.name}.{c}"] = np.ascontiguousarray(run.x[:, o + j])
    return out


def bytes_per_row(fp: FarmPack, n_channels: int) -> int:
    """Working memory of one recorded row while a chunk is built, bytes: the kernel's
    output (``t``, every state, each device's current) and the channels taken from it."""
    return 8 * (1 + fp.n_states + 2 * len(fp.units) + 2 * n_channels)


@dataclasses.dataclass(frozen=True)
class StreamSummary:
    """How a streamed run ended: ``status`` (``complete``, ``diverged`` or
    ``interrupted``), ``t_stop`` (time of the last step integrated, s), ``diverged_state``,
    ``rows`` recorded and each device's largest current into its branch, ``peak_i_g`` (A,
    one unit)."""

    status: str
    t_stop: float
    diverged_state: str | None
    rows: int
    peak_i_g: tuple[float, ...]

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def simulate_stream(fp: FarmPack, op: FarmOperatingPoint, t_end: float, sink, *,
                    dt: float = 20e-6, decimate: int = 1,
                    channels: Sequence[str] | None = None, rows_per_chunk: int = 100_000,
                    should_stop: Callable[[], bool] | None = None) -> StreamSummary:
    """Run devices + network from the operating point, the record in chunks to ``sink``.

    Parameters
    ----------
    sink : emt.recording sink
        ``sink.write(t, {channel: values})`` per chunk (``MemorySink``, ``PartsWriter``,
        ``NullSink``); not closed here.
    channels : sequence of str, optional
        Channels to record (default :func:`record_channels`).
    rows_per_chunk : int
        Most recorded rows per chunk (memory: :func:`bytes_per_row` each).
    should_stop : callable, optional
        Checked between chunks; True ends the run as ``interrupted``.

    Raises
    ------
    InputError
        For a non-positive ``t_end``, ``dt``, ``decimate`` or ``rows_per_chunk``, or an
        unknown channel.
    """
    if not (t_end > 0 and dt > 0 and int(decimate) >= 1 and int(rows_per_chunk) >= 2):
        raise InputError(f"simulate: t_end ({t_end!r} s), dt ({dt!r} s) must be > 0, "
                         f"decimate ({decimate!r}) >= 1 and rows_per_chunk >= 2")
    allowed = record_channels(fp)
    names = allowed if channels is None else tuple(channels)
    for c in names:
        if c not in allowed:
            raise InputError(f"network {fp.network.name!r} records no channel {c!r} "
                             f"(channels: {', '.join(allowed)})")
    decimate = int(decimate)
    n_steps = round(t_end / dt)
    # a chunk is a whole number of recorded rows, so the rows fall on the one run's steps
    chunk = (int(rows_per_chunk) - 1) * decimate
    tones = np.zeros((0, 4))
    x, done, rows = op.x0, 0, 0
    peaks = np.zeros(len(fp.units))
    status, bad, t_stop = "complete", None, 0.0
    while True:
        n = min(chunk, n_steps - done)
        run = _run(fp, op.pdev, x, done * dt, dt, n, decimate, tones)
        # times from the global step, as one run's (t0 + step dt rounds otherwise)
        steps = done + np.rint((run.t - done * dt) / dt).astype(np.int64)
        first = 0 if done == 0 else 1     # a chunk's first row is the previous one's last
        t = steps[first:] * dt
        sink.write(t, _channels(fp, dataclasses.replace(
            run, x=run.x[first:], i_g=run.i_g[first:]), names))
        rows += t.size
        if run.i_g.shape[0]:
            peaks = np.maximum(peaks, np.max(np.abs(run.i_g), axis=0))
        # where the integration stopped (the last step, recorded or not), as one run's
        t_stop = float((done + round((run.t_stop - done * dt) / dt)) * dt)
        if run.diverged:
            status, bad = "diverged", run.diverged_state
            break
        done += n
        x = run.x[-1]
        if done >= n_steps:
            break
        if should_stop is not None and should_stop():
            status = "interrupted"
            break
    return StreamSummary(status=status, t_stop=t_stop, diverged_state=bad, rows=rows,
                         peak_i_g=tuple(float(v) for v in peaks))


def fastest_mode(a: np.ndarray) -> float:
    """``max |lambda|`` of a state matrix, 1/s."""
    return float(np.max(np.abs(np.linalg.eigvals(a))))


def simulate_dip(fp: FarmPack, op: FarmOperatingPoint, depth: float, t0: float, t1: float,
                 t_end: float, *, dt: float = 20e-6, decimate: int = 1) -> FarmRun:
    """A run with the infinite bus's voltage times ``1 - depth`` from ``t0`` to ``t1`` (s).

    The whole sits at its operating point until ``t0`` (its equilibrium: nothing to
    integrate), so the run starts there; the dip is a run with the infinite bus's entry of
    the bus table scaled (every step recorded, so its end state is exact), the rest a run on
    the nominal network from that state. Times are absolute (the first row is ``t0``).

    Raises
    ------
    InputError
        Unless ``0 <= depth < 1``, ``0 <= t0 < t1 < t_end`` and ``t1 - t0`` is a whole
        number of steps ``dt`` (to 1e-9 of a step) and of ``decimate`` steps.
    """
    if not (0.0 <= depth < 1.0 and 0.0 <= t0 < t1 < t_end):
        raise InputError(f"dip {depth!r}@{t0!r}:{t1!r} with t_end {t_end!r}: need 0 <= depth "
                         "< 1 and 0 <= t0 < t1 < t_end (s)")
    n_dip = (t1 - t0) / dt
    if abs(n_dip - round(n_dip)) > 1e-9 * max(1.0, n_dip):
        raise InputError(f"dip of {t1 - t0:g} s is not a whole number of {dt:g} s steps")
    if round(n_dip) % int(decimate):
        # the record stays uniform across the dip's end (the ringdown fit needs it)
        raise InputError(f"dip of {round(n_dip)} steps is not a multiple of decimate "
                         f"{int(decimate)}")
    from . import kernel as kn

    bus_f = fp.bus_f.copy()
    inf = fp.bus_int[:, kn.BUS_X] < 0
    bus_f[inf, kn.BUS_VD] *= 1.0 - depth
    bus_f[inf, kn.BUS_VQ] *= 1.0 - depth
    first = simulate(dataclasses.replace(fp, bus_f=bus_f), op, t1 - t0, dt=dt)
    if first.diverged:
        return dataclasses.replace(first, t=first.t + t0, t_stop=first.t_stop + t0)
    rest = simulate(fp, op, t_end - t1, dt=dt, decimate=decimate, x_start=first.x[-1])
    keep = slice(0, None, int(decimate))
    # the rest's first row is the dip's last state (same time): kept once
    return FarmRun(t=np.concatenate((first.t[:-1][keep] + t0, rest.t + t1)),
                   x=np.concatenate((first.x[:-1][keep], rest.x)),
                   i_g=np.concatenate((first.i_g[:-1][keep], rest.i_g)),
                   i_bus=np.concatenate((first.i_bus[:-1][keep], rest.i_bus)),
                   diverged=rest.diverged, diverged_state=rest.diverged_state,
                   t_stop=rest.t_stop + t1)
