"""Time-domain validation of predicted poles: EMT event studies and ringdown fits.

An event study runs the EMT model through an event (a parameter step, a voltage
disturbance, or a short default dip), fits the modes of the response with the matrix pencil
(:mod:`emt.modal`) on several bus-frame channels at once, and sets three numbers side by side
for the dominant (least damped oscillatory) mode:

* ``eigen``: the eigenvalue of the linearised model of the system *after* the event (every
  parameter at its final value), :func:`emt.closed_loop_eigen`;
* ``apsam``: the critical pole of the APSAM from a virtual frequency sweep of that system
  (optional; :func:`sweep.run_sweep` and :func:`apsam.assess.assess`);
* ``ringdown``: the fitted pole.

Frames. The channels fitted (``i_g_d``, ``i_g_q``, ``v_dc``, ``f_pll_hz``) are real
bus-frame (dq) quantities, so the fit gives the dq-frame pair ``sigma +- j w_d``. In the
stationary frame (phase currents) that mode shows at ``w1 + w_d`` and ``w1 - w_d``, the MSD
zero pair ``sigma + j(w1 +- w_d)`` of design.md item 5. Every pole reported here is the
stationary-frame pole of ONE branch, named ``"f1+fd"`` or ``"f1-fd"``: the branch on which the
fitted mode carries the larger phase-current amplitude (read from the fitted complex
amplitudes of ``i_g_d`` and ``i_g_q``, see :func:`branch_amplitudes`). The other branch is
given as ``imag_mirror``.

This module ties the packages together (like the command line): it imports :mod:`emt` and
:mod:`sweep` lazily; the numerical helpers below work on plain arrays.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence

import numpy as np
import scipy.ndimage

from apsam.app import models
from apsam.errors import InputError

__all__ = [
    "CHANNELS",
    "Excitation",
    "Pole",
    "RingdownFit",
    "ValidationResult",
    "branch_amplitudes",
    "choose_window",
    "dq_to_branch_pole",
    "mode_envelope",
    "oscillation_amplitude",
    "parse_disturb",
    "result_envelope",
    "result_spectrum",
    "run_validation",
    "stationary_to_branch",
    "window_spectrum",
]

#: Channels fitted together: bus-frame grid current (A), DC voltage (V), PLL frequency (Hz).
#: They share the system's poles; the fitter scales each to unit RMS, so units do not matter.
CHANNELS = ("i_g_d", "i_g_q", "v_dc", "f_pll_hz")

#: Default excitation: a 2 % dip of the source voltage for 20 ms at 0.2 s. Short enough to
#: be an impulse-like kick for modes of a few Hz (dq frame), large enough to lift the
#: response ~1e4 above the fitter's floating-point floor, small enough (well below 1 % of
#: rated current) to stay in the small-signal range.
DEFAULT_DIP = (0.02, 0.2, 0.22)

#: Kick added when parameter steps alone leave the system at its (unchanged) equilibrium, as
#: an Krp step does: a 1 % dip for 10 ms at the last step. It starts the growth of an
#: unstable case the way numerical noise does in the seed, only reproducibly.
KICK_DIP = (0.01, 0.01)

#: Response smaller than this (pu of rated current) counts as "not excited" (the fitter's
#: floor for float64 simulation data is ~1e-10 pu; the default dip gives ~1e-3 pu).
EXCITED_PU = 1e-6

#: The fit window ends where the oscillation amplitude reaches this fraction of rated
#: current ("a few % of rated"): beyond it the growth of an unstable case leaves the
#: small-signal range (second-order terms ~ amplitude^2 bias sigma). 5 %, not less: the
#: seed's own Cs step (1000 -> 600 uF) already starts a 2.4 % oscillation, and a fit of
#: that case run on to 27 % still gave sigma within 4e-4 1/s of the eigenvalue.
LIMIT_PU = 0.05

#: ... and starts where it exceeds this (above the numerical noise of the run).
FLOOR_PU = 1e-7

#: The fit starts this long after the last forced input (s): two cycles of 50 Hz, so the
#: window holds no switching instant of the event (a cut, not a taper; see emt.modal).
SETTLE_S = 0.04

#: Shortest acceptable window (s): a dq mode of a few Hz needs several periods for sigma
#: to +-0.05 1/s.
MIN_WINDOW_S = 0.8

#: Width of the trailing window of :func:`oscillation_amplitude` (s): one period of the
#: slowest dq-frame oscillation of interest (4 Hz).
AMPLITUDE_WIDTH_S = 0.25

#: Highest dq-frame frequency kept after decimation (Hz): the critical dq modes of both
#: scenarios lie below 56 Hz (38.6 and 286.6 rad/s); the pencil needs nothing above.
F_MAX_DQ_HZ = 60.0

#: Highest model order for the pencil: the response holds about ten pole pairs above the
#: floor; 24 poles leave room for spare noise poles and keep the fit to ~1 s on one core.
MAX_ORDER = 24

#: Smallest energy share for the dominant mode (spare poles carry much less, see emt.modal).
MIN_SHARE = 0.01


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Excitation:
    """The events of a study.

    Attributes
    ----------
    kind : str
        ``"parameter step"``, ``"voltage disturbance"`` or ``"default voltage dip"``
        (``"+ kick"`` appended when a kick was added to parameter steps).
    label : str
        One line naming every event.
    events : tuple
        The :mod:`emt.devices.dfig.events` objects, in the order given.
    t_quiet : float
        End of the last forced input (step time or end of a dip), s: the fit starts after it.
    """

    kind: str
    label: str
    events: tuple
    t_quiet: float

    def to_json(self) -> dict:
        return {"kind": self.kind, "label": self.label, "t_quiet_s": float(self.t_quiet),
                "events": [_event_json(e) for e in self.events]}


@dataclasses.dataclass(frozen=True)
class Pole:
    """A stationary-frame pole of the dominant mode on one branch.

    Attributes
    ----------
    real : float
        sigma, 1/s.
    imag : float
        omega, rad/s, stationary frame: ``w1 + w_d`` or ``w1 - w_d``.
    branch : str
        ``"f1+fd"`` or ``"f1-fd"``.
    f1_hz : float
        Fundamental, Hz.
    """

    real: float
    imag: float
    branch: str
    f1_hz: float

    @property
    def freq_hz(self) -> float:
        """``imag / 2 pi``, Hz."""
        return self.imag / (2.0 * math.pi)

    @property
    def omega_dq(self) -> float:
        """dq-frame frequency ``|imag - w1|``, rad/s."""
        return abs(self.imag - 2.0 * math.pi * self.f1_hz)

    @property
    def imag_mirror(self) -> float:
        """The other branch, ``2 w1 - imag``, rad/s (stationary)."""
        return 4.0 * math.pi * self.f1_hz - self.imag

    def to_json(self) -> dict:
        return {"real": float(self.real), "imag": float(self.imag),
                "freq_hz": float(self.freq_hz), "branch": self.branch,
                "frame": "stationary", "imag_mirror": float(self.imag_mirror),
                "freq_dq_hz": float(self.omega_dq / (2.0 * math.pi))}


@dataclasses.dataclass(frozen=True, eq=False)
class RingdownFit:
    """The fitted dominant mode.

    Attributes
    ----------
    pole : Pole
        Stationary-frame pole.
    sigma_std, omega_std : float
        One-sigma uncertainties (1/s, rad/s) from the fitter (white-noise Cramer-Rao bound;
        excludes model mismatch).
    fit_residual : float
        Relative RMS misfit of the whole fit over all channels, 1.
    channels : tuple of str
        Channels fitted together.
    window : tuple of float
        ``(t_start, t_stop)`` of the fitted window, s.
    order : int
        Model order (complex poles).
    damping_ratio : float
        ``-sigma/|s|`` of the stationary-frame pole, 1.
    branch_amplitudes : tuple of float
        Phase-current amplitude (A) of the mode on the ``f1+fd`` and ``f1-fd`` branches at
        the window start.
    fit : emt.modal.ModalFit
        The whole fit (dq frame), for plots.
    mode : emt.modal.Mode
        The dominant mode of ``fit`` (dq frame).
    """

    pole: Pole
    sigma_std: float
    omega_std: float
    fit_residual: float
    channels: tuple
    window: tuple
    order: int
    damping_ratio: float
    branch_amplitudes: tuple
    fit: object = dataclasses.field(repr=False)
    mode: object = dataclasses.field(repr=False)

    def to_json(self) -> dict:
        return {**self.pole.to_json(), "sigma_std": float(self.sigma_std),
                "omega_std": float(self.omega_std), "fit_residual": float(self.fit_residual),
                "channels": list(self.channels), "window_s": [float(w) for w in self.window],
                "order": int(self.order), "damping_ratio": float(self.damping_ratio),
                "method": self.fit.method, "fit_frame": "bus dq frame",
                "branch_amplitudes_a": {"f1+fd": float(self.branch_amplitudes[0]),
                                        "f1-fd": float(self.branch_amplitudes[1])}}


@dataclasses.dataclass(frozen=True, eq=False)
class ValidationResult:
    """An event study: the three poles, the excitation and the waveforms for the plots.

    Attributes
    ----------
    scenario : str
    overrides : tuple of str
        ``--set`` overrides (before the events).
    final_overrides : tuple of str
        Overrides describing the system after the events (what ``eigen`` and ``apsam`` use).
    excitation : Excitation
    eigen : Pole
    ringdown : RingdownFit
        Matrix-pencil fit (the reported one).
    prony : RingdownFit or None
        Prony fit of the same window, for comparison (None if it failed).
    apsam : Pole or None
        With ``apsam_raw`` the APSAM critical pole as estimated (its own branch).
    apsam_raw : dict or None
    t : ndarray
        Time of the run, s.
    i_a : ndarray
        Phase-A current (A, from the terminal into the grid).
    i_dq : ndarray
        Bus-frame grid current ``i_g_d + j i_g_q`` (A).
    t_end : float
        End time of the run, s.
    diverged : bool
    f1_hz : float
    """

    scenario: str
    overrides: tuple
    final_overrides: tuple
    excitation: Excitation
    eigen: Pole
    ringdown: RingdownFit
    prony: RingdownFit | None
    apsam: Pole | None
    apsam_raw: dict | None
    t: np.ndarray = dataclasses.field(repr=False)
    i_a: np.ndarray = dataclasses.field(repr=False)
    i_dq: np.ndarray = dataclasses.field(repr=False)
    t_end: float = 0.0
    diverged: bool = False
    f1_hz: float = 50.0

    def differences(self) -> dict:
        """Ringdown minus eigenvalue: ``d_sigma`` (1/s), ``d_freq_hz`` (Hz)."""
        return {"d_sigma": self.ringdown.pole.real - self.eigen.real,
                "d_freq_hz": self.ringdown.pole.freq_hz - self.eigen.freq_hz}

    def to_json(self) -> dict:
        return {"scenario": self.scenario, "overrides": list(self.overrides),
                "system_after_events": list(self.final_overrides),
                "excitation": self.excitation.to_json(),
                "t_end_s": float(self.t_end), "diverged": bool(self.diverged),
                "f1_hz": float(self.f1_hz),
                "eigen": self.eigen.to_json(),
                "ringdown": self.ringdown.to_json(),
                "ringdown_prony": None if self.prony is None else self.prony.to_json(),
                "apsam": None if self.apsam is None else {**self.apsam.to_json(),
                                                          "as_estimated": self.apsam_raw},
                "ringdown_minus_eigen": {k: float(v) for k, v in self.differences().items()}}


def _event_json(ev) -> dict:
    if hasattr(ev, "depth"):
        return {"type": "voltage dip", "depth": float(ev.depth), "t_start_s": float(ev.t_start),
                "t_end_s": float(ev.t_end)}
    return {"type": "parameter step", "key": ev.key, "value": float(ev.value),
            "t_s": float(ev.t)}


# --------------------------------------------------------------------------------------------
# Plain array functions
# --------------------------------------------------------------------------------------------


def parse_disturb(text: str):
    """``"MAG@T1:T2"`` -> a DFIG ``VoltageDip`` (source voltage times ``1 - MAG``
    from ``T1`` to ``T2`` s). InputError if malformed."""
    from emt.devices.dfig.events import VoltageDip

    mag, sep, window = str(text).partition("@")
    t1, sep2, t2 = window.partition(":")
    if not (sep and sep2):
        raise InputError(f"--disturb {text!r} must look like MAG@T1:T2 (e.g. 0.05@0.2:0.5)")
    try:
        values = float(mag), float(t1), float(t2)
    except ValueError:
        raise InputError(f"--disturb {text!r}: MAG, T1 and T2 must be numbers") from None
    if not all(math.isfinite(v) for v in values):
        raise InputError(f"--disturb {text!r}: values must be finite")
    return VoltageDip(*values)


def oscillation_amplitude(t: np.ndarray, x: np.ndarray, width_s: float) -> np.ndarray:
    """Half the peak-to-peak of each column of ``x`` over the trailing ``width_s`` (s), max
    over columns: an envelope of an oscillation that needs no frequency and ignores offsets.

    Parameters
    ----------
    t : ndarray (n,)
        Uniform sample times, s.
    x : ndarray (n,) or (n, channels)
        Real samples, any unit.
    width_s : float
        Trailing window, s (at least one period of the slowest oscillation).

    Returns
    -------
    ndarray (n,)
        Amplitude, unit of ``x``; at sample k it covers samples ``k - w + 1 .. k``.
    """
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    dt = float(t[1] - t[0])
    w = max(1, round(width_s / dt))
    # origin (w-1)//2 moves the filter window to end at the current sample (trailing).
    origin = (w - 1) // 2
    hi = scipy.ndimage.maximum_filter1d(x, w, axis=0, mode="nearest", origin=origin)
    lo = scipy.ndimage.minimum_filter1d(x, w, axis=0, mode="nearest", origin=origin)
    return 0.5 * np.max(hi - lo, axis=1)


def choose_window(t: np.ndarray, amplitude: np.ndarray, t_min: float, *,
                  floor: float, limit: float, t_max: float | None = None,
                  min_duration_s: float = MIN_WINDOW_S) -> tuple[float, float]:
    """Fit window: from where the amplitude is above ``floor`` (not before ``t_min``) to
    where it first reaches ``limit`` (or ``t_max``/the end).

    Parameters
    ----------
    t : ndarray (n,)
        Times, s.
    amplitude : ndarray (n,)
        Oscillation amplitude (e.g. :func:`oscillation_amplitude` in pu of rated).
    t_min : float
        Earliest start, s (after the last forced input).
    floor, limit : float
        Amplitude above the noise, and the end of the small-signal range (same unit).
    t_max : float, optional
        Latest stop, s.
    min_duration_s : float
        Shortest acceptable window, s.

    Returns
    -------
    (t_start, t_stop) : tuple of float, s

    Raises
    ------
    InputError
        If the response never rises above ``floor``, starts above ``limit`` or leaves a
        window shorter than ``min_duration_s``.
    """
    t = np.asarray(t, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    t_max = t[-1] if t_max is None else min(float(t_max), t[-1])
    after = (t >= t_min) & (t <= t_max)
    above = np.flatnonzero(after & (a > floor))
    if above.size == 0:
        raise InputError(f"the response after {t_min:g} s stays below {floor:g} pu: the "
                         "excitation did not excite the system (use --disturb or --event)")
    k0 = above[0]
    if a[k0] >= limit:
        raise InputError(f"the response at {t[k0]:g} s is already {a[k0]:.3g} pu of rated, "
                         f"above the small-signal limit {limit:g}: use a smaller excitation")
    over = np.flatnonzero((t > t[k0]) & (t <= t_max) & (a >= limit))
    t1 = float(t[over[0]]) if over.size else float(t_max)
    t0 = float(t[k0])
    if t1 - t0 < min_duration_s:
        raise InputError(f"the small-signal window [{t0:.3g}, {t1:.3g}] s is shorter than "
                         f"{min_duration_s:g} s (the response grows past {limit:g} pu of "
                         "rated too fast): use a smaller excitation or a longer --t-end")
    return t0, t1


def branch_amplitudes(amp_d: complex, amp_q: complex) -> tuple[float, float]:
    """Stationary-frame amplitudes of a dq mode on its two branches.

    A mode contributing ``Re(A_d e^{st})`` to ``x_d`` and ``Re(A_q e^{st})`` to ``x_q``
    (``s = sigma + j w_d``, ``w_d > 0``) is, as the complex dq vector ``x_d + j x_q``,
    ``(A_d + j A_q)/2 e^{st} + conj(A_d - j A_q)/2 e^{conj(s) t}``; times ``e^{j w1 t}`` it
    shows in the stationary frame at ``w1 + w_d`` and ``w1 - w_d``.

    Returns
    -------
    (a_plus, a_minus) : tuple of float
        ``|A_d + j A_q|/2`` at ``w1 + w_d`` and ``|A_d - j A_q|/2`` at ``w1 - w_d`` (unit of
        the amplitudes; also the phase-current amplitude of each component).
    """
    return abs(amp_d + 1j * amp_q) / 2.0, abs(amp_d - 1j * amp_q) / 2.0


def dq_to_branch_pole(s_dq: complex, f1_hz: float, branch: str) -> Pole:
    """dq-frame pole ``sigma + j w_d`` -> stationary pole on ``branch`` (``"f1+fd"`` or
    ``"f1-fd"``): ``sigma + j(w1 +- |w_d|)``."""
    w1 = 2.0 * math.pi * f1_hz
    wd = abs(complex(s_dq).imag)
    if branch == "f1+fd":
        imag = w1 + wd
    elif branch == "f1-fd":
        imag = w1 - wd
    else:
        raise InputError(f"branch must be 'f1+fd' or 'f1-fd', got {branch!r}")
    return Pole(real=float(complex(s_dq).real), imag=float(imag), branch=branch,
                f1_hz=float(f1_hz))


def stationary_to_branch(real: float, imag: float, f1_hz: float, branch: str) -> Pole:
    """A stationary-frame MSD zero ``real + j imag`` on the requested branch: itself, or its
    mirror ``real + j(2 w1 - imag)`` (the same dq mode, design.md item 5)."""
    w1 = 2.0 * math.pi * f1_hz
    return dq_to_branch_pole(complex(real, imag - w1), f1_hz, branch)


def window_spectrum(t: np.ndarray, x: np.ndarray, pad: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """One-sided amplitude spectrum of a real signal over its samples (Hann window).

    Parameters
    ----------
    t : ndarray (n,)
        Uniform times, s.
    x : ndarray (n,)
        Samples (e.g. the phase-A current, A).
    pad : int
        Zero-padding factor (interpolates the spectrum; adds no resolution).

    Returns
    -------
    (freq_hz, amplitude) : tuple of ndarray
        Frequencies (Hz) and the amplitude of a sinusoid at each bin (unit of ``x``; the
        Hann window's coherent gain 1/2 is divided out).
    """
    x = np.asarray(x, dtype=float)
    n = x.size
    if n < 8:
        raise InputError("the spectrum needs at least 8 samples")
    dt = float(t[1] - t[0])
    win = np.hanning(n)
    nfft = int(pad) * n
    spec = np.fft.rfft(x * win, nfft)
    return np.fft.rfftfreq(nfft, dt), 2.0 * np.abs(spec) / win.sum()


def mode_envelope(t: np.ndarray, t0: float, sigma: float, a_plus: float, a_minus: float,
                  i_eq: float) -> tuple[np.ndarray, np.ndarray]:
    """Envelope of a phase current carrying an equilibrium and one fitted dq mode.

    ``i_a = Re((I_eq + c+ e^{(sigma + j w_d)(t-t0)} + c- e^{(sigma - j w_d)(t-t0)}) e^{j w1 t})``
    has peaks between ``|I_eq| - E(t)`` and ``|I_eq| + E(t)``, ``E = (|c+| + |c-|)
    e^{sigma (t - t0)}`` (the beat of the mode against the fundamental).

    Parameters
    ----------
    t : ndarray
        Times, s.
    t0 : float
        Reference time of the amplitudes, s.
    sigma : float
        Real part of the mode, 1/s.
    a_plus, a_minus : float
        ``|c+|``, ``|c-|`` (A), see :func:`branch_amplitudes`.
    i_eq : float
        Magnitude of the equilibrium current space vector, A.

    Returns
    -------
    (upper, lower) : tuple of ndarray
        ``|I_eq| + E(t)`` and ``|I_eq| - E(t)``, A.
    """
    e = (a_plus + a_minus) * np.exp(sigma * (np.asarray(t, dtype=float) - t0))
    return i_eq + e, i_eq - e


def result_envelope(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, upper, lower)`` of :func:`mode_envelope` over a result's fitted window (A)."""
    ring = result.ringdown
    t0w, t1w = ring.window
    keep = (result.t >= t0w) & (result.t <= t1w)
    t = result.t[keep]
    # the window mean of the d and q currents stands for the equilibrium (the fit's offset)
    i_eq = abs(complex(ring.fit.offset[0]) + 1j * complex(ring.fit.offset[1]))
    up, lo = mode_envelope(t, ring.fit.t0, ring.mode.sigma, *ring.branch_amplitudes, i_eq)
    return t, up, lo


def result_spectrum(result) -> tuple[np.ndarray, np.ndarray]:
    """:func:`window_spectrum` of the phase-A current over the fitted window (Hz, A)."""
    t0w, t1w = result.ringdown.window
    keep = (result.t >= t0w) & (result.t <= t1w)
    return window_spectrum(result.t[keep], result.i_a[keep])


# --------------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------------


def rated_current_peak(params) -> float:
    """Peak phase current at rated power and voltage (A): the machine's current base,
    :func:`emt.devices.dfig.packing.bases`."""
    from emt.devices.dfig.packing import bases

    return bases(params).i_peak


def _events_end(events) -> float:
    ends = [getattr(e, "t_end", None) if hasattr(e, "depth") else e.t for e in events]
    return max(ends) if ends else 0.0


def _final_overrides(events) -> tuple[str, ...]:
    steps = sorted((e for e in events if not hasattr(e, "depth")), key=lambda e: e.t)
    return tuple(f"{e.key}={e.value!r}" for e in steps)


def _label(events) -> str:
    parts = []
    for e in events:
        if hasattr(e, "depth"):
            parts.append(f"{100 * e.depth:g} % source-voltage dip {e.t_start:g}-{e.t_end:g} s")
        else:
            parts.append(f"{e.key}={e.value:g} at {e.t:g} s")
    return "; ".join(parts)


def _simulate(scenario, t_end, events, op):
    import emt

    with warnings.catch_warnings():
        # A diverging unstable case is expected: the window ends before, and the result
        # says so (``diverged``).
        warnings.simplefilter("ignore", RuntimeWarning)
        return emt.simulate(scenario, t_end, events=events, decimate=None, op=op)


def _amplitude_pu(res, i_base, t_from):
    """Oscillation amplitude of the grid current (pu of rated) from ``t_from`` (s) on, zero
    before: the forced part of the response (the event itself) must not count."""
    i = np.column_stack([res.channels["i_g_d"], res.channels["i_g_q"]])
    out = np.zeros(res.t.size)
    keep = res.t >= t_from
    if np.count_nonzero(keep) >= 2:
        out[keep] = oscillation_amplitude(res.t[keep], i[keep], AMPLITUDE_WIDTH_S) / i_base
    return out


def fit_ringdown(t: np.ndarray, signals: np.ndarray, window: tuple[float, float],
                 f1_hz: float, channels: Sequence[str] = CHANNELS, *,
                 method: str = "matrix pencil") -> RingdownFit:
    """Fit the dominant mode of bus-frame signals over ``window``.

    Parameters
    ----------
    t : ndarray (n,)
        Uniform times, s.
    signals : ndarray (n, channels)
        Real bus-frame channels; the first two must be the d and q grid current (A).
    window : (float, float)
        Fit window, s.
    f1_hz : float
        Fundamental (the bus frame's speed), Hz.
    channels : sequence of str
        Names of the columns (reported).
    method : {"matrix pencil", "prony"}
        :func:`emt.modal.matrix_pencil` (the reported fit) or :func:`emt.modal.prony` (for
        comparison; same order selection).

    Returns
    -------
    RingdownFit
        Least damped oscillatory mode with at least :data:`MIN_SHARE` of the energy, as a
        stationary-frame pole on the branch with the larger current amplitude.
    """
    from emt import modal

    dt = float(t[1] - t[0])
    tw, xw = modal.select_window(t, signals, *window)
    factor = modal.decimation_factor(dt, F_MAX_DQ_HZ)
    y, dt_new, delay = modal.decimate(xw, dt, factor)
    fitters = {"matrix pencil": modal.matrix_pencil, "prony": modal.prony}
    if method not in fitters:
        raise InputError(f"method must be one of {', '.join(fitters)}, got {method!r}")
    fit = fitters[method](y, dt_new, max_order=MAX_ORDER, t0=float(tw[0] + delay),
                          frame="bus dq frame")
    mode = modal.critical_mode(fit, min_share=MIN_SHARE)
    a_plus, a_minus = branch_amplitudes(complex(mode.amplitude[0]), complex(mode.amplitude[1]))
    branch = "f1+fd" if a_plus >= a_minus else "f1-fd"
    pole = dq_to_branch_pole(mode.s, f1_hz, branch)
    zeta = -pole.real / abs(complex(pole.real, pole.imag))
    return RingdownFit(pole=pole, sigma_std=mode.sigma_std, omega_std=mode.omega_std,
                       fit_residual=fit.residual, channels=tuple(channels),
                       window=(float(tw[0]), float(tw[-1])), order=fit.order,
                       damping_ratio=float(zeta), branch_amplitudes=(a_plus, a_minus),
                       fit=fit, mode=mode)


def eigen_pole(scenario, branch: str) -> Pole:
    """Rightmost oscillatory eigenvalue of the linearised closed loop, on ``branch``."""
    import emt

    res = emt.closed_loop_eigen(scenario)
    osc = [md for md in res.modes if md.eigenvalue.imag > 1e-6 * max(1.0, abs(md.eigenvalue))]
    if not osc:
        raise InputError(f"scenario {scenario.name}: the linearised model has no oscillatory "
                         "mode")
    md = max(osc, key=lambda m: m.eigenvalue.real)
    return dq_to_branch_pole(md.eigenvalue, res.f1_hz, branch)


def apsam_pole(scenario, branch: str, *, plan="seed", workers: int | None = None):
    """APSAM critical pole from a virtual sweep of ``scenario``: ``(Pole on branch, raw)``.

    ``raw`` is the estimate as returned (its own branch) with the verdict, or None when the
    assessment gave no critical pole.
    """

    from apsam.assess import assess

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        y = models.run_sweep(scenario, plan, workers=workers)
        res = assess(y, models.grid_impedance(scenario))
    cp = res.critical_pole
    count = None if res.rhp_zeros is None else int(res.rhp_zeros)
    if cp is None:
        return None, {"stable": bool(res.stable), "rhp_zeros": count, "critical_pole": None}
    raw = {"real": float(cp.real), "imag": float(cp.imag),
           "freq_hz": float(cp.imag / (2 * math.pi)), "estimator": cp.estimator,
           "stable": bool(res.stable), "rhp_zeros": count,
           "sweep_points": len(y), "sweep_failed": len(y.meta.get("failed", []))}
    return stationary_to_branch(cp.real, cp.imag, y.f1_hz, branch), raw


def run_validation(scenario, *, events: Sequence = (), disturb=None,
                   t_end: float | None = None, with_sweep: bool = False,
                   sweep_plan="seed", workers: int | None = None) -> ValidationResult:
    """Run an event study and fit the dominant mode (see the module docstring).

    Parameters
    ----------
    scenario : emt.Scenario
        The system before the events (``--set`` overrides applied).
    events : sequence
        :class:`emt.devices.dfig.events.ParameterStep` objects or ``"group.field=value@t"`` strings.
    disturb : emt.devices.dfig.events.VoltageDip, optional
        Voltage disturbance window; the fit starts after it ends.
    t_end : float, optional
        End of the run, s (default: 2.5 s after the last forced input, at least 3 s).
    with_sweep : bool
        Also estimate the APSAM critical pole from a virtual sweep of the final system.
    sweep_plan : plan accepted by :func:`sweep.run_sweep`
    workers : int, optional
        Sweep processes.

    Returns
    -------
    ValidationResult
    """
    import emt

    steps = tuple(emt.parse_event(e) if isinstance(e, str) else e for e in events)
    for e in steps:
        if not isinstance(e, emt.ParameterStep):
            raise InputError(f"event {e!r} is not a parameter step (use --disturb for dips)")
    final = scenario.with_overrides(_final_overrides(steps))  # validates the values too
    dips = () if disturb is None else (disturb,)
    if steps:
        kind = "parameter step" + (" + voltage disturbance" if dips else "")
    elif dips:
        kind = "voltage disturbance"
    else:
        kind = "default voltage dip"
        dips = (emt.VoltageDip(*DEFAULT_DIP),)
    evs = steps + dips
    t_quiet = _events_end(evs)
    if t_end is None:
        t_end = max(3.0, t_quiet + 2.5)
    t_end = float(t_end)
    if not (math.isfinite(t_end) and t_end > t_quiet + MIN_WINDOW_S):
        raise InputError(f"--t-end {t_end:g} s leaves no room for a fit window after the "
                         f"last event ({t_quiet:g} s; at least {MIN_WINDOW_S:g} s needed)")

    f1 = scenario.params.machine.f_rated_hz
    i_base = rated_current_peak(scenario.params)
    op = emt.operating_point(scenario.params)
    res = _simulate(scenario, t_end, evs, op)
    amp = _amplitude_pu(res, i_base, t_quiet + SETTLE_S)
    if not dips and np.max(amp, initial=0.0) < EXCITED_PU:
        # A parameter step at an unchanged equilibrium excites nothing: add the kick.
        kick = emt.VoltageDip(KICK_DIP[0], t_quiet, t_quiet + KICK_DIP[1])
        evs = (*evs, kick)
        kind += " + kick"
        t_quiet = _events_end(evs)
        res = _simulate(scenario, t_end, evs, op)
        amp = _amplitude_pu(res, i_base, t_quiet + SETTLE_S)
    t_max = res.t_stop if res.diverged else None
    window = choose_window(res.t, amp, t_quiet + SETTLE_S, floor=FLOOR_PU, limit=LIMIT_PU,
                           t_max=t_max)
    signals = np.column_stack([res.channels[c] for c in CHANNELS])
    ring = fit_ringdown(res.t, signals, window, f1)
    try:
        prony = fit_ringdown(res.t, signals, window, f1, method="prony")
    except InputError:  # no oscillatory mode with enough energy: Prony is only a comparison
        prony = None
    branch = ring.pole.branch
    eig = eigen_pole(final, branch)
    ap, raw = (apsam_pole(final, branch, plan=sweep_plan, workers=workers)
               if with_sweep else (None, None))
    excitation = Excitation(kind=kind, label=_label(evs), events=evs, t_quiet=t_quiet)
    i_dq = res.channels["i_g_d"] + 1j * res.channels["i_g_q"]
    return ValidationResult(scenario=scenario.name, overrides=tuple(scenario.overrides),
                            final_overrides=tuple(final.overrides), excitation=excitation,
                            eigen=eig, ringdown=ring, prony=prony, apsam=ap,
                            apsam_raw=raw, t=res.t,
                            i_a=res.channels["i_a"], i_dq=i_dq, t_end=t_end,
                            diverged=bool(res.diverged), f1_hz=float(f1))
