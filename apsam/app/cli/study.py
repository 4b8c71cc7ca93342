"""``apsam study``: stability maps over a grid of operating points.

``apsam study --scenario NAME|FILE [--device NAME] [--set K=V]...
--grid-param K=a:b:step|v1,v2,... [--grid-param ...] [--tol-sigma 1/s] [--tol-omega rad/s]
[--max-points N] [--truth]
[--executor local|dask --scheduler ADDRESS] [--workers N] [--resume | --force] [--quiet]
--out DIR``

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
                   dest="grid_params", required=True,
                   help="grid axis: group.field=a:b:step or group.field=v1,v2,... "
                   "(repeatable; the grid is their cartesian product); on a network "
                   "scenario device.NAME.count, device.NAME.GROUP.FIELD, bus.NAME.FIELD, "
                   "branch.FROM:TO.FIELD")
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
        import emt

        kind = emt.load_scenario(args.scenario, list(args.overrides)).kind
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
