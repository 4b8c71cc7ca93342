"""``apsam sweep``: the virtual frequency sweep from the command line.

``apsam sweep --scenario NAME|FILE [--set K=V]... [--plan seed | --df HZ [--fmin HZ --fmax
HZ] | --freqs SPEC] [--amplitude PU] [--workers N] [--executor local|dask] [--scheduler
ADDRESS] [--resume] [--noise REL --seed N] [--quiet] --out FILE``

``apsam sweep --adaptive [--tol-sigma 1/s] [--tol-omega rad/s] [--max-points N]`` measures
a coarse uniform plan (``--df``, default 8 Hz, over ``--fmin``/``--fmax``) and refines it
where the APSAM assessment on the scenario's grid needs it (:mod:`apsam.app.adaptive`); the
output holds every measured point and ``meta["adaptive"]`` the refinement history. Exit
status 1 also when it stopped before converging (max points or finest step reached).

Extra options (not part of the contract): ``--settle S``, ``--force`` (overwrite
``--out``), ``--no-mirror``, ``--no-multitone``, ``--no-adaptive-step``, ``--json``.

Finished runs go to ``OUT.partial.jsonl`` as they complete; the partial file is removed
once ``OUT`` is written with every frequency, and kept when some failed (so ``--resume``
retries them). Exit status: 0 done, 1 some frequencies failed (listed on stderr and in the
output's metadata), 2 bad input, 130 interrupted (the partial file stays valid).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from apsam.app.cli.common import (
    add_executor,
    add_scenario,
    add_workers,
    check_executor,
    note_first_compile,
)
from apsam.app.cli.farm import (
    add_device_option,
    add_network_at_option,
    is_network,
    run_sweep_network,
)
from apsam.app.models import run_sweep
from apsam.errors import InputError
from apsam.formats.native import write_response
from sweep.checkpoint import partial_path
from sweep.plan import explicit_plan, seed_plan, to_fraction, uniform_plan


def register(subparsers) -> None:
    """Add the ``sweep`` subcommand."""
    p = subparsers.add_parser(
        "sweep", help="measure the device admittance Y(jw) by a virtual frequency sweep",
        description="Virtual frequency sweep of the scenario's device (a DFIG, a two-level "
        "VSC, ...) without its grid, against an ideal source at its grid-connected "
        "operating point: two injections per frequency, Y = [I1 I2][U1 U2]^-1 (seed eq. "
        "TF_obtain), written as CSV/NPZ.")
    add_scenario(p, set_dest="overrides",
                 set_help="override a scenario parameter, group.field=value (repeatable)")
    plan = p.add_mutually_exclusive_group()
    plan.add_argument("--plan", choices=("seed",), help="the seed's plan over (-1000, 1000) "
                      "Hz: 1 Hz in (0, 100), 5 Hz to +-200, 10 Hz beyond (default)")
    plan.add_argument("--df", metavar="HZ", help="uniform plan with this spacing, Hz "
                      "(default: the seed plan; with --adaptive 8)")
    plan.add_argument("--freqs", metavar="SPEC", help="explicit frequencies: '5,55.5,-300' "
                      "or 'start:stop:step' (default: the seed plan)")
    p.add_argument("--fmin", metavar="HZ", default=None, help="uniform plan start "
                   "(default -1000)")
    p.add_argument("--fmax", metavar="HZ", default=None, help="uniform plan end "
                   "(default 1000)")
    p.add_argument("--adaptive", action="store_true",
                   help="coarse plan, then refine where the APSAM verdict or the critical "
                   "pole needs it (the grid is the scenario's)")
    p.add_argument("--tol-sigma", type=float, default=None, metavar="1/s",
                   help="--adaptive: stop when sigma moves less than this between rounds "
                   "(default 0.01)")
    p.add_argument("--tol-omega", type=float, default=None, metavar="rad/s",
                   help="--adaptive: stop when omega moves less than this between rounds "
                   "(default 0.2)")
    p.add_argument("--max-points", type=int, default=None, metavar="N",
                   help="--adaptive: most frequency points (default: no limit)")
    p.add_argument("--amplitude", type=_amplitude, default=0.01, metavar="PU|auto",
                   help="tone amplitude, pu of rated voltage, or 'auto': per run the largest "
                   "that stays linear within --linear-target (default 0.01)")
    p.add_argument("--linear-target", type=float, default=1e-3, metavar="REL",
                   help="--amplitude auto: nonlinearity allowed per point, relative "
                   "(default 1e-3)")
    p.add_argument("--checks", default="default", metavar="SET",
                   help="per-point error bars from the rig's own checks: default (all four, "
                   "repeats within +60 %% of the simulated seconds), cheap (no run added), "
                   "full, none, or a comma list of conditioning,windows,amplitude,step")
    p.add_argument("--settle", type=_settle, default=None, metavar="S|auto",
                   help="settling time before the FFT window, s (default: the device's), or "
                   "'auto': runs whose transient left (the windows check) exceeds "
                   "--settle-target are measured again with the settling time its measured "
                   "decay needs")
    p.add_argument("--settle-target", type=float, default=1e-4, metavar="REL",
                   help="--settle auto: transient left per point, relative (default 1e-4)")
    add_workers(p, workers_help="local processes (default: all cores)")
    add_executor(p)
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted sweep from OUT.partial.jsonl")
    p.add_argument("--force", action="store_true", help="overwrite an existing --out")
    p.add_argument("--noise", type=float, default=0.0, metavar="REL",
                   help="relative measurement noise added to the spectra (default 0)")
    p.add_argument("--seed", type=int, default=None, metavar="N",
                   help="seed of the noise (no default: needed with --noise)")
    p.add_argument("--no-mirror", action="store_true", help="measure fp and 2f1-fp apart")
    p.add_argument("--no-multitone", action="store_true", help="one fp per run")
    p.add_argument("--no-adaptive-step", action="store_true",
                   help="the device's default step and the plan's window in every run")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print a JSON summary")
    p.add_argument("--strict", action="store_true", help="the operating point's ratings "
                   "and validity warnings (the device's ratings) are errors (exit 2)")
    p.add_argument("--out", required=True, metavar="FILE", help="output .csv or .npz")
    add_device_option(p, "terminal is swept (alone at its network operating point)")
    add_network_at_option(p)
    p.add_argument("--exact", action="store_true",
                   help="with --network-at: the network's exact impedance from its "
                   "linearisation instead of the virtual multi-port sweep")
    p.set_defaults(func=run)


def _plan_from(args, f1_hz: float):
    f1 = to_fraction(repr(float(f1_hz)))
    if (args.fmin is not None or args.fmax is not None) and args.df is None:
        raise InputError("--fmin/--fmax need --df")
    if args.df is not None:
        return uniform_plan(args.df, args.fmin if args.fmin is not None else "-1000",
                            args.fmax if args.fmax is not None else "1000", f1)
    if args.freqs is not None:
        return explicit_plan(args.freqs, f1)
    return seed_plan(f1)


def run(args) -> int:
    if getattr(args, "exact", False) and not getattr(args, "network_at", None):
        raise InputError("--exact applies with --network-at (the network seen from device "
                         "terminals)")
    if is_network(args):
        return run_sweep_network(args, run, _plan_from)
    out = Path(args.out)
    part = partial_path(out)
    _check_out(args, out, part)
    check_executor(args)
    _check_adaptive_options(args)

    from emt.devices.dfig.ratings import scenario_warnings
    from sweep.rig import as_rig

    rig = as_rig(args.scenario, tuple(args.overrides))
    # ratings and validity of the operating point (the device ratings): stderr and meta["warnings"]
    # (EMT devices only: the toy has no ratings; the rig's scenario and operating point are
    # reused, not loaded and solved a second time)
    rating_warnings = (scenario_warnings(rig.device, strict=args.strict, op=rig.op)
                       if rig.meta.get("device") == "emt" else [])
    for w in rating_warnings:
        print(f"apsam sweep: warning: {w}", file=sys.stderr)
    note_first_compile("sweep", getattr(rig.device, "kind", None), ["device"])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        resp = _measure(args, rig, part)
    for w in caught:
        print(f"apsam sweep: warning: {w.message}", file=sys.stderr)
    meta = dict(resp.meta)
    meta["scenario"] = str(args.scenario)
    meta["overrides"] = list(args.overrides)
    meta["warnings"] = rating_warnings + list(meta.get("warnings", []))
    resp = resp.replace(meta=meta)
    write_response(resp, out, overwrite=True)
    failed = meta.get("failed", [])
    for f in failed:
        print(f"apsam sweep: failed at {f['freq_hz']} Hz: {'; '.join(f['errors'])}",
              file=sys.stderr)
    if not failed:
        part.unlink(missing_ok=True)
        if args.adaptive:
            for r in range(len(meta["adaptive"]["history"])):
                _round_checkpoint(part, r).unlink(missing_ok=True)
    if args.json:
        print(json.dumps({"out": str(out), "n": len(resp), "failed": failed,
                          "runs": meta["runs"], "warnings": meta["warnings"],
                          "uncertainty": meta.get("uncertainty"),
                          "background": meta.get("background")}, default=str))
    elif not args.quiet:
        print(f"apsam sweep: {len(resp)} frequencies -> {out} "
              f"({meta['runs']['n_runs']} runs)", file=sys.stderr)
    if args.adaptive and not meta["adaptive"]["converged"]:
        return 1
    return 1 if failed else 0


def _check_out(args, out: Path, part: Path) -> None:
    """InputError for a bad ``--out``, noise setting, or ``--resume``/``--force`` against
    the output and its checkpoint ``part``."""
    if out.suffix.lower() not in (".csv", ".npz"):
        raise InputError(f"--out {out}: use a .csv or .npz file")
    if not out.parent.exists():
        raise InputError(f"--out {out}: directory {out.parent} does not exist")
    if args.noise and args.seed is None:
        raise InputError("--noise needs --seed N (the noise is seeded)")
    if args.noise < 0:
        raise InputError(f"--noise must be >= 0, got {args.noise}")
    # an adaptive sweep keeps one checkpoint per round (OUT.r0.partial.jsonl, ...)
    has_part = part.exists() or (args.adaptive and _round_checkpoint(part, 0).exists())
    if args.resume and out.exists() and not has_part and not args.force:
        raise InputError(f"--resume: {out} is complete (no checkpoint {part} left); use "
                         "--force to sweep again")
    if out.exists() and not (args.force or (args.resume and has_part)):
        raise InputError(f"--out {out}: file exists (use --resume to continue its sweep or "
                         "--force to overwrite it)")
    if args.resume and not has_part and not args.force:
        raise InputError(f"--resume: no checkpoint {part} to resume")


def _check_adaptive_options(args) -> None:
    """``--tol-sigma``/``--tol-omega``/``--max-points`` need ``--adaptive``, which in turn
    excludes ``--plan`` and ``--freqs``."""
    adaptive_only = {"--tol-sigma": args.tol_sigma, "--tol-omega": args.tol_omega,
                     "--max-points": args.max_points}
    if not args.adaptive:
        for name, value in adaptive_only.items():
            if value is not None:
                raise InputError(f"{name} needs --adaptive")
    elif args.plan is not None or args.freqs is not None:
        raise InputError("--adaptive starts from a uniform plan: use --df/--fmin/--fmax, "
                         "not --plan or --freqs")


def _number_or_auto(unit: str):
    """An argparse type: a number (in ``unit``) or the word ``auto`` (``--amplitude``,
    ``--settle``)."""
    def parse(text: str):
        if text == "auto":
            return text
        try:
            return float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is neither a number ({unit}) nor "
                                             "'auto'") from None
    return parse


_amplitude = _number_or_auto("pu")
_settle = _number_or_auto("s")


def _checks(text: str):
    """``--checks``: a preset name or a comma list of check names (checked by the sweep)."""
    return text if "," not in text else tuple(c.strip() for c in text.split(",") if c.strip())


def _measure(args, rig, part: Path):
    """The sweep of ``rig`` as the options ask: adaptive, or on the plan of ``--plan``,
    ``--df`` or ``--freqs``, checkpointed next to ``--out``."""
    common = dict(amplitude=args.amplitude, settle_s=args.settle, workers=args.workers,
                  executor=args.executor, scheduler=args.scheduler, noise=args.noise,
                  seed=args.seed or 0, mirror=not args.no_mirror,
                  multitone=not args.no_multitone, adaptive_step=not args.no_adaptive_step,
                  resume=args.resume, quiet=args.quiet, checks=_checks(args.checks),
                  linear_target=args.linear_target, settle_target=args.settle_target)
    if not args.adaptive:
        return run_sweep(rig, _plan_from(args, rig.f1_hz), checkpoint=part, **common)
    from ..adaptive import DEFAULT_DF0_HZ, DEFAULT_TOL_OMEGA, DEFAULT_TOL_SIGMA, adaptive_sweep

    return adaptive_sweep(
        rig, tol_sigma=args.tol_sigma if args.tol_sigma is not None else DEFAULT_TOL_SIGMA,
        tol_omega=args.tol_omega if args.tol_omega is not None else DEFAULT_TOL_OMEGA,
        max_points=args.max_points, df0_hz=args.df or DEFAULT_DF0_HZ,
        fmin_hz=args.fmin if args.fmin is not None else "-1000",
        fmax_hz=args.fmax if args.fmax is not None else "1000",
        checkpoint_prefix=part.with_suffix("").with_suffix(""), **common)


def _round_checkpoint(part: Path, rnd: int) -> Path:
    """Checkpoint of round ``rnd`` of an adaptive sweep (see :func:`adaptive_sweep`)."""
    return Path(f"{part.with_suffix('').with_suffix('')}.r{rnd}.partial.jsonl")
