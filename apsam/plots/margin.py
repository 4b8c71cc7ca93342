"""Figures of a stability margin (:class:`apsam.margin.compute.MarginResult`; matplotlib, PNG and
SVG).

Built on :class:`matplotlib.figure.Figure` directly, never through ``pyplot``: no global
state. Each function takes the result and an optional ``ax`` and returns the Figure; nothing
here computes beyond formatting.

* :func:`plot_locus` - sigma and frequency of the critical zero against the parameter, the
  boundaries marked (with their uncertainty), the unresolved parts shaded, the operating
  value and the white-box locus when present;
* :func:`plot_trajectory_family` - D(jw) near the origin for the few values of p the result
  keeps (range ends, either side of each boundary, the operating value);
* :func:`save_margin_figures` - both into a directory.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from .assessment import write_figures

FORMATS = ("png", "svg")
#: Names of the files written by :func:`save_margin_figures` (without extension).
FIGURE_NAMES = ("margin_locus", "margin_trajectories")

TWO_PI = 2.0 * np.pi


def _unresolved_spans(p: np.ndarray, resolved: np.ndarray) -> list[tuple[float, float]]:
    """Ranges of p to shade: each unresolved sample widened to the midpoints with its
    neighbours (the locus is unknown up to there)."""
    if p.size == 0:
        return []
    mids = np.concatenate([[p[0]], 0.5 * (p[:-1] + p[1:]), [p[-1]]])
    spans: list[tuple[float, float]] = []
    for i in np.flatnonzero(~resolved):
        a, b = float(mids[i]), float(mids[i + 1])
        if spans and abs(spans[-1][1] - a) <= 1e-12 * max(1.0, abs(a)):
            spans[-1] = (spans[-1][0], b)
        else:
            spans.append((a, b))
    return spans


def sigma_frequency_figure(left: float = 0.13):
    """``(figure, sigma axes, frequency axes)``: two panels sharing the abscissa, sigma above
    (the layout of a locus against a parameter)."""
    fig = Figure(figsize=(6.4, 5.6))
    fig.subplots_adjust(left=left, right=0.96, bottom=0.1, top=0.93, hspace=0.12)
    ax_s = fig.add_subplot(2, 1, 1)
    return fig, ax_s, fig.add_subplot(2, 1, 2, sharex=ax_s)


def plot_locus(result, ax=None) -> Figure:
    """The critical zero's locus against the parameter.

    Parameters
    ----------
    result : MarginResult
    ax : Axes or sequence of two Axes, optional
        Two axes: sigma (1/s) on the first, frequency (Hz) on the second; one axes: sigma
        only. Default: a new figure with both, sharing the abscissa.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        fig, ax_s, ax_f = sigma_frequency_figure()
    elif isinstance(ax, Sequence):
        ax_s, ax_f = ax[0], ax[1]
        fig = ax_s.figure
    else:
        ax_s, ax_f, fig = ax, None, ax.figure
    p, real, imag = np.asarray(result.p), np.asarray(result.real), np.asarray(result.imag)
    resolved = np.asarray(result.resolved, dtype=bool)
    axes = [a for a in (ax_s, ax_f) if a is not None]
    for a in axes:
        for k, (lo, hi) in enumerate(_unresolved_spans(p, resolved)):
            a.axvspan(lo, hi, color="0.85", lw=0, label="unresolved" if k == 0 else None)
        for k, b in enumerate(result.boundaries):
            a.axvline(b.value, color="tab:red", lw=1.2,
                      label=f"boundary {b.value:.5g} {result.unit}" if k < 3 else None)
            if b.uncertainty:
                a.axvspan(b.value - b.uncertainty, b.value + b.uncertainty, color="tab:red",
                          alpha=0.2, lw=0)
        if result.operating is not None and result.range[0] <= result.operating <= \
                result.range[1]:
            a.axvline(result.operating, color="tab:green", lw=1, ls="--",
                      label=f"operating {result.operating:.5g}")
    ax_s.axhline(0.0, color="0.3", lw=0.7)
    ax_s.plot(p, real, ".-", color="tab:blue", ms=4, lw=1, label="one scan")
    wb = result.white_box
    if wb is not None:
        ax_s.plot(wb.p, wb.real, "x--", color="tab:purple", ms=4, lw=1,
                  label="white box (op. point re-solved)")
    ax_s.set_ylabel("\u03c3 of the critical zero (1/s)")
    ax_s.set_title(f"critical zero of D against {result.parameter}")
    ax_s.grid(True, lw=0.3)
    ax_s.legend(loc="best", fontsize=7)
    if ax_f is not None:
        ax_f.plot(p, imag / TWO_PI, ".-", color="tab:orange", ms=4, lw=1, label="one scan")
        if wb is not None:
            # the white box's MSD pair member nearest the one-scan locus
            hi_f = wb.imag / TWO_PI
            lo_f = 2.0 * result.f1_hz - hi_f
            ref = np.interp(wb.p, p[np.isfinite(imag)], imag[np.isfinite(imag)] / TWO_PI) \
                if np.isfinite(imag).any() else hi_f
            ax_f.plot(wb.p, np.where(np.abs(lo_f - ref) < np.abs(hi_f - ref), lo_f, hi_f),
                      "x--", color="tab:purple", ms=4, lw=1, label="white box")
        ax_f.set_ylabel("frequency (Hz, stationary)")
        ax_f.grid(True, lw=0.3)
        ax_f.legend(loc="best", fontsize=7)
    (ax_f or ax_s).set_xlabel(f"{result.parameter} ({result.unit})")
    return fig


def plot_trajectory_family(result, ax=None, *, radius: float | None = None) -> Figure:
    """D(jw) near the origin for the values of p the result keeps.

    Parameters
    ----------
    result : MarginResult
    ax : Axes, optional
    radius : float, optional
        Half-width of the view around the origin; default three times the largest of the
        trajectories' closest approaches to the origin (each passage is then visible).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        fig = Figure(figsize=(5.4, 5.0))
        fig.subplots_adjust(left=0.14, right=0.96, bottom=0.11, top=0.92)
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    closest = []
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
    for k, (pv, _f, d) in enumerate(result.trajectories):
        d = np.asarray(d)
        ax.plot(d.real, d.imag, "-", lw=1, color=colors[k % len(colors)],
                label=f"{result.parameter} = {pv:.5g}")
        if d.size:
            closest.append(float(np.min(np.abs(d))))
    if radius is None:
        radius = 3.0 * max(closest) if closest else 1.0
        radius = radius if np.isfinite(radius) and radius > 0 else 1.0
    ax.set_xlim(-radius, radius)
    ax.set_ylim(-radius, radius)
    ax.axhline(0.0, color="0.3", lw=0.7)
    ax.axvline(0.0, color="0.3", lw=0.7)
    ax.plot([0.0], [0.0], "k+", ms=12, mew=2)
    ax.set_xlabel("Re D")
    ax.set_ylabel("Im D")
    ax.set_title("D(j\u03c9) near the origin")
    ax.grid(True, lw=0.3)
    ax.legend(loc="upper right", fontsize=7)
    return fig


def figure_paths(outdir, formats: Sequence[str] = FORMATS) -> list[Path]:
    """The files :func:`save_margin_figures` writes."""
    outdir = Path(outdir)
    return [outdir / f"{n}.{fmt}" for n in FIGURE_NAMES for fmt in formats]


def save_margin_figures(result, outdir, formats: Sequence[str] = FORMATS, *,
                        overwrite: bool = False) -> list[Path]:
    """Write the locus and the trajectory family into ``outdir`` (created if needed).

    Raises
    ------
    InputError
        For an unknown format, an existing file (without ``overwrite``) or a directory that
        cannot be created.
    """
    return write_figures({"margin_locus": lambda: plot_locus(result),
                          "margin_trajectories": lambda: plot_trajectory_family(result)},
                         outdir, formats, overwrite=overwrite)


__all__ = ["FIGURE_NAMES", "figure_paths", "plot_locus", "plot_trajectory_family",
           "save_margin_figures"]
