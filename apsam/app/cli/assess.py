"""``apsam assess``: the stability assessment of measured or simulated admittance data.

::

    apsam assess DATA [--r OHM] [--l HENRY] [--c FARAD] [--grid FILE]
                 [--scenario NAME|FILE [--set K=V]...] [--f1 HZ]
                 [--form admittance|impedance] [--estimator NAME] [--noise REL]
                 [--json] [--plot DIR [--force]]

``DATA`` is a CSV, NPZ or MAT file (the formats of :mod:`apsam.formats.native`), or the word
``example`` for the
bundled exact synthetic data set (``apsam/data/example_admittance.csv``, built by
``examples/make_example_data.py``); for the example the grid recorded in its metadata is
used when no grid option is given.

The grid is a series R-L(-C) branch (``--r`` and ``--l``, optional ``--c``; SI units), a
measured grid impedance (``--grid FILE``), or the R, L and C seen from the DFIG terminal in an
EMT scenario (``--scenario``, with ``--set`` overrides; needs the ``emt`` package).

With ``--json`` stdout is one JSON object (the keys of :meth:`apsam.results.Assessment.to_json`,
plus ``data``, ``grid`` and ``f1_hz``); without it a short human summary. Exit status 0 for
any verdict; bad input gives one line on stderr and exit status 2 (:class:`InputError`,
handled by :func:`apsam.app.cli.dispatch.main`).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import warnings
from importlib import resources
from pathlib import Path

import numpy as np

from apsam.app import models
from apsam.errors import InputError
from apsam.grid import MeasuredGrid, SeriesRLC

from .common import jsonable, note_first_compile, scenario_list
from .scan_input import add_scan_input_arguments, read_scan

#: The word that selects the bundled example data set.
EXAMPLE_NAME = "example"
EXAMPLE_FILE = "example_admittance.csv"
FORMS = ("admittance", "impedance")
#: Fewest frequency samples the command passes on to the assessment (a local cubic model of D
#: needs four); :func:`apsam.assess.assess` applies its own, larger minimum.
DEFAULT_MIN_POINTS = 4


def example_path() -> Path:
    """Path of the bundled example data set."""
    return Path(str(resources.files("apsam") / "data" / EXAMPLE_FILE))


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``assess`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(
        "assess",
        help="assess stability from 2x2 admittance data and a grid (APSAM + GNC)",
        description="Argument-principle stability assessment (APSAM) of a device given as "
        "MSD admittance data against a grid: verdict, RHP-zero count, whether the data "
        "resolve it, the critical pole, and the GNC cross-check.",
    )
    p.add_argument("data", metavar="DATA",
                   help=f"CSV, NPZ or MAT file, or '{EXAMPLE_NAME}' for the bundled example")
    g = p.add_argument_group("grid (one of: --r/--l[/--c], --grid, --scenario)")
    g.add_argument("--r", metavar="OHM", type=float, help="series resistance, ohm (no default)")
    g.add_argument("--l", metavar="HENRY", type=float, help="series inductance, H (no default)")
    g.add_argument("--c", metavar="FARAD", type=float,
                   help="series capacitance, F (default: none, an R-L grid)")
    g.add_argument("--grid", metavar="FILE",
                   help="measured MSD grid impedance (CSV/NPZ/MAT; no default)")
    g.add_argument("--scenario", metavar="NAME|FILE",
                   help="EMT scenario whose grid R, L, C (seen from the device) to use: "
                   f"{scenario_list()}, or a TOML file (no default)")
    g.add_argument("--set", metavar="K=V", action="append", default=[], dest="sets",
                   help="scenario override (repeatable), e.g. --set grid.cs=800e-6")
    p.add_argument("--f1", metavar="HZ", type=float,
                   help="fundamental frequency, Hz (default: the file's '# f1_hz' line)")
    p.add_argument("--form", choices=FORMS, default="admittance",
                   help="det(I + Z_grid Y_DFIG) (admittance, default) or "
                   "det(I + Z_DFIG Y_grid) (impedance)")
    p.add_argument("--estimator", metavar="NAME",
                   help="critical-pole estimator (default: the best available)")
    p.add_argument("--noise", metavar="REL", type=float, default=None,
                   help="declared relative noise of the data (RMS of the complex relative "
                   "error of an entry, e.g. 0.001 for 0.1%%) (default: estimated from the "
                   "data, or with --noise-model per-point the file's columns u11..u22)")
    p.add_argument("--noise-model", choices=("estimated", "per-point"), default="estimated",
                   help="without --noise: the one level estimated from the data (default) or "
                   "the file's per-point uncertainty columns u11..u22 (an apsam sweep writes "
                   "them; see docs/method/verdict.md for why this is not yet the default)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="DIR",
                   help="write the figures (PNG and SVG) into DIR (default: no figures)")
    p.add_argument("--force", action="store_true", help="with --plot: overwrite figures")
    p.add_argument("--strict", action="store_true", help="with --scenario: the operating "
                   "point's ratings and validity warnings (the device's ratings) are errors "
                   "(exit 2)")
    add_scan_input_arguments(p, f1=False)
    add_scan_input_arguments(p, prefix="grid-", f1=False, what="--grid FILE")
    p.set_defaults(func=run)
    return p


# -- input -------------------------------------------------------------------------------
def _finite(name: str, value: float | None, unit: str) -> None:
    if value is not None and not math.isfinite(value):
        raise InputError(f"{name} must be a finite number of {unit}, got {value!r}")


def _resolve_data_path(data: str) -> tuple[Path, bool]:
    """The file to read and whether it is the bundled example."""
    if data == EXAMPLE_NAME and not Path(data).exists():
        return example_path(), True
    return Path(data), False


def _read_device(args) -> tuple[object, bool, list[str]]:
    """Read DATA; Python warnings raised while loading become assessment warnings."""
    path, is_example = _resolve_data_path(args.data)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        device = read_scan(path, args)
    notes = [f"{path.name}: {w.message}" for w in caught]
    return device, is_example, notes


def _series_grid(r, l, c, where: str) -> SeriesRLC:
    try:
        return SeriesRLC(float(r), float(l), None if c is None else float(c))
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def _grid_from_scenario(name: str, sets: list[str]) -> SeriesRLC:
    """Grid R, L, C seen from the device terminal, from a scenario (emt imported here, so
    that ``apsam assess`` of a scan alone does not load it)."""
    import emt

    return models.grid_impedance(emt.load_scenario(name, list(sets)))


def _build_grid(args, device, is_example: bool):
    """The grid model and a sentence saying where it came from."""
    rlc_given = any(v is not None for v in (args.r, args.l, args.c))
    chosen = [n for n, on in (("--r/--l/--c", rlc_given), ("--grid", args.grid is not None),
                              ("--scenario", args.scenario is not None)) if on]
    if len(chosen) > 1:
        raise InputError(f"give only one grid ({' or '.join(chosen)} were both given)")
    if args.strict and args.scenario is None:
        raise InputError("--strict needs --scenario (it makes the scenario's operating-point "
                         "ratings warnings errors; data files have no ratings to check)")
    if args.sets and args.scenario is None:
        raise InputError("--set needs --scenario")
    for name, value, unit in (("--r", args.r, "ohm"), ("--l", args.l, "H"),
                              ("--c", args.c, "F")):
        _finite(name, value, unit)
    if rlc_given:
        if args.r is None or args.l is None:
            raise InputError("a series grid needs both --r OHM and --l HENRY (--c optional)")
        grid = _series_grid(args.r, args.l, args.c, "--r/--l/--c")
        return grid, grid.describe()
    if args.grid is not None:
        gpath = Path(args.grid)
        gdata = read_scan(gpath, args, prefix="grid-", f1_hz=device.f1_hz)
        if abs(gdata.f1_hz - device.f1_hz) > 1e-9:
            raise InputError(f"{gpath}: f1 = {gdata.f1_hz:g} Hz, but the data have "
                             f"f1 = {device.f1_hz:g} Hz")
        grid = MeasuredGrid(gdata)
        return grid, grid.describe()
    if args.scenario is not None:
        grid = _grid_from_scenario(args.scenario, args.sets)
        return grid, f"{grid.describe()} (scenario {args.scenario})"
    if is_example and "grid_l_h" in device.meta:
        m = device.meta
        grid = _series_grid(m.get("grid_r_ohm", 0.0), m["grid_l_h"], m.get("grid_c_f"),
                            "example metadata")
        return grid, f"{grid.describe()} (from the example's metadata)"
    raise InputError("no grid given: use --r OHM --l HENRY [--c FARAD], --grid FILE or "
                     "--scenario NAME")


def _check_options(args) -> None:
    _finite("--f1", args.f1, "Hz")
    if args.f1 is not None and args.f1 <= 0:
        raise InputError(f"--f1 must be > 0 Hz, got {args.f1:g}")
    _finite("--noise", args.noise, "(relative)")
    if args.noise is not None and args.noise < 0:
        raise InputError(f"--noise must be >= 0 (a relative error), got {args.noise:g}")
    if args.estimator is not None:
        try:
            names = importlib.import_module("apsam.critical_pole.estimate").ESTIMATORS
        except ModuleNotFoundError as exc:
            if exc.name != "apsam.critical_pole.estimate":
                raise
            names = None  # not installed yet: the assessment itself will judge the name
        if names is not None and args.estimator not in names:
            raise InputError(f"unknown estimator {args.estimator!r} "
                             f"(choose from {', '.join(names)})")


def _check_plot_targets(args) -> None:
    if args.plot is None:
        return
    from apsam.plots.assessment import figure_paths

    out = Path(args.plot)
    if out.exists() and not out.is_dir():
        raise InputError(f"--plot {out}: exists and is not a directory")
    if not args.force:
        existing = [p for p in figure_paths(out) if p.exists()]
        if existing:
            raise InputError(f"{existing[0]}: file exists (refusing to overwrite it; "
                             "use --force)")


# -- output ------------------------------------------------------------------------------
def result_json(assessment, *, data: str, grid: str, f1_hz: float,
                extra_warnings: list[str]) -> dict:
    """The ``--json`` object: the assessment's keys plus where data and grid came from."""
    out = assessment.to_json()
    out["warnings"] = list(extra_warnings) + list(out.get("warnings", []))
    out.setdefault("data", data)
    out.setdefault("grid", grid)
    out.setdefault("f1_hz", float(f1_hz))
    return jsonable(out)


def _noise_line(extra: dict) -> str:
    """The summary's ``noise:`` line from an assessment's ``extra``: which noise model was
    used and its level (relative RMS per entry), the estimated level beside it."""
    est = extra.get("noise_rel_estimated")
    used = extra.get("noise_rel", 0.0)
    nm = extra.get("noise") or {}
    if nm.get("model") == "per-point":
        # the file's own error bars; the one estimated level beside them, for comparison
        return (f"noise: per-point from the data's uncertainty columns (median "
                f"{nm['per_point_median_rel']:.2g}, max {nm['per_point_max_rel']:.2g}, "
                f"reference {used:.2g})"
                + (f" (estimate {est:.2g})" if est is not None else "")
                + " (relative RMS per entry)")
    return ("noise: " + (f"declared {used:.2g}" if extra.get("noise_declared")
                         else f"estimated from the data {used:.2g}")
            + (f" (estimate {est:.2g})" if extra.get("noise_declared")
               and est is not None else "") + " (relative RMS per entry)")


def _model_line(model: dict) -> str:
    """The summary's ``model route:`` line from the model route's JSON
    (``extra["model"]``): order, residual, count and whether it agrees with the winding."""
    mc = model.get("critical_pole")
    agree = {True: "agrees with", False: "DISAGREES with", None: "cannot be compared "
             "with"}[model.get("agrees")]
    with_local = model.get("rhp_zeros_with_local")
    local_txt = "" if with_local in (None, model["rhp_zeros"]) else \
        f" ({with_local} with the local estimate's side of a zero it places poorly)"
    return (f"model route: order {model['order']}, fit residual "
            f"{model['fit_residual']:.2g}, {model['rhp_zeros']} RHP zero(s){local_txt}; "
            f"{agree} the winding" + (f"; rightmost zero in band {mc['real']:.4g} "
                                      f"{mc['imag']:+.6g}j" if mc else ""))


def summary_lines(assessment, *, data: str, grid: str, device, extra_warnings) -> list[str]:
    """A short human summary of an assessment."""
    a = assessment
    f = device.freq_hz
    lines = [f"data: {data} ({len(device)} points, {f[0]:g} .. {f[-1]:g} Hz, "
             f"f1 = {device.f1_hz:g} Hz, {device.kind})",
             f"grid: {grid}",
             f"form: {a.form}"]
    count = "an unknown number of" if a.rhp_zeros is None else str(a.rhp_zeros)
    if a.resolved:
        verdict = "STABLE" if a.stable else "UNSTABLE"
    else:
        verdict = "NOT RESOLVED (never reported stable)"
    lines.append(f"verdict: {verdict}, {count} RHP zero(s) of D(s)"
                 + ("" if a.resolved else " by the best reading of these data"))
    lines.append(_noise_line(a.extra))
    model = a.extra.get("model")
    if model is not None:
        lines.append(_model_line(model))
    if not a.resolved:
        if a.unresolved:
            lines.append("  refine the data (denser samples) in:")
            lines.extend(f"    {u.fmin_hz:g} .. {u.fmax_hz:g} Hz: {u.reason}"
                         for u in a.unresolved)
        else:
            lines.append("  (see the warnings)")
    lo, hi = a.stable_region
    lines.append(f"IDTA: {len(a.crossings)} axis crossings, stable region [{lo}, {hi}]"
                 + (f", last level {a.crossings[-1].level}" if a.crossings else ""))
    cp = a.critical_pole
    if cp is None:
        lines.append("critical pole: none estimated")
    else:
        w1 = 2.0 * np.pi * device.f1_hz
        mirror = cp.mirror(device.f1_hz)
        lines.append(f"critical pole ({cp.estimator}): sigma = {cp.real:.4g} 1/s, "
                     f"omega = {cp.imag:.6g} rad/s ({cp.imag / (2 * np.pi):.5g} Hz), "
                     "stationary frame")
        if cp.uncertainty is not None:
            lines.append(f"  uncertainty (1 sd): +-{cp.uncertainty[0]:.2g} 1/s, "
                         f"+-{cp.uncertainty[1]:.2g} rad/s")
        lines.append(f"  mirror zero: {mirror.real:.4g} + j{mirror.imag:.6g} 1/s "
                     f"({mirror.imag / (2 * np.pi):.5g} Hz) = sigma + j(2 w1 - w_o)")
        lines.append(f"  dq-frame mode: {cp.real:.4g} +- j{abs(cp.imag - w1):.6g} 1/s "
                     f"({abs(cp.imag - w1) / (2 * np.pi):.5g} Hz)")
        lines.append(f"  seed columns: f = {cp.freq_hz:g} Hz, Re D = {cp.re_d:.5g}, "
                     f"a = {cp.a:.5g}, b = {cp.b:.5g}")
    if a.gnc is None:
        lines.append("GNC: not computed")
    else:
        agree = "agrees with" if a.gnc.rhp_zeros == a.extra.get("winding_rhp_zeros") \
            else "DISAGREES with"
        enc = ", ".join(f"{e:+d}" for e in a.gnc.encirclements)
        lines.append(f"GNC: {a.gnc.rhp_zeros} RHP zero(s) (clockwise encirclements of -1 "
                     f"per locus: {enc}); {agree} the D trajectory's winding on the same "
                     "samples (the same determinant: a check of the path, not an "
                     "independent count)")
    all_warnings = list(extra_warnings) + list(a.warnings)
    if all_warnings:
        lines.append("warnings:")
        lines.extend(f"  - {w}" for w in all_warnings)
    return lines


# -- the command -------------------------------------------------------------------------
def run(args) -> int:
    """Run ``apsam assess``; returns the exit status (0 whatever the verdict)."""
    # every check of the user's input comes before the (slower) assessment
    _check_options(args)
    _check_plot_targets(args)
    device, is_example, notes = _read_device(args)
    grid, grid_text = _build_grid(args, device, is_example)
    note_first_compile("assess", "fit", ["fit"])
    if args.scenario is not None:  # ratings of the scenario's operating point
        try:
            notes.extend(importlib.import_module("emt.devices.dfig.ratings").scenario_warnings(
                args.scenario, args.sets, strict=args.strict))
        except ModuleNotFoundError:  # an emt without ratings (or a stand-in): no check
            pass
    try:
        assess_module = importlib.import_module("apsam.assess")
    except ModuleNotFoundError as exc:
        if exc.name != "apsam.assess":
            raise
        raise InputError("apsam.assess is not available in this installation") from None
    # the assessment judges "too few points" itself (after any mirror completion); this only
    # stops data too short for anything before it gets there
    if len(device) < DEFAULT_MIN_POINTS:
        raise InputError(f"{args.data}: {len(device)} frequency point(s); the assessment "
                         f"needs at least {DEFAULT_MIN_POINTS}")
    data_text = str(example_path()) if is_example else str(args.data)
    # Python warnings of the numerics join the assessment's warnings (one list, in the JSON
    # too) instead of multi-line stderr noise
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            assessment = assess_module.assess(
                device, grid, form=args.form, estimator=args.estimator, noise_rel=args.noise,
                use_uncertainty=args.noise_model == "per-point")
        except InputError as exc:
            raise InputError(f"{args.data}: {exc}") from None
    notes.extend(f"{w.category.__name__}: {w.message}" for w in caught)
    if args.plot is not None:
        from apsam.plots.assessment import save_all

        written = save_all(assessment, device, args.plot, overwrite=args.force)
        notes_plot = f"figures: {len(written)} files in {args.plot}"
    else:
        notes_plot = None
    if args.json:
        print(json.dumps(result_json(assessment, data=data_text, grid=grid_text,
                                     f1_hz=device.f1_hz, extra_warnings=notes),
                         allow_nan=False))
    else:
        lines = summary_lines(assessment, data=data_text, grid=grid_text, device=device,
                              extra_warnings=notes)
        if notes_plot:
            lines.append(notes_plot)
        print("\n".join(lines))
    return 0
