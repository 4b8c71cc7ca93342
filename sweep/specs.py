"""The run-design types of a sweep (:mod:`sweep.injection`): how it injects
(:class:`InjectionDesign`), one time-domain run (:class:`RunSpec`), and all runs with the
source of every plan frequency (:class:`SweepDesign`)."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

from .errors import InputError
from .plan import FrequencyPlan

__all__ = ["InjectionDesign", "RunSpec", "SweepDesign"]


@dataclasses.dataclass(frozen=True)
class InjectionDesign:
    """How the sweep injects.

    Parameters
    ----------
    amplitude_pu : float
        Tone amplitude, per unit of the device's rated voltage (space-vector peak); the
        seed's engineering limit is 0.05 pu.
    settle_s : float
        Time from the start of a run (at the operating point, tones on at t = 0) to the
        start of its FFT window, s: the injection transient must have decayed.
    mirror, multitone, adaptive_step : bool
        The run-saving tricks (:mod:`sweep.injection`; derivations in ``docs/sweep.md``).
    max_tones : int
        Most fp per multitone run.
    points_per_cycle : float
        Integration steps per period of a run's highest frequency (``adaptive_step``).
    cond_warn : float
        Warn when the condition number of the MSD voltage matrix ``[U_a U_b]`` exceeds this.
    avoid_hz : tuple of float
        dq-frame offsets (Hz, positive) no two measured bins of a run may differ by (nor
        sum to): a distorted grid's tone at ``f_B`` makes the device's trajectory periodic
        at ``f_B - f1`` in dq, which moves each tone's response by that offset onto another
        tone's bin (:func:`sweep.tone_groups.split_groups`). Empty: no constraint.
    periodic_hz : tuple of float
        Frequencies (Hz) every run's window must hold whole periods of (a background's
        tones): the window grows to their common period with the run's own. Empty: none.
    """

    amplitude_pu: float = 0.01
    settle_s: float = 0.5
    mirror: bool = True
    multitone: bool = True
    adaptive_step: bool = True
    max_tones: int = 96
    points_per_cycle: float = 40.0
    cond_warn: float = 1e3
    avoid_hz: tuple[float, ...] = ()
    periodic_hz: tuple[float, ...] = ()

    def __post_init__(self):
        if not (math.isfinite(self.amplitude_pu) and 0 < self.amplitude_pu <= 0.2):
            raise InputError(f"--amplitude must be in (0, 0.2] pu, got {self.amplitude_pu}")
        if not (math.isfinite(self.settle_s) and self.settle_s >= 0):
            raise InputError(f"settle time must be >= 0 s, got {self.settle_s}")
        if self.max_tones < 1:
            raise InputError(f"max_tones must be >= 1, got {self.max_tones}")
        if not self.points_per_cycle >= 8:
            raise InputError(f"points_per_cycle must be >= 8, got {self.points_per_cycle}")

    def to_meta(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One time-domain run of the rig.

    Frequencies are exact integers on the sweep's grid ``grid_hz`` (a tone at
    ``k * grid_hz`` Hz), so the planner and the extraction never do rational arithmetic.

    Parameters
    ----------
    index : int
        Position in the sweep's run list (also the checkpoint key).
    grid_hz : Fraction
        The sweep's frequency grid, Hz (the plan's resolution).
    tone_k : tuple of int
        Injected tone frequencies in units of ``grid_hz`` (stationary frame, may be
        negative).
    amplitudes_pu : tuple of float
        Tone magnitudes, pu of rated voltage.
    phases_rad : tuple of float
        Tone phases, rad.
    bin_k : tuple of int
        Frequencies whose spectra are kept (each tone and its coupled frequency), in units
        of ``grid_hz``, increasing.
    window_s : Fraction
        FFT window, s.
    dt_s : float
        Integration step, s (``window_s / dt_s`` is an integer).
    settle_s : float
        Start of the window, s (a whole number of recorded samples).
    decimate : int
        Keep every ``decimate``-th step (the window is a whole number of samples).
    windows : tuple of int
        Further analysis windows of the same record (the ``windows`` check of
        :mod:`sweep.uncertainty`): each an earlier start, in recorded samples before
        ``settle_s``; the record then starts at the earliest. Empty: only the main window.
    """

    index: int
    grid_hz: Fraction
    tone_k: tuple[int, ...]
    amplitudes_pu: tuple[float, ...]
    phases_rad: tuple[float, ...]
    bin_k: tuple[int, ...]
    window_s: Fraction
    dt_s: float
    settle_s: float
    decimate: int = 1
    windows: tuple[int, ...] = ()

    @property
    def tones_hz(self) -> tuple[Fraction, ...]:
        """Injected tone frequencies, Hz (exact)."""
        return tuple(self.grid_hz * k for k in self.tone_k)

    @property
    def bins_hz(self) -> tuple[Fraction, ...]:
        """Kept bins, Hz (exact)."""
        return tuple(self.grid_hz * k for k in self.bin_k)

    @property
    def sample_s(self) -> float:
        """Sampling interval of the recorded waveforms, s."""
        return self.dt_s * self.decimate

    @property
    def n_window(self) -> int:
        """Samples in the FFT window."""
        return round(float(self.window_s) / self.sample_s)

    @property
    def t_end_s(self) -> float:
        return self.settle_s + float(self.window_s)

    @property
    def t_record_s(self) -> float:
        """Start of the recording, s: the main window's, or the earliest further window's."""
        return self.settle_s - max(self.windows, default=0) * self.sample_s

    def key(self) -> dict:
        """JSON-ready identity of the run (checkpoint)."""
        return {
            "index": self.index,
            "grid_hz": str(self.grid_hz),
            "tone_k": list(self.tone_k),
            "amplitudes_pu": list(self.amplitudes_pu),
            "phases_rad": list(self.phases_rad),
            "window_s": str(self.window_s),
            "dt_s": self.dt_s,
            "settle_s": self.settle_s,
            "decimate": self.decimate,
            # only when present, so a sweep without further windows keeps its fingerprint
            **({"windows": list(self.windows)} if self.windows else {}),
        }


@dataclasses.dataclass(frozen=True)
class SweepDesign:
    """All runs of a sweep and how the plan's frequencies are read from them.

    ``sources[k] = (rep_k, run_a, run_b, mirrored)`` for plan frequency ``k``: the response
    at plan frequency k is ``Y(rep_k * grid_hz)`` from the two runs, mirrored when
    ``mirrored`` (then ``plan.freqs[k] = 2 f1 - rep_k * grid_hz``).
    """

    plan: FrequencyPlan
    design: InjectionDesign
    runs: tuple[RunSpec, ...]
    sources: tuple[tuple[int, int, int, bool], ...]
    grid_hz: Fraction = Fraction(1)

    def source_hz(self, k: int) -> Fraction:
        """The measured frequency (Hz, exact) of plan frequency ``k``."""
        return self.grid_hz * self.sources[k][0]

    def to_meta(self) -> dict:
        dts = sorted({r.dt_s for r in self.runs})
        wins = sorted({r.window_s for r in self.runs})
        decs = sorted({r.decimate for r in self.runs})
        return {
            "n_runs": len(self.runs),
            "dt_s": {"min": dts[0], "max": dts[-1]},
            "decimate": {"min": decs[0], "max": decs[-1]},
            "window_s": [str(w) for w in wins],
            "simulated_s": float(sum(r.t_end_s for r in self.runs)),
        }
