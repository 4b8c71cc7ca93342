"""The result types of the stability margin (:mod:`apsam.margin.compute`): boundaries, the
white-box eigenvalue margin and the scan's margin, each with its JSON form."""

from __future__ import annotations

import dataclasses

import numpy as np

TWO_PI = 2.0 * np.pi


@dataclasses.dataclass(frozen=True)
class Boundary:
    """A value ``p*`` of the parameter where the system changes stability.

    Attributes
    ----------
    value : float
        ``p*`` (parameter unit).
    uncertainty : float or None
        1-sd uncertainty of ``p*`` (parameter unit), from the critical pole's uncertainty
        through ``d sigma/d p`` (or the bracket half-width for a count-only boundary).
    rhp_below, rhp_above : int
        RHP-zero counts just below and just above ``p*``.
    zero : complex
        The critical zero at ``p*`` (rad/s; real part ~0), nan for a count-only boundary.
    slope : float
        ``d sigma / d p`` at ``p*`` (1/s per parameter unit), nan if not computed.
    method : str
        ``"critical pole"`` (root-finding on sigma) or ``"count"`` (bisection on the count).
    """

    value: float
    uncertainty: float | None
    rhp_below: int
    rhp_above: int
    zero: complex = complex(np.nan, np.nan)
    slope: float = float("nan")
    method: str = "critical pole"

    def to_json(self) -> dict:
        return {"value": float(self.value),
                "uncertainty": None if self.uncertainty is None else float(self.uncertainty),
                "rhp_below": int(self.rhp_below), "rhp_above": int(self.rhp_above),
                "freq_hz": float(self.zero.imag / TWO_PI), "slope": float(self.slope),
                "method": self.method}


@dataclasses.dataclass(frozen=True)
class EigenMargin:
    """The white-box margin: closed-loop eigenvalues at every ``p`` (:func:`eigen_margin`).

    Attributes
    ----------
    p : ndarray
        Parameter values (increasing).
    real : ndarray
        Largest real part of the eigenvalues (1/s).
    imag : ndarray
        Its stationary-frame frequency: the upper member ``w1 + |w_dq|`` (rad/s); in a
        :class:`MarginResult`'s JSON, the member the scan's locus is reported on.
    imag_dq : ndarray
        ``|Im|`` of that eigenvalue in the dq frame (rad/s).
    rhp : ndarray of int
        Eigenvalues with positive real part.
    boundaries : tuple of Boundary
    """

    p: np.ndarray
    real: np.ndarray
    imag: np.ndarray
    imag_dq: np.ndarray
    rhp: np.ndarray
    boundaries: tuple[Boundary, ...]

    def to_json(self, lower=None, f1_hz: float = 50.0) -> dict:
        """The JSON form. ``lower`` (bool per value of p, or one for all) puts the
        stationary frequency on the lower member ``2 w1 - imag`` (``f1_hz`` Hz) where a
        scan's locus is reported below ``w1``; boundaries follow the nearest value of p."""
        imag, bounds = self.imag, self.boundaries
        if lower is not None:
            low = np.broadcast_to(np.asarray(lower, dtype=bool), self.imag.shape)
            w2 = 2.0 * TWO_PI * f1_hz
            imag = np.where(low, w2 - self.imag, self.imag)
            bounds = tuple(b if not low[int(np.argmin(np.abs(self.p - b.value)))] else
                           dataclasses.replace(b, zero=complex(b.zero.real, w2 - b.zero.imag))
                           for b in self.boundaries)
        return {"boundaries": [b.to_json() for b in bounds],
                "locus": {"p": _floats(self.p), "real": _floats(self.real),
                          "imag": _floats(imag), "imag_dq": _floats(self.imag_dq),
                          "rhp": [int(n) for n in self.rhp]}}


@dataclasses.dataclass(frozen=True)
class MarginResult:
    """Everything :func:`margin` finds (arrays over the evaluated values of p, increasing).

    Attributes
    ----------
    parameter, unit : str
    range : (float, float)
        The range asked for.
    p : ndarray
        Evaluated values (parameter unit).
    real, imag : ndarray
        The critical zero (1/s, rad/s stationary frame; nan where none was found).
    resolved : ndarray of bool
        The assessment is resolved, a valid critical zero was found and its sign agrees
        with the count.
    rhp : ndarray of int
        RHP-zero count of the assessment.
    window : ndarray of int
        Samples of the local model that gave the zero (0: none).
    boundaries : tuple of Boundary
    operating : float or None
        The grid's own value of the parameter.
    closest : dict or None
        Without a boundary: ``{"value", "real", "imag"}`` of the point of largest sigma
        (when stable throughout) or least sigma (unstable throughout).
    warnings : tuple of str
    trajectories : tuple of (float, ndarray, ndarray)
        ``(p, freq_hz, d)`` of D(jw) at a few values of p (for the family figure).
    f1_hz : float
    white_box : EigenMargin or None
        The white-box side, when computed.
    real_uncertainty, imag_uncertainty : ndarray or None
        One-sigma uncertainty of the critical zero at each p (1/s, rad/s) from the scan's
        per-point errors (None without them; NaN where none was computed).
    noise_model : str
        ``"per-point"`` when the scan's own error bars were used, else ``"declared"``.
    """

    parameter: str
    unit: str
    range: tuple[float, float]
    p: np.ndarray
    real: np.ndarray
    imag: np.ndarray
    resolved: np.ndarray
    rhp: np.ndarray
    window: np.ndarray
    boundaries: tuple[Boundary, ...]
    operating: float | None
    closest: dict | None
    warnings: tuple[str, ...]
    trajectories: tuple = ()
    f1_hz: float = 50.0
    white_box: EigenMargin | None = None
    real_uncertainty: np.ndarray | None = None
    imag_uncertainty: np.ndarray | None = None
    noise_model: str = "declared"

    def nearest_boundary(self) -> Boundary | None:
        """The boundary nearest the operating value (the first one without it)."""
        if not self.boundaries:
            return None
        if self.operating is None:
            return self.boundaries[0]
        return min(self.boundaries, key=lambda b: abs(b.value - self.operating))

    def operating_json(self) -> dict | None:
        """``{"value", "boundary", "distance", "ratio"}``: the operating value's distance to the
        nearest boundary in the parameter's unit (``p* - p0``) and as a ratio ``p*/p0``."""
        if self.operating is None:
            return None
        b = self.nearest_boundary()
        out = {"value": float(self.operating), "boundary": None, "distance": None,
               "ratio": None}
        if b is not None:
            out["boundary"] = float(b.value)
            out["distance"] = float(b.value - self.operating)
            out["ratio"] = float(b.value / self.operating) if self.operating != 0 else None
        return out

    def to_json(self) -> dict:
        out = {"parameter": self.parameter, "unit": self.unit,
               "range": [float(self.range[0]), float(self.range[1])],
               "boundaries": [b.to_json() for b in self.boundaries],
               "locus": {"p": _floats(self.p), "real": _floats(self.real),
                         "imag": _floats(self.imag), "resolved": [bool(v) for v in
                                                                  self.resolved],
                         "rhp": [int(n) for n in self.rhp],
                         "window": [int(n) for n in self.window]},
               "operating": self.operating_json(),
               "closest_approach": self.closest,
               "warnings": list(self.warnings), "f1_hz": float(self.f1_hz)}
        if self.white_box is not None:
            out["white_box"] = self.white_box.to_json(self._lower_at(self.white_box.p),
                                                      self.f1_hz)
        if self.real_uncertainty is not None:
            # added keys only with per-point errors: the JSON of a scan without them is as it
            # was
            out["locus"]["real_uncertainty"] = _floats(self.real_uncertainty)
            out["locus"]["imag_uncertainty"] = _floats(self.imag_uncertainty)
            out["noise_model"] = self.noise_model
        return out

    def _lower_at(self, p: np.ndarray) -> np.ndarray:
        """Whether the scan's locus, at the evaluated value nearest each ``p``, is reported
        below ``w1`` (the white box then takes the same member: one name per output)."""
        finite = np.flatnonzero(np.isfinite(self.imag))
        if finite.size == 0:
            return np.zeros(np.shape(p), dtype=bool)
        k = finite[np.argmin(np.abs(self.p[finite][None, :] - np.asarray(p)[:, None]), axis=1)]
        return self.imag[k] < TWO_PI * self.f1_hz

    def plot(self, ax=None):
        """The locus figure (:func:`apsam.plots.margin.plot_locus`); returns the Figure."""
        from ..plots.margin import plot_locus

        return plot_locus(self, ax=ax)


def _floats(a) -> list:
    return [float(v) if np.isfinite(v) else None for v in np.asarray(a, dtype=float)]

