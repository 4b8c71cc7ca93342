"""Result types of an assessment, shared by the numerics, the plots and the command line.

They are plain frozen dataclasses of numbers; ``to_json()`` gives the JSON shapes fixed by the
``apsam assess --json`` contract.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


@dataclasses.dataclass(frozen=True)
class Crossing:
    """One intersection of the D(jw) trajectory with an axis (seed table ``tab_1``).

    Attributes
    ----------
    freq_hz : float
        Interpolated frequency of the crossing, Hz.
    type : int
        1: positive real half-axis, 2: negative imaginary, 3: negative real,
        4: positive imaginary (the seed's marks 1-4). Clockwise order is 1 -> 2 -> 3 -> 4 -> 1.
    level : int
        Cyclic extension of ``type`` along the trajectory (the IDTA ordinate): consecutive
        crossings differ by -1, 0 or +1; +1 per clockwise quarter turn.
    interval : int
        Index ``i`` of the sample interval ``[f_i, f_{i+1}]`` that holds the crossing.
    """

    freq_hz: float
    type: int
    level: int
    interval: int = -1

    def to_json(self) -> dict:
        return {"freq_hz": float(self.freq_hz), "type": int(self.type), "level": int(self.level)}


@dataclasses.dataclass(frozen=True)
class UnresolvedInterval:
    """A frequency interval whose samples leave the trajectory's path ambiguous."""

    fmin_hz: float
    fmax_hz: float
    reason: str

    def to_json(self) -> dict:
        return {"fmin_hz": float(self.fmin_hz), "fmax_hz": float(self.fmax_hz),
                "reason": self.reason}


@dataclasses.dataclass(frozen=True)
class CriticalPole:
    """Estimate of the critical zero ``z_o = sigma + j omega`` of D(s) (seed II-C-2).

    Attributes
    ----------
    real : float
        sigma, 1/s.
    imag : float
        omega, rad/s, stationary frame (MSD).
    freq_hz : float
        Frequency at which the local model was anchored (the seed's column ``f``), Hz.
    re_d, a, b : float
        Re D at ``freq_hz`` and the slopes of seed eq. ``cal_a_b`` (``a = dIm D/dw``,
        ``b = -dRe D/dw``, per rad/s), the seed's table columns.
    estimator : str
        Name of the estimator used.
    uncertainty : tuple of float or None
        One-standard-deviation uncertainty of (real, imag) where it can be estimated.
    """

    real: float
    imag: float
    freq_hz: float
    re_d: float
    a: float
    b: float
    estimator: str
    uncertainty: tuple[float, float] | None = None

    @property
    def zero(self) -> complex:
        return complex(self.real, self.imag)

    def mirror(self, f1_hz: float) -> complex:
        """The mirror zero ``sigma + j(2 w1 - w_o)`` (same dq mode, other MSD side)."""
        return complex(self.real, 4.0 * np.pi * f1_hz - self.imag)

    def to_json(self) -> dict:
        out = {
            "real": float(self.real),
            "imag": float(self.imag),
            "freq_hz": float(self.freq_hz),
            "re_d": float(self.re_d),
            "a": float(self.a),
            "b": float(self.b),
            "estimator": self.estimator,
        }
        if self.uncertainty is not None:
            out["uncertainty"] = {"real": float(self.uncertainty[0]),
                                  "imag": float(self.uncertainty[1])}
        return out


@dataclasses.dataclass(frozen=True)
class GNCResult:
    """Generalized Nyquist criterion on ``L = Z_grid Y_DFIG``.

    Attributes
    ----------
    eigenloci : ndarray, shape (n, 2)
        Branch-tracked eigenvalues of L over the frequencies.
    encirclements : tuple of int
        Net clockwise encirclements of -1 per locus.
    rhp_zeros : int
        Their sum (the closed-loop RHP-zero count when L has no RHP poles).
    """

    freq_hz: np.ndarray
    eigenloci: np.ndarray
    encirclements: tuple[int, int]
    rhp_zeros: int

    def to_json(self) -> dict:
        return {"rhp_zeros": int(self.rhp_zeros),
                "encirclements": [int(e) for e in self.encirclements]}


@dataclasses.dataclass(frozen=True)
class Assessment:
    """Everything ``apsam assess`` reports.

    Attributes
    ----------
    stable : bool
        True only when the data resolve the winding (``resolved``) and it counts no RHP
        zero: an unresolved result is never reported stable, even when ``rhp_zeros`` is 0.
    rhp_zeros : int or None
        RHP zeros of D (the best reading of the data; trust it only with ``resolved``).
        None when the winding is net counter-clockwise (RHP poles: the method's assumption
        is violated) or cannot be read; never negative.
    resolved : bool
        False where the data cannot support the verdict (see ``unresolved``, ``warnings``).
    warnings : list of str
        Every reason to doubt the result, in words.
    crossings : list of Crossing
    stable_region : tuple of int
        ``(low, high)`` levels of the IDTA's stable band, from the first crossing.
    critical_pole : CriticalPole or None
    gnc : GNCResult or None
    freq_hz, d : ndarray
        The frequencies (Hz) and D(jw) samples the assessment used.
    unresolved : list of UnresolvedInterval
    form : str
        "admittance" (``det(I + Z_grid Y_DFIG)``) or "impedance" (``det(I + Z_DFIG Y_grid)``).
    extra : dict
        Free further information (grid, data source, ...), JSON-serialisable.
    """

    stable: bool
    rhp_zeros: int | None
    resolved: bool
    warnings: list[str]
    crossings: list[Crossing]
    stable_region: tuple[int, int]
    critical_pole: CriticalPole | None
    gnc: GNCResult | None
    freq_hz: np.ndarray
    d: np.ndarray
    unresolved: list[UnresolvedInterval] = dataclasses.field(default_factory=list)
    form: str = "admittance"
    extra: dict[str, Any] = dataclasses.field(default_factory=dict)

    def to_json(self) -> dict:
        return {
            "stable": bool(self.stable),
            "rhp_zeros": None if self.rhp_zeros is None else int(self.rhp_zeros),
            "resolved": bool(self.resolved),
            "warnings": list(self.warnings),
            "critical_pole": None if self.critical_pole is None else self.critical_pole.to_json(),
            "crossings": [c.to_json() for c in self.crossings],
            "stable_region": [int(self.stable_region[0]), int(self.stable_region[1])],
            "gnc": None if self.gnc is None else self.gnc.to_json(),
            "unresolved_intervals": [u.to_json() for u in self.unresolved],
            "form": self.form,
            "n_points": len(self.freq_hz),
            **self.extra,
        }
