"""Figure of the aggregated turbine's error (matplotlib; PNG and SVG): the critical
sub-synchronous mode of a detailed farm and of its one-turbine aggregate against the spread
of the turbines' wind speeds (``benchmarks/bench_farm_aggregation.py``).

Built on :class:`matplotlib.figure.Figure` directly, never through ``pyplot``; the function
takes the data and an optional ``ax`` and returns the Figure; nothing here computes beyond
formatting (the numbers come from the benchmark).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from .assessment import write_figures
from .margin import sigma_frequency_figure

TWO_PI = 2.0 * np.pi
#: Name of the file :func:`save_aggregation_figure` writes (without extension).
FIGURE_NAME = "farm_aggregation"


def plot_aggregation_error(data: dict, ax=None) -> Figure:
    """Sigma (1/s) and dq frequency (Hz) of the critical sub-synchronous mode against the
    wind-speed spread (m/s): the detailed farm's and the aggregate's eigenvalues (lines,
    exact) and, where given, the assessment's poles (markers, with their 1-sigma bars).

    Parameters
    ----------
    data : dict
        ``spread_m_s`` (k,); ``detailed`` and ``aggregate``: ``{"sigma": (k,) 1/s,
        "omega": (k,) rad/s}`` (the eigenvalues, dq); optional ``assessed_detailed`` and
        ``assessed_aggregate``: the same with ``sigma_unc`` (1/s) and ``omega_unc``
        (rad/s), NaN where not assessed.
    ax : matplotlib Axes, optional
        Draw sigma there and the frequency on its twin (right) axis; default a new figure
        with two panels (sigma above, frequency below).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        fig, ax_s, ax_f = sigma_frequency_figure(left=0.14)
    else:
        fig, ax_s = ax.figure, ax
        ax_f = ax.twinx()
    x = np.asarray(data["spread_m_s"], dtype=float)
    styles = {"detailed": ("tab:blue", "detailed farm"),
              "aggregate": ("tab:orange", "aggregate (1 turbine x N)")}
    for key, (color, label) in styles.items():
        sig = np.asarray(data[key]["sigma"], dtype=float)
        om = np.abs(np.asarray(data[key]["omega"], dtype=float))
        ax_s.plot(x, sig, ".-", color=color, lw=1.2, label=f"{label}: eigenvalue")
        ax_f.plot(x, om / TWO_PI, ".-" if ax is None else ".:", color=color, lw=1.2,
                  label=f"{label}: eigenvalue")
        got = data.get(f"assessed_{key}")
        if got is not None:
            s = np.asarray(got["sigma"], dtype=float)
            w = np.abs(np.asarray(got["omega"], dtype=float))
            ax_s.errorbar(x, s, yerr=np.asarray(got["sigma_unc"], dtype=float), fmt="o",
                          ms=4, mfc="none", color=color, label=f"{label}: assessment")
            ax_f.errorbar(x, w / TWO_PI, yerr=np.asarray(got["omega_unc"], dtype=float)
                          / TWO_PI, fmt="o", ms=4, mfc="none", color=color)
    ax_s.axhline(0.0, color="0.6", lw=0.8)
    ax_s.set_ylabel("sigma, 1/s")
    ax_s.grid(True, lw=0.3)
    ax_s.legend(fontsize=7, loc="best")
    ax_f.set_ylabel("dq frequency, Hz")
    if ax is None:
        ax_f.grid(True, lw=0.3)
        ax_f.set_xlabel("wind-speed spread, m/s")
        for t in ax_s.get_xticklabels():
            t.set_visible(False)
    else:
        ax_s.set_xlabel("wind-speed spread, m/s")
    ax_s.set_title(data.get("title", "critical sub-synchronous mode: detailed vs aggregated"),
                   fontsize=9)
    return fig


def save_aggregation_figure(data: dict, outdir, formats=("png", "svg"), *,
                            overwrite: bool = False):
    """Write :func:`plot_aggregation_error` of ``data`` into ``outdir``
    (:func:`apsam.plots.assessment.write_figures`); returns the paths."""
    return write_figures({FIGURE_NAME: lambda: plot_aggregation_error(data)}, outdir,
                         formats, overwrite=overwrite)


__all__ = ["FIGURE_NAME", "plot_aggregation_error", "save_aggregation_figure"]
