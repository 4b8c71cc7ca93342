"""The interval study's figure: the critical pole against the sweep's frequency interval,
with its error bands (issue 30). Data in, figure out (computing never plots).

:class:`IntervalSeries` is one case (e.g. one Krp): per interval the critical pole
``sigma + j omega`` (1/s, rad/s) and its 1-sigma uncertainty; :func:`plot_interval_bands`
draws sigma and omega against the interval, each with a ``+-u`` band, and a reference
(the eigenvalue) when given.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from matplotlib.figure import Figure


@dataclasses.dataclass(frozen=True)
class IntervalSeries:
    """One case of the interval study.

    Attributes
    ----------
    label : str
        Legend text (e.g. ``"Krp 0.15"``).
    step_hz : ndarray, shape (n,)
        Sweep intervals, Hz.
    sigma, omega : ndarray, shape (n,)
        Critical pole, 1/s and rad/s (NaN where none was found).
    u_sigma, u_omega : ndarray, shape (n,)
        Its 1-sigma uncertainty, same units (NaN where unknown: no band there).
    ref_sigma, ref_omega : float or None
        The reference pole (the eigenvalue), drawn as a horizontal line.
    """

    label: str
    step_hz: np.ndarray
    sigma: np.ndarray
    omega: np.ndarray
    u_sigma: np.ndarray
    u_omega: np.ndarray
    ref_sigma: float | None = None
    ref_omega: float | None = None

    def __post_init__(self):
        n = np.asarray(self.step_hz).shape
        for name in ("step_hz", "sigma", "omega", "u_sigma", "u_omega"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != n or v.ndim != 1:
                raise ValueError(f"IntervalSeries.{name} has shape {v.shape}, expected {n}")
            object.__setattr__(self, name, v)


def _axes(ax, n: int):
    """``(figure, [(ax_sigma, ax_omega), ...])``: a new :class:`~matplotlib.figure.Figure`
    (no global state) with one row of two panels per case when ``ax`` is None, else the
    given pairs and their figure."""
    if ax is None:
        fig = Figure(figsize=(9.0, 1.0 + 2.8 * max(n, 1)))
        fig.subplots_adjust(left=0.1, right=0.98, bottom=0.12 / max(n, 1) + 0.04,
                            top=1.0 - 0.25 / max(n, 1), wspace=0.3, hspace=0.6)
        ax = [(fig.add_subplot(n, 2, 2 * k + 1), fig.add_subplot(n, 2, 2 * k + 2))
              for k in range(n)]
    ax = [tuple(pair) for pair in ax]
    if len(ax) != n:
        raise ValueError(f"ax has {len(ax)} pairs of axes for {n} series")
    return ax[0][0].figure, ax


def plot_interval_bands(series, ax=None):
    """Critical sigma and omega against the sweep interval, each with its ``+-u`` band, one
    row of two panels per case (the cases' poles differ by far more than their bands).

    Parameters
    ----------
    series : sequence of IntervalSeries
        The cases (at least one).
    ax : sequence of (ax_sigma, ax_omega), optional
        One pair of matplotlib Axes per series; a new figure when None.

    Returns
    -------
    matplotlib.figure.Figure
        Each band is a ``fill_between`` collection from ``x - u`` to ``x + u`` (``x`` the
        sigma or omega) over the intervals where both are finite; the reference is a dashed
        horizontal line. The interval axis is logarithmic (intervals halve), ticked at the
        intervals.
    """
    series = list(series)
    if not series:
        raise ValueError("plot_interval_bands needs at least one series")
    fig, pairs = _axes(ax, len(series))
    for k, (sr, (ax_s, ax_w)) in enumerate(zip(series, pairs, strict=True)):
        colour = f"C{k}"
        order = np.argsort(sr.step_hz)
        x = sr.step_hz[order]
        for a, val, u, ref, what in ((ax_s, sr.sigma, sr.u_sigma, sr.ref_sigma, "sigma (1/s)"),
                                     (ax_w, sr.omega, sr.u_omega, sr.ref_omega,
                                      "omega (rad/s)")):
            val, u = val[order], u[order]
            a.plot(x, val, "o-", color=colour, label="critical pole")
            ok = np.isfinite(val) & np.isfinite(u)
            if ok.any():
                a.fill_between(x[ok], (val - u)[ok], (val + u)[ok], color=colour, alpha=0.25,
                               linewidth=0, label="+-1 u (the rig's checks)")
            if ref is not None:
                a.axhline(ref, color="k", linestyle="--", linewidth=1, label="eigenvalue")
            a.set_xscale("log")
            # the intervals themselves as ticks (a log axis would label decades)
            a.set_xticks(x, [f"{v:g}" for v in x])
            a.minorticks_off()
            a.ticklabel_format(axis="y", useOffset=False)  # omega reads as rad/s, no offset
            a.set_xlabel("sweep interval (Hz)")
            a.set_ylabel(what)
            a.grid(True, alpha=0.3)
            a.set_title(f"{sr.label}: critical {what.split()[0]}", fontsize=9)
        ax_s.legend(fontsize=7)
    return fig


__all__ = ["IntervalSeries", "plot_interval_bands"]
