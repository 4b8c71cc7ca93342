"""Grid models in the MSD (seed eq. 7 applied to a series branch), SI units.

A series R-L-C branch (transformer and line lumped; C optional for a series-compensated line)
to an infinite bus: ``Z_grid,msd(s) = diag(Z(s), Z(s - j 2 w1))``, ``Z(s) = R + sL + 1/(sC)``.
With C present, ``Z_grid`` is infinite at 0 Hz and at ``2 f1``: those are poles of ``D`` on
the jw-axis, listed by :meth:`SeriesRLC.axis_poles_hz` so the criterion can handle them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .errors import InputError
from .response import FrequencyResponse


def series_rlc_impedance(s: np.ndarray, r_ohm: float, l_h: float, c_f: float | None):
    """Scalar ``Z(s) = R + sL + 1/(sC)`` in ohms for complex ``s`` in rad/s (C may be None)."""
    s = np.asarray(s, dtype=complex)
    z = r_ohm + s * l_h
    if c_f is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            z = z + 1.0 / (s * c_f)
    return z


def series_rlc_msd(freq_hz: np.ndarray, f1_hz: float, r_ohm: float, l_h: float,
                   c_f: float | None) -> np.ndarray:
    """``diag(Z(j w), Z(j w - j 2 w1))`` over ``freq_hz``, shape ``(n, 2, 2)``, ohms."""
    f = np.asarray(freq_hz, dtype=float)
    out = np.zeros((f.size, 2, 2), dtype=complex)
    out[:, 0, 0] = series_rlc_impedance(2j * np.pi * f, r_ohm, l_h, c_f)
    out[:, 1, 1] = series_rlc_impedance(2j * np.pi * (f - 2.0 * f1_hz), r_ohm, l_h, c_f)
    return out


@dataclasses.dataclass(frozen=True)
class SeriesRLC:
    """Series R-L(-C) branch from the DFIG terminal to an infinite bus.

    Parameters
    ----------
    r_ohm : float
        Series resistance, ohm (>= 0).
    l_h : float
        Series inductance, H (> 0).
    c_f : float or None
        Series capacitance, F (> 0), or None for an uncompensated branch.
    """

    r_ohm: float
    l_h: float
    c_f: float | None = None

    def __post_init__(self):
        for name, value in (("r_ohm", self.r_ohm), ("l_h", self.l_h)):
            if not np.isfinite(value):
                raise InputError(f"grid {name} must be a finite number, got {value!r}")
        if self.r_ohm < 0:
            raise InputError(f"grid resistance must be >= 0 ohm, got {self.r_ohm:g}")
        if self.l_h <= 0:
            raise InputError(f"grid inductance must be > 0 H, got {self.l_h:g}")
        if self.c_f is not None and (not np.isfinite(self.c_f) or self.c_f <= 0):
            raise InputError(f"grid capacitance must be > 0 F, got {self.c_f:g}")

    def impedance(self, freq_hz: np.ndarray, f1_hz: float) -> np.ndarray:
        """The MSD impedance matrix at ``freq_hz`` (Hz), shape ``(n, 2, 2)``, ohms."""
        return series_rlc_msd(freq_hz, f1_hz, self.r_ohm, self.l_h, self.c_f)

    def impedance_at(self, s: np.ndarray, f1_hz: float) -> np.ndarray:
        """The MSD impedance at complex stationary-frame ``s`` (rad/s), ``(n, 2, 2)``."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        out = np.zeros((s.size, 2, 2), dtype=complex)
        out[:, 0, 0] = series_rlc_impedance(s, self.r_ohm, self.l_h, self.c_f)
        out[:, 1, 1] = series_rlc_impedance(s - 4j * np.pi * f1_hz, self.r_ohm, self.l_h,
                                            self.c_f)
        return out

    def response(self, freq_hz: np.ndarray, f1_hz: float) -> FrequencyResponse:
        """The impedance as a :class:`FrequencyResponse` (must avoid the axis poles)."""
        return FrequencyResponse(freq_hz, self.impedance(freq_hz, f1_hz), f1_hz=f1_hz,
                                 kind="impedance", meta={"grid": self.describe()})

    def axis_poles_hz(self, f1_hz: float) -> tuple[float, ...]:
        """Frequencies (Hz) where ``Z_grid`` has poles on the jw-axis: 0 and ``2 f1`` with C."""
        return () if self.c_f is None else (0.0, 2.0 * f1_hz)

    def describe(self) -> str:
        text = f"series R={self.r_ohm:g} ohm, L={self.l_h:g} H"
        return text + (f", C={self.c_f:g} F" if self.c_f is not None else "")


@dataclasses.dataclass(frozen=True)
class MeasuredGrid:
    """A grid given as measured MSD impedance data (kind "impedance", or an admittance that
    is inverted). Its samples must cover the device's frequencies; the assessment uses the
    common frequencies (no interpolation of a measured grid across a gap)."""

    data: FrequencyResponse
    axis_poles: tuple[float, ...] = ()

    def __post_init__(self):
        if self.data.kind != "impedance":
            object.__setattr__(self, "data", self.data.inverted())

    def impedance(self, freq_hz: np.ndarray, f1_hz: float) -> np.ndarray:
        f = np.asarray(freq_hz, dtype=float)
        fg = self.data.freq_hz
        # nearest sample on either side (a request a hair above a sample must find it too)
        hi = np.clip(np.searchsorted(fg, f), 0, len(fg) - 1)
        lo = np.clip(hi - 1, 0, len(fg) - 1)
        idx = np.where(np.abs(fg[lo] - f) < np.abs(fg[hi] - f), lo, hi)
        ok = np.abs(fg[idx] - f) <= 1e-9
        if not ok.all():
            missing = f[~ok][0]
            raise InputError(f"grid data has no sample at {missing:g} Hz (the device data does)")
        return self.data.matrix[idx]

    def axis_poles_hz(self, f1_hz: float) -> tuple[float, ...]:
        return tuple(self.axis_poles)

    def describe(self) -> str:
        src = self.data.meta.get("source_file", "measured data")
        return f"measured impedance ({src}, {len(self.data)} points)"
