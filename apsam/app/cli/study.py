"""``apsam study``: stability maps over a grid of operating points.

``apsam study --scenario NAME|FILE [--device NAME] [--set K=V]...
--grid-param K=a:b:step|v1,v2,... [--grid-param ...] [--tol-sigma 1/s] [--tol-omega rad/s]
[--max-points N] [--truth]
[--executor local|dask --scheduler ADDRESS] [--workers N] [--resume | --force] [--quiet]
--out DIR``

``apsam study --scenario NETWORK [--aggregated NETWORK] [--workers N] [--force] [--json]
--out DIR`` (a network scenario, no ``--grid-param``, no ``--device``): the farm study, the
network assessed from every device's own terminal sweep and the network (the rig's
amplitude design and per-point bars, :func:`apsam.app.farm_assessment.farm_assessment`),
beside the whole's eigenvalues; with ``--aggregated`` the same for the farm as fewer,
scaled units, detailed vs aggregated. Writes ``DIR/farm.json`` and ``DIR/farm.txt`` (the
table, also printed).

For each point of the cartesian product of the ``--grid-param`` axes: an adaptive sweep
(``apsam sweep --adaptive``), an APSAM assessment on the scenario's grid and, with
``--truth``, the linearised closed-loop eigenvalue. On a network scenario (``--device
NAME``): that device's terminal sweep (``apsam sweep --device``) assessed on the network
seen from its terminal, against the whole's eigenvalues (:mod:`apsam.app.network_study`,
its key syntax). Writes ``DIR/study.csv``,
``DIR/study.json`` and the maps ``DIR/map_sigma.png``, ``DIR/map_frequency.png``.

Exit status: 0 every point done, 1 some points failed (listed on stderr and in the
results), 2 bad input, 130 interrupted (``DIR/study.partial.jsonl`` stays valid for
``--resume``).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from apsam.app.cli.common import (
    add_executor,
    add_scenario,
    add_workers,
    check_executor,
    note_first_compile,
)
from apsam.app.cli.farm import add_device_option, is_network
from apsam.errors import InputError

from ..adaptive import DEFAULT_TOL_OMEGA, DEFAULT_TOL_SIGMA


def register(subparsers) -> None:
    """Add the ``study`` subcommand."""
    p = subparsers.add_parser(
        "study", help="adaptive sweeps + APSAM over a grid of operating points",
        description="Parameter study: for each point of the grid of --grid-param values, an "
        "adaptive virtual frequency sweep and an APSAM assessment (and with --truth the "
        "linearised eigenvalue); CSV, JSON and stability-map figures in --out DIR.")
    add_scenario(p, set_dest="overrides",
                 set_help="base override group.field=value (repeatable; on a network "
                 "scenario the keys of --grid-param)")
    add_device_option(p, "terminal sweep each point makes, assessed on the network seen "
                      "from that terminal")
    p.add_argument("--grid-param", action="append", default=[], metavar="K=SPEC",
                   dest="grid_params",
                   help="grid axis: group.field=a:b:step or group.field=v1,v2,... "
                   "(repeatable; the grid is their cartesian product); on a network "
                   "scenario device.NAME.count, device.NAME.GROUP.FIELD, bus.NAME.FIELD, "
                   "branch.FROM:TO.FIELD (without it, on a network scenario: the farm "
                   "study)")
    p.add_argument("--aggregated", default=None, metavar="NETWORK",
                   help="farm study: also the same farm as fewer, scaled units (a network "
                   "scenario, e.g. wind-farm-aggregated), detailed vs aggregated (default: "
                   "none)")
    p.add_argument("--tol-sigma", type=float, default=DEFAULT_TOL_SIGMA, metavar="1/s",
                   help=f"adaptive sweep tolerance on sigma (default {DEFAULT_TOL_SIGMA})")
    p.add_argument("--tol-omega", type=float, default=DEFAULT_TOL_OMEGA, metavar="rad/s",
                   help=f"adaptive sweep tolerance on omega (default {DEFAULT_TOL_OMEGA})")
    p.add_argument("--max-points", type=int, default=None, metavar="N",
                   help="most frequency points per sweep (default: no limit)")
    p.add_argument("--truth", action="store_true",
                   help="compare with the linearised closed-loop eigenvalues")
    add_executor(p)
    add_workers(p, workers_help="local processes, one point each (default: all cores)")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted study from DIR/study.partial.jsonl")
    p.add_argument("--force", action="store_true",
                   help="replace a finished or interrupted study in --out (its study.csv, "
                   "study.json, checkpoint and maps)")
    p.add_argument("--no-plots", action="store_true", help="no figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..study import CSV_NAME, parse_grid_param, run_study, summary

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: not a directory")
    if not args.grid_params:
        if is_network(args) and not args.device:
            return run_farm(args, out)
        raise InputError("--grid-param is required (without it: the farm study, on a "
                         "network scenario without --device)")
    if args.aggregated:
        raise InputError("--aggregated belongs to the farm study (a network scenario "
                         "without --grid-param and --device)")
    check_executor(args)
    if not (args.tol_sigma > 0 and args.tol_omega > 0):
        raise InputError("--tol-sigma and --tol-omega must be > 0")
    if args.force and args.resume:
        raise InputError("--force starts the study again; --resume continues it: give one")
    if (out / CSV_NAME).exists() and not (args.resume or args.force):
        raise InputError(f"--out {out}: holds a finished study ({CSV_NAME}); choose another "
                         "directory or use --force to replace it")
    if args.force:
        _remove_study(out)
    axes = [parse_grid_param(g) for g in args.grid_params]
    sweep_settings = None
    if is_network(args):
        from ..network_study import check_study

        kind = check_study(str(args.scenario), args.device, args.overrides, axes)
        # only a network study's settings name a device (a device's study's stay as they were)
        sweep_settings = {"device": args.device}
    else:
        kind = _check_device_study(str(args.scenario), args.overrides, axes)
    note_first_compile("study", kind, ["device"])
    records = run_study(args.scenario, axes, out, overrides=tuple(args.overrides),
                        tol_sigma=args.tol_sigma, tol_omega=args.tol_omega,
                        max_points=args.max_points, truth=args.truth,
                        executor=args.executor, scheduler=args.scheduler,
                        workers=args.workers, resume=args.resume, quiet=args.quiet,
                        sweep_settings=sweep_settings)
    if not args.no_plots:
        write_figures(out, axes, records)
    s = summary(records)
    for r in records:
        if r["status"] != "ok":
            print(f"apsam study: point {r['index']} {r['params']} failed: {r.get('error')}",
                  file=sys.stderr)
    if args.json:
        print(json.dumps({"out": str(out), **s}))
    elif not args.quiet:
        msg = f"apsam study: {s['ok']}/{s['points']} points -> {out}"
        if "agreement_rate" in s:
            msg += (f"; against the eigenvalues: {s['agree']} agree, {s['disagree']} "
                    f"disagree, {s['unresolved_with_truth']} unresolved "
                    f"(of {s['resolved_with_truth'] + s['unresolved_with_truth']})")
        print(msg, file=sys.stderr)
    return 1 if s["failed"] else 0


def _check_device_study(scenario: str, overrides, axes) -> str:
    """Refuse, before any point runs (one line, :class:`InputError`), a base override or a
    grid value the scenario does not take (a name it has not, a value out of its range):
    otherwise every point would fail alike, each after its own start-up. Returns the
    scenario's kind."""
    import emt

    kind = emt.load_scenario(scenario, list(overrides)).kind
    for key, values in axes:
        for v in values:
            try:
                emt.load_scenario(scenario, [*overrides, f"{key}={v}"])
            except emt.InputError as exc:
                raise InputError(f"--grid-param {key}={v}: {exc}") from None
    return kind


#: The farm study's files in ``--out``.
FARM_FILES = ("farm.json", "farm.txt")


def run_farm(args, out: Path) -> int:
    """The farm study (module docstring): every network of ``--scenario`` and
    ``--aggregated`` assessed from its devices' terminal sweeps, against its eigenvalues."""
    from emt.farm.description import is_network_file

    from ..farm_assessment import farm_assessment, table

    for flag in ("overrides", "truth", "resume", "max_points"):
        if getattr(args, flag, None):
            raise InputError(f"--{flag.replace('_', '-')}: not an option of the farm study "
                             "(the eigenvalues are always beside it)")
    if args.executor != "local":
        raise InputError("the farm study runs its sweeps on local processes (--workers)")
    names = [str(args.scenario)]
    if args.aggregated:
        if not is_network_file(str(args.aggregated)):
            raise InputError(f"--aggregated {args.aggregated}: not a network scenario")
        names.append(str(args.aggregated))
    taken = [out / f for f in FARM_FILES if (out / f).exists()]
    if taken and not args.force:
        raise InputError(f"--out {out}: holds a farm study ({taken[0].name}); choose another "
                         "directory or use --force to replace it")
    workers = os.cpu_count() or 1 if args.workers is None else args.workers
    if workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    results = []
    for name in names:
        if not args.quiet:
            print(f"apsam study: {name}: sweeping every device at its terminal, then the "
                  "network assessment", file=sys.stderr, flush=True)
        results.append(farm_assessment(name, workers=workers))
    out.mkdir(parents=True, exist_ok=True)
    text = table(results)
    (out / "farm.json").write_text(json.dumps(results, indent=1, default=float) + "\n")
    (out / "farm.txt").write_text(text + "\n")
    print(json.dumps({"out": str(out), "farms": results}, default=float) if args.json
          else text)
    return 0


def _remove_study(out: Path) -> None:
    """``--force``: remove the study files of ``out`` (results, checkpoint, maps) and
    nothing else, before the new study starts."""
    from ..study import CHECKPOINT_NAME, CSV_NAME, JSON_NAME

    for name in (CSV_NAME, JSON_NAME, CHECKPOINT_NAME, *MAP_NAMES):
        (out / name).unlink(missing_ok=True)


#: The figures a study writes (:func:`write_figures`).
MAP_NAMES = ("map_sigma.png", "map_frequency.png")


def write_figures(out: Path, axes, records) -> list[Path]:
    """The stability maps of a study's records as PNG files in ``out``
    (:mod:`apsam.plots.study`; no global figure state). Returns the paths written."""
    from apsam.plots import study as plots_study

    data = plots_study.map_data(axes, records)
    if data is None:
        return []
    paths = []
    for name, fn in zip(MAP_NAMES, (plots_study.plot_sigma_map,
                                    plots_study.plot_frequency_map), strict=True):
        fn(data).savefig(out / name, dpi=120, bbox_inches="tight")
        paths.append(out / name)
    return paths
