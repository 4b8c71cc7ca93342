"""``apsam assess-network``: the stability of device scans on a network (n ports).

::

    apsam assess-network --network NET.toml --device NAME=FILE [--device NAME=FILE ...]
                         [--network-scan FILE] [--noise REL] [--json]

Every ``[[port]]`` of ``NET.toml`` (:mod:`apsam.network.description`) needs one
``--device NAME=FILE``: one unit's MSD scan (the native CSV/NPZ/MAT,
:func:`apsam.formats.native.read_response`). A scan made at a network terminal (``apsam
sweep --scenario NETWORK --device NAME``) is in its device's own dq frame and names the
rotation to the network's (``network_frame_rotation_deg``): it is rotated into the network's
(the infinite bus's) frame, the frame of ``Z_net``. ``Z_net`` is the TOML's, or with
``--network-scan`` a measured one (:func:`apsam.network.files.read_multiport`; its ports by
name from its ``# ports`` line) for the samples of D, the TOML's network still the model
route's (:class:`apsam.network.files.MeasuredNetwork`). Output: a short report, or with
``--json`` :meth:`apsam.network.NetworkAssessment.to_json` plus ``network_scan``. Exit 0 for
any verdict; bad input one line, exit 2.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from apsam.errors import InputError

__all__ = ["register", "run"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``assess-network`` subcommand to ``subparsers``."""
    p = subparsers.add_parser(
        "assess-network", help="stability of device scans on a network (n ports)",
        description="D = det(I + Z_net blockdiag(count_i Y_i)) from one scan per port of a "
        "network description (TOML), or a measured multi-port network scan: the verdict, "
        "the critical pole and each device's share of it.")
    p.add_argument("--network", required=True, metavar="NET.toml",
                   help="network description: [network], [[bus]], [[branch]], [[port]]")
    p.add_argument("--device", action="append", default=[], metavar="NAME=FILE",
                   help="one unit's MSD scan for port NAME (repeat for every port)")
    p.add_argument("--network-scan", default=None, metavar="FILE",
                   help="measured multi-port Z_net or Y_net (the simulator's multi-port CSV, "
                   "its NPZ, a one-port native file, or Z-tool's AC multi-port .txt) for D's "
                   "samples (default: the TOML's)")
    p.add_argument("--noise", type=float, default=None, metavar="REL",
                   help="declared relative noise of every scan (default: estimated per scan)")
    p.add_argument("--noise-model", choices=("estimated", "per-point"), default="estimated",
                   help="without --noise: each scan's one level estimated from its data "
                   "(default) or its per-point uncertainty columns u11..u22 (an apsam sweep "
                   "writes them), used when every scan has them")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)
    return p


def _device_files(specs: list[str], ports: list[str]) -> dict[str, Path]:
    """``{port: file}`` from ``NAME=FILE`` options, every port once and no other."""
    out: dict[str, Path] = {}
    for spec in specs:
        name, sep, file = spec.partition("=")
        name = name.strip()
        if not sep or not name or not file:
            raise InputError(f"--device {spec!r}: expected NAME=FILE")
        if name not in ports:
            raise InputError(f"--device {name}: no [[port]] of that name (ports: "
                             f"{', '.join(ports)})")
        if name in out:
            raise InputError(f"--device {name}: given twice")
        out[name] = Path(file)
    missing = [p for p in ports if p not in out]
    if missing:
        raise InputError(f"[[port]] {missing[0]!r} has no scan: give --device "
                         f"{missing[0]}=FILE")
    return out


def run(args) -> int:
    """Read, assess, print; returns 0 (errors raise :class:`InputError`)."""
    from apsam.formats.native import read_response
    from apsam.network import assess_network, load_network
    from apsam.network.files import in_network_frame, measured_network, read_multiport

    if args.noise is not None and not (math.isfinite(args.noise) and args.noise >= 0):
        raise InputError(f"--noise must be a number >= 0, got {args.noise!r}")
    net = load_network(args.network)
    ports = [p.name for p in net.ports]
    files = _device_files(args.device, ports)
    devices, notes = {}, []
    for name, file in files.items():
        dev, note = in_network_frame(read_response(file), name)
        devices[name] = dev
        if note:
            notes.append(note)
    scan_json = None
    if args.network_scan:
        net, devices, scan_notes, scan_json = measured_network(
            net, read_multiport(args.network_scan, f1_hz=net.f1_hz), devices)
        notes += scan_notes
    result = assess_network(devices, net, noise_rel=args.noise,
                            use_uncertainty=args.noise_model == "per-point")
    out = result.to_json()
    out["warnings"] = notes + out["warnings"]
    out["devices"] = {k: str(v) for k, v in files.items()}
    out["network_file"] = str(args.network)
    out["network_scan"] = scan_json
    if args.json:
        print(json.dumps(out, allow_nan=False, default=float))
        return 0
    print(_report(out))
    return 0


def _report(out: dict) -> str:
    """The short text report: verdict, count, critical pole, shares, warnings."""
    if not out["resolved"]:
        verdict = "UNRESOLVED"
    else:
        verdict = "STABLE" if out["stable"] else "UNSTABLE"
    count = "unknown" if out["rhp_zeros"] is None else str(out["rhp_zeros"])
    lines = [f"{out['network']}: {verdict} (RHP zeros of D: {count}; winding "
             f"{out['winding_rhp_zeros']}, model {out['model_rhp_zeros']})"]
    if out["network_scan"]:
        lines.append(f"Z_net samples: measured, {out['network_scan']['file']}")
    cp = out["critical_pole"]
    if cp is not None:
        u = cp["uncertainty"]
        lines.append(f"critical pole: {cp['real']:+.4f} ± {u['real']:.2g} 1/s, "
                     f"{cp['imag']:.3f} ± {u['imag']:.2g} rad/s ({cp['freq_hz']:.3f} Hz, "
                     f"{'significant' if cp['significant'] else 'not significant'})")
    if out["shares"]:
        lines.append("share of the critical mode:")
        width = max(len(k) for k in out["shares"])
        counts = {p["name"]: p["count"] for p in out["ports"]}
        for name, share in out["shares"].items():
            lines.append(f"  {name:<{width}}  x{counts[name]:<3d} {share:6.3f}")
    lines += [f"warning: {w}" for w in out["warnings"]]
    return "\n".join(lines)
