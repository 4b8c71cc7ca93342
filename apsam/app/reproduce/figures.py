"""The figures of ``apsam reproduce``'s report (:mod:`apsam.app.reproduce.report`), drawn from the
study's artifacts (:class:`apsam.app.reproduce.seed_study.Study`) and written as PNG files.

Figures are addressed like the artifacts they are drawn from: by the case's
:class:`~apsam.app.reproduce.cases.CaseKey` (a whole section for the grids of IDTA
diagrams) and the kind of figure, :func:`figure_key`.
"""

from __future__ import annotations

import math
from pathlib import Path

from matplotlib.figure import Figure

from apsam.app.reproduce.cases import CaseKey, Section
from apsam.app.validation.plots import plot_phase_current
from apsam.plots.assessment import plot_dt_curves, plot_gnc, plot_idta, plot_trajectory
from apsam.plots.interval import IntervalSeries, plot_interval_bands

#: The kinds of figure of one case: file-name suffix of each.
SUFFIX = {"dt": "-dt", "traj": "-trajectory", "idta": "-idta", "gnc": "-gnc",
          "td": "-phase-a", "interval": "-interval"}


def figure_key(case: CaseKey, kind: str) -> tuple[CaseKey, str]:
    """The key of a figure in :func:`make_figures`' result: the case and the kind (``"dt"``,
    ``"traj"``, ``"idta"``, ``"gnc"``, ``"td"``, ``"interval"``)."""
    return (case, kind)


def image_lines(figs: dict, case: CaseKey, kind: str, caption: str) -> list[str]:
    """The report's Markdown lines of a figure of :func:`make_figures` (none when the
    figure was not made)."""
    key = figure_key(case, kind)
    return [f"![{caption}]({figs[key]})", ""] if key in figs else []


def _save(fig: Figure, outdir: Path, name: str) -> str:
    fig.savefig(outdir / f"{name}.png", dpi=110)
    return f"{name}.png"


def _grid_of_idta(assessments: dict, keys, titles) -> Figure:
    n = len(keys)
    fig = Figure(figsize=(4.2 * min(n, 3), 3.4 * math.ceil(n / 3)))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.1, top=0.9, wspace=0.35, hspace=0.5)
    for k, (key, title) in enumerate(zip(keys, titles, strict=True)):
        ax = fig.add_subplot(math.ceil(n / 3), min(n, 3), k + 1)
        a = assessments[key]
        plot_idta(a, ax=ax)
        reading = f"{'stable' if a.rhp_zeros == 0 else 'unstable'}, {a.rhp_zeros} RHP zero(s)"
        # an unresolved verdict is its own outcome (its reason is in the report's text)
        ax.set_title(f"{title}: " + (reading if a.resolved else
                                     f"unresolved (best reading {reading})"), fontsize=9)
        ax.legend().remove()
    return fig


def _sim_figures(key: CaseKey, a, outdir: Path, figs: dict) -> None:
    """DT curves and D trajectory zoomed on the critical pole, IDTA and GNC of one
    simulation case."""
    name = key.name
    cp = a.critical_pole
    zoom = (None, None) if cp is None else (cp.freq_hz - 10.0, cp.freq_hz + 10.0)
    figs[figure_key(key, "dt")] = _save(plot_dt_curves(a, fmin_hz=zoom[0], fmax_hz=zoom[1]),
                                        outdir, name + SUFFIX["dt"])
    figs[figure_key(key, "traj")] = _save(plot_trajectory(a, fmin_hz=zoom[0],
                                                          fmax_hz=zoom[1]),
                                          outdir, name + SUFFIX["traj"])
    figs[figure_key(key, "idta")] = _save(plot_idta(a), outdir, name + SUFFIX["idta"])
    if a.gnc is not None:
        figs[figure_key(key, "gnc")] = _save(plot_gnc(a.gnc, radius=3.0), outdir,
                                             name + SUFFIX["gnc"])


def interval_series(s4: dict) -> list[IntervalSeries]:
    """The interval study's assessed poles (section 4 of ``results.json``) as one
    :class:`~apsam.plots.interval.IntervalSeries` per Krp (NaN where a pole or its bars are
    missing), the eigenvalue as reference."""
    out = []
    for c in s4.get("cases", []):
        rows = [r for r in c["rows"] if r.get("assessed") is not None]
        if not rows:
            continue
        z = [r["assessed"]["z_o"] or [math.nan, math.nan] for r in rows]
        u = [r["assessed"]["uncertainty"] or [math.nan, math.nan] for r in rows]
        eig = c.get("eigen")
        out.append(IntervalSeries(
            label=f"Krp {c['krp']:g}", step_hz=[r["step_hz"] for r in rows],
            sigma=[v[0] for v in z], omega=[v[1] for v in z],
            u_sigma=[v[0] for v in u], u_omega=[v[1] for v in u],
            ref_sigma=None if eig is None else eig[0],
            ref_omega=None if eig is None else eig[1]))
    return out


def make_figures(study, outdir: Path) -> dict:
    """Write the report's PNG figures; returns :func:`figure_key` -> file name."""
    from ..validation.event_study import result_envelope

    art = study.artifacts
    asm = art["assessments"]
    figs: dict = {}
    for key, a in asm.items():
        if key.section is Section.SIM:
            _sim_figures(key, a, outdir, figs)
    hil = [k for k in asm if k.section is Section.HIL]
    if hil:
        figs[figure_key(CaseKey(Section.HIL), "idta")] = _save(
            _grid_of_idta(asm, hil, [f"Cs = {k.value:g} uF" for k in hil]), outdir, "hil-idta")
    wind = [k for k in asm if k.section is Section.WIND]
    if wind:
        figs[figure_key(CaseKey(Section.WIND), "idta")] = _save(
            _grid_of_idta(asm, wind, [f"{k.value:g} m/s" for k in wind]), outdir, "wind-idta")
    for key, a in asm.items():
        if key.section is Section.APPENDIX_A or (key.section is Section.FORM
                                                 and key.variant == "impedance"):
            figs[figure_key(key, "idta")] = _save(plot_idta(a), outdir, key.name)
    series = interval_series(study.results.get("s4") or {})
    if series:
        # the whole simulation section's figure (its key has no case, hence no case name)
        figs[figure_key(CaseKey(Section.SIM), "interval")] = _save(
            plot_interval_bands(series), outdir, Section.SIM.value + SUFFIX["interval"])
    for key, v in art["validations"].items():
        env = result_envelope(v)
        t_ev = v.excitation.events[0].t if v.excitation.events else None
        fig = plot_phase_current(v.t, v.i_a, envelope=env, window=v.ringdown.window,
                                 t_event=t_ev, title=f"{key.name}: {v.excitation.label}")
        figs[figure_key(key, "td")] = _save(fig, outdir, key.name + SUFFIX["td"])
    return figs


__all__ = ["SUFFIX", "figure_key", "interval_series", "make_figures"]
