"""``apsam margin``: stability margins in one grid parameter from one scan.

::

    apsam margin [DATA] --vary NAME=LO:HI [--r OHM --l HENRY [--c FARAD]]
                 [--scenario NAME|FILE [--set K=V]...] [--s-base VA --v-base V]
                 [--f1 HZ] [--form admittance|impedance] [--noise REL]
                 [--points N] [--max-points N] [--full-assess]
                 [--json] [--plot DIR [--force]]

On a network: ``apsam margin --network NET.toml --device NAME=FILE [--device ...]
--vary k=LO:HI | count=LO:HI | PORT.count=LO:HI [--points N] [--noise REL]
[--noise-model per-point] [--json]``: the compensation level of the network's
series-compensated branch, or the units online of a port, with the devices fixed as scanned
(:mod:`apsam.network.margin`); the same JSON.

``NAME`` is ``r`` (ohm), ``l`` (H), ``c`` (F) of the series grid, ``k`` (compensation level,
``X_C = k X_L`` at f1, the published screening's definition), ``scr`` (short-circuit ratio
at the grid's X/R; needs ``--s-base`` and ``--v-base``, or a scenario's ratings), or with
``--scenario`` a scenario grid parameter such as ``grid.cs`` (its own unit). The device is the
scan ``DATA`` (fixed: the screening assumption); with ``--scenario`` and no ``DATA`` it is the
scenario's exact linearised admittance at its operating point. With ``--scenario`` and a
``grid.*`` parameter the white-box answer is computed beside it: the closed-loop eigenvalues
with the operating point re-solved at every value (EMT model, imported here only).

With ``--json`` stdout is one object with ``parameter``, ``unit``, ``range``, ``boundaries``
(``value``, ``uncertainty``, ``rhp_below``, ``rhp_above``, ...), ``locus`` (``p``, ``real``,
``imag``, ``resolved``, ...) and ``warnings`` (plus ``operating``, ``closest_approach``,
``white_box``, ``data``, ``grid``, ``timing``). Exit status 0 whether or not a boundary is
found; bad input: one line on stderr, exit status 2.
"""

from __future__ import annotations

import importlib
import json
import math
import time
import warnings
from pathlib import Path

import numpy as np

from apsam.app import models
from apsam.errors import InputError
from apsam.grid import SeriesRLC

from .common import jsonable, note_first_compile, parse_range, scenario_list

FORMS = ("admittance", "impedance")


def register(subparsers):
    """Add the ``margin`` subcommand."""
    p = subparsers.add_parser(
        "margin", help="stability boundary in one grid parameter from one scan",
        description="The critical pole's locus and the stability boundary (critical series "
        "compensation, grid strength, line length ...) as one grid parameter moves, from "
        "one scan of the device; with --scenario also the white-box answer.")
    p.add_argument("data", metavar="DATA", nargs="?", default=None,
                   help="CSV, NPZ or MAT device scan (optional with --scenario: then the "
                   "scenario's exact linearised admittance)")
    p.add_argument("--vary", required=True, metavar="NAME=LO:HI",
                   help="r, l, c, k (X_C = k X_L at f1), scr, or grid.FIELD with --scenario")
    g = p.add_argument_group("grid (one of: --r/--l[/--c], --scenario)")
    g.add_argument("--r", metavar="OHM", type=float, help="series resistance, ohm (no default)")
    g.add_argument("--l", metavar="HENRY", type=float, help="series inductance, H (no default)")
    g.add_argument("--c", metavar="FARAD", type=float,
                   help="series capacitance, F (default: none, an R-L grid)")
    g.add_argument("--grid", metavar="FILE", help="measured grid impedance (has no parameter "
                   "to vary: refused with a message; no default)")
    g.add_argument("--scenario", metavar="NAME|FILE",
                   help=f"EMT scenario ({scenario_list()}, or a TOML file): its grid, and "
                   "the white-box answer for grid.FIELD (no default)")
    g.add_argument("--set", metavar="K=V", action="append", default=[], dest="sets",
                   help="scenario override (repeatable)")
    p.add_argument("--s-base", metavar="VA", type=float,
                   help="rated power for --vary scr (default: the scenario's machine "
                   "rating; needed without --scenario)")
    p.add_argument("--v-base", metavar="V", type=float,
                   help="rated line-line rms voltage for --vary scr (default: the "
                   "scenario's machine rating; needed without --scenario)")
    p.add_argument("--f1", metavar="HZ", type=float,
                   help="fundamental frequency, Hz (default: the scan's)")
    p.add_argument("--form", choices=FORMS, default="admittance",
                   help="det(I + Z_grid Y) (default) or det(I + Z_device Y_grid)")
    p.add_argument("--noise", metavar="REL", type=float, default=None,
                   help="declared relative noise of the scan (1 sd) (default 0, or with "
                   "--noise-model per-point the file's columns u11..u22, which also give "
                   "the locus and the boundaries their error bars)")
    p.add_argument("--noise-model", choices=("none", "per-point"), default="none",
                   help="without --noise: no noise (default) or the file's per-point "
                   "uncertainty columns u11..u22")
    p.add_argument("--points", metavar="N", type=int, default=None,
                   help="values of the parameter evaluated first (default 11)")
    p.add_argument("--max-points", metavar="N", type=int, default=None,
                   help="most values the adaptive refinement may reach (default 41)")
    p.add_argument("--full-assess", action="store_true",
                   help="count RHP zeros with the full assessment at every value (slower) "
                   "instead of the winding of D")
    n = p.add_argument_group("a network (instead of DATA and a grid)")
    n.add_argument("--network", metavar="NET.toml", default=None,
                   help="the network description (apsam assess-network's); --vary k "
                   "(compensation of its series-compensated branch), count or PORT.count "
                   "(default: none, a single port)")
    n.add_argument("--device", action="append", default=[], metavar="NAME=FILE",
                   help="with --network: one unit's scan of [[port]] NAME (repeat per port; "
                   "default: none)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="DIR",
                   help="write the figures (PNG and SVG) into DIR (default: no figures)")
    p.add_argument("--force", action="store_true", help="with --plot: overwrite figures")
    p.set_defaults(func=run)
    return p


# -- input -------------------------------------------------------------------------------
def parse_vary(text: str) -> tuple[str, float, float]:
    """``NAME=LO:HI`` -> (name, lo, hi); InputError naming what is wrong."""
    return parse_range(text, "--vary", "k=0:0.6")


def _check_numbers(args) -> None:
    for name, v in (("--r", args.r), ("--l", args.l), ("--c", args.c), ("--f1", args.f1),
                    ("--noise", args.noise), ("--s-base", args.s_base),
                    ("--v-base", args.v_base)):
        if v is not None and not math.isfinite(v):
            raise InputError(f"{name} must be a finite number, got {v!r}")
    if args.f1 is not None and args.f1 <= 0:
        raise InputError(f"--f1 must be > 0 Hz, got {args.f1:g}")
    if args.noise is not None and args.noise < 0:
        raise InputError(f"--noise must be >= 0 (a relative error), got {args.noise:g}")
    for name, v in (("--points", args.points), ("--max-points", args.max_points)):
        if v is not None and v < 3:
            raise InputError(f"{name} must be >= 3, got {v}")
    if args.sets and args.scenario is None:
        raise InputError("--set needs --scenario")


def _emt():
    try:
        return importlib.import_module("emt")
    except ImportError:
        raise InputError("--scenario needs the emt package, which is not importable here; "
                         "give the grid as --r/--l[/--c]") from None


class _ScenarioGrid:
    """``p -> scenario with NAME = p`` (cached), and its grid seen from the DFIG terminal."""

    def __init__(self, name: str, sets: list[str], field: str):
        self.emt = _emt()
        self.name, self.sets, self.field = name, list(sets), field
        self._cache: dict[float, object] = {}

    def scenario(self, p: float):
        if p not in self._cache:
            self._cache[p] = self.emt.load_scenario(
                self.name, [*self.sets, f"{self.field}={float(p)!r}"])
        return self._cache[p]

    def grid(self, p: float) -> SeriesRLC:
        return models.grid_impedance(self.scenario(p))


def _scenario_field(scenario, field: str) -> tuple[float, str, str]:
    """(value, unit, doc) of ``group.field`` in a scenario; InputError if not a grid one."""
    from emt.devices.dfig.params import describe_fields

    rows = {r["key"]: r for r in describe_fields(scenario.params)}
    group = field.partition(".")[0]
    if field not in rows:
        raise InputError(f"--vary {field}: the scenario has no parameter {field!r} (grid "
                         "parameters: " + ", ".join(k for k in rows if k.startswith("grid."))
                         + ")")
    if group != "grid":
        raise InputError(f"--vary {field}: not a grid parameter; one scan fixes the device, so "
                         "only the grid can vary (grid parameters: " + ", ".join(
                             k for k in rows if k.startswith("grid.")) + ")")
    row = rows[field]
    return float(row["value"]), str(row["unit"]), str(row["doc"])


def _build(args, name: str):
    """(base grid or family, scenario helper / scenario / None)."""
    from apsam.margin.compute import SERIES_PARAMETERS, GridFamily

    rlc = any(v is not None for v in (args.r, args.l, args.c))
    given = [n for n, on in (("--r/--l/--c", rlc), ("--grid", args.grid is not None),
                             ("--scenario", args.scenario is not None)) if on]
    if len(given) > 1:
        raise InputError(f"give only one grid ({' and '.join(given)} were both given)")
    if args.grid is not None:
        raise InputError(f"--vary {name}: a measured grid (--grid {args.grid}) has no "
                         "parameter to vary; give the grid as --r/--l[/--c] or --scenario")
    if not given:
        raise InputError("no grid given: use --r OHM --l HENRY [--c FARAD] or --scenario NAME")
    if "." in name and args.scenario is None:
        raise InputError(f"--vary {name}: a scenario parameter needs --scenario NAME|FILE")
    if "." not in name and name not in SERIES_PARAMETERS:
        raise InputError(f"--vary {name}: the grid model has no parameter {name!r} (choose "
                         f"{', '.join(SERIES_PARAMETERS)}, or grid.FIELD with --scenario)")
    if rlc:
        if args.r is None or args.l is None:
            raise InputError("a series grid needs both --r OHM and --l HENRY (--c optional)")
        try:
            base = SeriesRLC(args.r, args.l, args.c)
        except InputError as exc:
            raise InputError(f"--r/--l/--c: {exc}") from None
        return base, None
    emt = _emt()
    try:
        scenario = emt.load_scenario(args.scenario, list(args.sets))
    except (ValueError, KeyError, OSError) as exc:
        raise InputError(f"--scenario {args.scenario}: {exc}") from None
    base = models.grid_impedance(scenario)
    if "." in name:
        value, unit, doc = _scenario_field(scenario, name)
        helper = _ScenarioGrid(args.scenario, args.sets, name)
        fam = GridFamily(name, unit, doc, helper.grid, 0.0, True, value)
        return fam, helper
    return base, scenario


def _family(args, name, base_or_family, scenario, f1_hz):
    from apsam.margin.compute import GridFamily, series_family

    if isinstance(base_or_family, GridFamily):
        return base_or_family
    s_base, v_base = args.s_base, args.v_base
    if name == "scr" and scenario is not None:
        mach = scenario.params.machine
        s_base = mach.s_rated_va if s_base is None else s_base
        v_base = mach.v_rated_v if v_base is None else v_base
    return series_family(base_or_family, name, f1_hz, s_base_va=s_base, v_base_v=v_base)


def _device(args, scenario_name: str | None):
    """(device, text saying what the scan is, notes)."""
    from apsam.formats.native import read_response

    if args.data is not None:
        path = Path(args.data)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            dev = read_response(path, f1_hz=args.f1)
        return dev, str(path), [f"{path.name}: {w.message}" for w in caught]
    if args.scenario is None:
        raise InputError("DATA is needed (a device scan), or --scenario for the model's own "
                         "exact admittance")
    emt = _emt()
    from apsam.synthetic.devices import sweep_frequencies

    scenario = emt.load_scenario(args.scenario, list(args.sets))
    f1 = scenario.params.machine.f_rated_hz
    dev = models.device_admittance(scenario, sweep_frequencies("seed", f1))
    return dev, (f"exact linearised Y_DFIG of scenario {scenario_name} at its operating "
                 "point (no DATA; seed-like plan, 1 Hz in [0, 100) Hz, 10 Hz elsewhere)"), []


def _white_box(helper, lo, hi, f1_hz, notes):
    """The eigenvalue margin with the operating point re-solved at every value."""
    from apsam.margin.compute import eigen_margin

    def eig(p):
        try:
            return helper.emt.closed_loop_eigen(helper.scenario(p)).eigenvalues
        except (ValueError, RuntimeError, ArithmeticError) as exc:
            notes.append(f"white box: no operating point at {helper.field} = {p:.6g} ({exc})")
            return np.array([complex(np.nan, np.nan)])

    return eigen_margin(eig, lo, hi, f1_hz, points=21)


# -- output ------------------------------------------------------------------------------
def _differences(res) -> list[dict]:
    """One-scan minus white-box boundary, pairing each one-scan boundary with the nearest."""
    wb = res.white_box
    if wb is None or not wb.boundaries:
        return []
    out = []
    for b in res.boundaries:
        w = min(wb.boundaries, key=lambda x: abs(x.value - b.value))
        out.append({"one_scan": b.value, "white_box": w.value,
                    "difference": b.value - w.value,
                    "relative": (b.value - w.value) / w.value if w.value else None})
    return out


def summary_lines(res, *, data: str, grid: str, timing: dict) -> list[str]:
    u = "" if res.unit == "-" else f" {res.unit}"
    lines = [f"scan: {data}", f"grid: {grid}",
             f"parameter: {res.parameter} ({res.unit}) over {res.range[0]:g} .. {res.range[1]:g}, "
             f"{len(res.p)} values evaluated"]
    if res.real_uncertainty is not None:
        lines.append("noise: per-point from the scan's uncertainty columns (the locus and the "
                     "boundaries carry their error bars)")
    if res.boundaries:
        for b in res.boundaries:
            unc = "" if b.uncertainty is None else f" +- {b.uncertainty:.2g}"
            at = "" if not np.isfinite(b.zero) else f", at {b.zero.imag / (2 * np.pi):.4g} Hz"
            lines.append(f"boundary: {res.parameter} = {b.value:.6g}{unc}{u} (RHP zeros "
                         f"{b.rhp_below} below, {b.rhp_above} above; {b.method}{at})")
    else:
        # the state over the range is the resolved counts' (apsam.margin.compute.state_over_range),
        # never the signs of sigma alone
        state = (res.closest or {}).get("state")
        lines.append("boundary: none in the range" + (f" ({state}, read from the resolved "
                                                       "RHP counts)" if state else ""))
    op = res.operating_json()
    if op is not None:
        text = f"operating value: {op['value']:.6g}{u}"
        if op["boundary"] is not None:
            text += f"; distance to the boundary {op['distance']:+.4g}{u}"
            if op["ratio"] is not None:
                text += f" (boundary / operating = {op['ratio']:.4g})"
        lines.append(text)
    wb = res.white_box
    if wb is not None:
        if wb.boundaries:
            for b in wb.boundaries:
                lines.append(f"white box (operating point re-solved): {res.parameter} = "
                             f"{b.value:.6g}{u} (eigenvalues with Re > 0: {b.rhp_below} "
                             f"below, {b.rhp_above} above)")
        else:
            k = int(np.nanargmax(wb.real))
            lines.append(f"white box: no boundary; largest real part {wb.real[k]:.4g} 1/s at "
                         f"{res.parameter} = {wb.p[k]:.6g}")
        for d in _differences(res):
            lines.append(f"one scan - white box: {d['difference']:+.4g}{u}"
                         + (f" ({100 * d['relative']:+.3g} %)" if d["relative"] is not None
                            else ""))
    lines.append("locus (p, sigma 1/s, f Hz, RHP zeros, resolved):")
    for p, s, w, n, r in zip(res.p, res.real, res.imag, res.rhp, res.resolved, strict=True):
        lines.append(f"  {p:12.6g}  {s:10.4g}  {w / (2 * np.pi):9.4g}  {n:2d}  "
                     f"{'yes' if r else 'no'}")
    if res.warnings:
        lines.append("warnings:")
        lines.extend(f"  - {w}" for w in res.warnings)
    lines.append(f"time: {timing['cpu_s']:.2f} s CPU, {timing['wall_s']:.2f} s wall")
    return lines


# -- the command -------------------------------------------------------------------------
def _run_network(args, name, lo, hi, t_cpu, t_wall) -> int:
    """``apsam margin --network``: the devices' scans on the network, one network parameter
    varied (:func:`apsam.network.margin.network_margin`)."""
    from apsam.formats.native import read_response
    from apsam.network import load_network
    from apsam.network.files import in_network_frame
    from apsam.network.margin import DEFAULT_POINTS, network_margin

    from .network import _device_files

    if args.network is None:
        raise InputError("--device belongs to --network (one unit's scan per [[port]])")
    for flag in ("data", "r", "l", "c", "grid", "scenario", "plot"):
        if getattr(args, flag, None) is not None:
            raise InputError(f"--network takes no {'DATA' if flag == 'data' else '--' + flag}"
                             " (the grid is the network, the devices its --device scans)")
    net = load_network(args.network)
    files = _device_files(args.device, [q.name for q in net.ports])
    devices, notes = {}, []
    for port, file in files.items():
        dev, note = in_network_frame(read_response(file), port)
        devices[port] = dev
        if note:
            notes.append(note)
    points = DEFAULT_POINTS if args.points is None else args.points
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = network_margin(devices, net, name, lo, hi, points=points, noise_rel=args.noise,
                             use_uncertainty=args.noise_model == "per-point")
    if notes:
        import dataclasses

        res = dataclasses.replace(res, warnings=tuple(notes) + tuple(res.warnings))
    timing = {"cpu_s": time.process_time() - t_cpu, "wall_s": time.perf_counter() - t_wall}
    data_text = ", ".join(f"{k}={v}" for k, v in files.items())
    grid_text = f"network {net.name!r} ({args.network})"
    if args.json:
        out = res.to_json()
        out.update({"data": data_text, "grid": grid_text, "network_file": str(args.network),
                    "counter": "assess", "timing": timing})
        print(json.dumps(jsonable(out), allow_nan=False))
    else:
        print("\n".join(summary_lines(res, data=data_text, grid=grid_text, timing=timing)))
    return 0


def run(args) -> int:
    """Run ``apsam margin``; exit status 0 with or without a boundary."""
    import dataclasses

    from apsam.margin.compute import DEFAULT_MAX_POINTS, DEFAULT_POINTS, margin

    t_cpu, t_wall = time.process_time(), time.perf_counter()
    name, lo, hi = parse_vary(args.vary)
    _check_numbers(args)
    if args.network is not None or args.device:
        return _run_network(args, name, lo, hi, t_cpu, t_wall)
    if args.plot is not None:
        from apsam.plots.margin import figure_paths

        out = Path(args.plot)
        if out.exists() and not out.is_dir():
            raise InputError(f"--plot {out}: exists and is not a directory")
        existing = [q for q in figure_paths(out) if q.exists()]
        if existing and not args.force:
            raise InputError(f"{existing[0]}: file exists (refusing to overwrite it; use "
                             "--force)")
    base, extra = _build(args, name)
    device, data_text, notes = _device(args, args.scenario)
    note_first_compile("margin", "fit", ["fit"])
    f1 = device.f1_hz
    helper = extra if hasattr(extra, "field") else None
    scenario = None if helper is not None else extra
    family = _family(args, name, base, scenario, f1)
    grid_text = (f"series R-L(-C) around {base.describe()}" if isinstance(base, SeriesRLC)
                 else f"scenario {args.scenario} grid, {name} varied")
    points = DEFAULT_POINTS if args.points is None else args.points
    max_points = max(DEFAULT_MAX_POINTS, points) if args.max_points is None else args.max_points
    if max_points < points:
        raise InputError(f"--max-points ({max_points}) must be >= --points ({points})")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            res = margin(device, family, lo, hi, form=args.form, noise_rel=args.noise,
                         use_uncertainty=args.noise_model == "per-point",
                         counter="assess" if args.full_assess else "winding", points=points,
                         max_points=max_points)
        except InputError as exc:
            raise InputError(f"{args.data or args.scenario}: {exc}") from None
        wb_notes: list[str] = []
        if helper is not None:
            res = dataclasses.replace(res, white_box=_white_box(helper, lo, hi, f1, wb_notes))
        elif args.scenario is not None:
            wb_notes.append(f"the white-box comparison needs a scenario parameter "
                            f"(--vary grid.FIELD); {name} is the lumped grid seen from the "
                            "terminal")
    notes.extend(f"{w.category.__name__}: {w.message}" for w in caught
                 if not issubclass(w.category, RuntimeWarning))
    notes.extend(wb_notes)
    if notes:
        res = dataclasses.replace(res, warnings=tuple(res.warnings) + tuple(notes))
    written = []
    if args.plot is not None:
        from apsam.plots.margin import save_margin_figures

        written = save_margin_figures(res, args.plot, overwrite=args.force)
    timing = {"cpu_s": time.process_time() - t_cpu, "wall_s": time.perf_counter() - t_wall}
    if args.json:
        out = res.to_json()
        out.update({"data": data_text, "grid": grid_text,
                    "counter": "assess" if args.full_assess else "winding",
                    "timing": timing, "figures": [str(w) for w in written]})
        if res.white_box is not None:
            out["white_box"]["difference"] = _differences(res)
        print(json.dumps(jsonable(out), allow_nan=False))
    else:
        lines = summary_lines(res, data=data_text, grid=grid_text, timing=timing)
        if written:
            lines.append(f"figures: {len(written)} files in {args.plot}")
        print("\n".join(lines))
    return 0
