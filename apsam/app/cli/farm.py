"""``apsam linearize --scenario NETWORK``: a network scenario (several devices on buses and
branches, :mod:`emt.farm`) solved and linearised, with a per-device participation table."""

from __future__ import annotations

import json
import math
import sys
import types

from emt.errors import InputError


def is_network(args) -> bool:
    """True when ``--scenario`` names a network scenario (not a single device's).

    Raises
    ------
    InputError
        When ``--device`` (a network's device) is given with a single device's scenario.
    """
    from emt.farm.description import is_network_file

    network = is_network_file(str(args.scenario))
    for flag in ("device", "network_at"):
        if not network and getattr(args, flag, None):
            raise InputError(f"--{flag.replace('_', '-')} applies to a network scenario; "
                             f"{args.scenario} is a single device's")
    return network


def _stationary(mode: dict, f1_hz: float) -> dict:
    from apsam.app.models import stationary_pole

    ev = complex(mode["real"], 2 * math.pi * mode["freq_dq_hz"])
    return stationary_pole(types.SimpleNamespace(eigenvalue=ev,
                                                 damping_ratio=mode["damping_ratio"]), f1_hz)


def run_linearize_network(args) -> int:
    """Print the report of :func:`emt.farm.report.network_report` (text or ``--json``)."""
    from emt.farm.report import network_report

    if getattr(args, "sets", None):
        raise InputError("--set does not apply to a network scenario: put overrides in its "
                         "[[device]] set tables")
    if getattr(args, "admittance", False):
        raise InputError("--admittance does not apply to a network scenario yet")
    report = network_report(str(args.scenario))
    crit = report["critical_mode"]
    report["critical_pole"] = _stationary(crit, report["f1_hz"])
    bad = [f"{d['name']}: {c['name']} {c['value']:.3g} {c['unit']}"
           for d in report["devices"] for c in d["ratings"] if not c["ok"]]
    if getattr(args, "strict", False) and bad:
        raise InputError("--strict: " + "; ".join(bad))
    if args.json:
        print(json.dumps(report))
        return 0
    cp = report["critical_pole"]
    print(f"network {report['network']}: {report['description']}")
    print(f"states {report['n_states']}, stable: {report['stable']}, fastest mode "
          f"{report['fastest_mode_rad_s']:.4g} rad/s")
    print(f"critical oscillatory mode (dq): {crit['real']:.4f} +- j"
          f"{2 * math.pi * crit['freq_dq_hz']:.3f} rad/s ({crit['freq_dq_hz']:.3f} Hz dq; "
          f"stationary {cp['freq_hz']:.3f} Hz and {cp['freq_mirror_hz']:.3f} Hz), "
          f"damping ratio {crit['damping_ratio']:.5f}")
    print("participation in the critical mode, per device:")
    for name, pf in crit["by_device"].items():
        print(f"  {name:16s} {pf:8.4f}")
    print("per state group: " + ", ".join(f"{k} {v:.3f}" for k, v in crit["by_group"].items()))
    print("buses: " + ", ".join(f"{k} {v['v_pu']:.4f} pu {v['angle_deg']:.2f} deg"
                                for k, v in report["buses"].items()))
    print("modes (dq frame):")
    for md in report["modes"]:
        top = ", ".join(f"{k} {v:.2f}" for k, v in list(md["by_device"].items())[:3])
        print(f"  {md['real']:10.4f} +- j{2 * math.pi * md['freq_dq_hz']:10.3f}  "
              f"zeta {md['damping_ratio']:8.5f}  [{top}]")
    print("devices:")
    for d in report["devices"]:
        print(f"  {d['name']} at {d['bus']} x{d['count']}: P_s {d['p_stator_w'] / 1e6:.3f} MW, "
              f"ratings {'ok' if d['ratings_ok'] else 'EXCEEDED'}")
    print("assumptions:")
    print("\n".join(f"  {k}: {v}" for k, v in report["notes"].items()))
    print("warnings:" + ("" if bad else " none"))
    for w in bad:
        print(f"  - {w}")
    sys.stdout.flush()
    return 0


def run_simulate_network(args) -> int:
    """``apsam simulate --scenario NETWORK`` (:func:`apsam.app.simulate.network.run`)."""
    from apsam.app.simulate.network import run

    return run(args)


# -- one device of a network at its terminal -----------------------------------------------


def add_device_option(parser, what: str,
                      default: str = "none; required with a network scenario") -> None:
    """Add ``--device NAME`` (the device entry of a network scenario ``what`` applies to;
    ``default`` says what happens without it)."""
    parser.add_argument("--device", default=None, metavar="NAME",
                        help=f"with a network scenario: the [[device]] whose {what} "
                        f"(default: {default})")


def _network_device(args):
    """``(pack, operating point, DeviceAtTerminal)`` of ``--device`` in the network
    ``--scenario``; InputError (one line, listing the devices) without a valid ``--device``."""
    from emt.farm.description import load_network
    from emt.farm.equilibrium import operating_point
    from emt.farm.packing import pack_network
    from emt.farm.terminal import device_at_terminal, device_index

    net = load_network(str(args.scenario))
    names = ", ".join(d.name for d in net.devices)
    if not getattr(args, "device", None):
        raise InputError(f"--scenario {args.scenario} is a network scenario: name one of its "
                         f"devices with --device NAME (devices: {names})")
    fp = pack_network(net)
    k = device_index(fp, args.device)
    op = operating_point(fp)
    return fp, op, device_at_terminal(fp, op, k)


def run_sweep_network(args, run_single, plan_from=None) -> int:
    """``apsam sweep --scenario NETWORK --device NAME``: the sweep of that device alone at
    its network operating point's terminal voltage (:mod:`emt.farm.terminal`): the single-
    device sweep of its own scenario with the overrides that put it there (written to the
    output's ``scenario``/``overrides``, so the same command on that scenario gives the same
    numbers), plus ``network_*`` metadata (the frame rotation to the network's dq frame).
    ``run_single`` is ``apsam sweep``'s own runner, ``plan_from(args, f1_hz)`` its frequency
    plan (passed in: the two modules import nothing of each other's). With ``--network-at``:
    :func:`run_network_ports`."""
    import argparse

    from apsam.formats.native import read_response, write_response

    if getattr(args, "network_at", None):
        return run_network_ports(args, plan_from)
    if args.overrides:
        raise InputError("--set does not apply to a network scenario: put overrides in its "
                         "[[device]] set tables")
    if args.adaptive:
        # the adaptive sweep refines where the assessment on the scenario's own grid needs
        # it; a device alone has the unit transformer to a stiff bus there, not the network
        raise InputError("--adaptive does not apply to a network scenario yet (its "
                         "assessment would use the device's own grid, not the network)")
    fp, _, dev = _network_device(args)
    single = argparse.Namespace(**vars(args))
    single.scenario, single.overrides, single.device = dev.source, list(dev.overrides), None
    rc = run_single(single)
    resp = read_response(args.out)
    # the reader's own provenance key is not part of what the sweep wrote
    meta = {k: v for k, v in resp.meta.items() if k != "source_file"}
    write_response(resp.replace(meta={**meta, **dev.meta(fp.network.name)}), args.out,
                   overwrite=True)
    return rc


# -- the network seen from device terminals ------------------------------------------------


def add_network_at_option(parser) -> None:
    """Add ``--network-at DEV|BUS,...`` (``apsam sweep``: the network's multi-port
    impedance at those device terminals instead of a device's sweep) and ``--exact``."""
    parser.add_argument("--network-at", default=None, metavar="DEV|BUS,...",
                        help="with a network scenario: write the network's MSD impedance "
                        "seen from these device terminals (a bus: every device at it), the "
                        "devices taken out and everything else running; measured by a "
                        "virtual multi-port sweep (default: none)")


#: ``cond(Y_net)`` above which a frequency is left out (0 and 2 f1 Hz, DC in the MSD, where
#: ports joined by inductors without resistance make ``Y_net`` unbounded or a series
#: capacitor makes it singular): 1e12 leaves ~1e-4 of the 1e-16 rounding.
SINGULAR_COND = 1e12


def run_network_ports(args, plan_from) -> int:
    """``apsam sweep --scenario NETWORK --network-at DEV|BUS,... [--exact] --out FILE``: the
    MSD impedance ``Z_net`` of the network seen from those device terminals
    (:mod:`emt.farm.network_port`) at the plan's frequencies: measured by the virtual
    multi-port sweep (:mod:`sweep.multiport`: tones on one port at a time, every port
    current recorded, ``2p`` injections per frequency), or with ``--exact`` from the
    linearisation. One port: the native 2x2 CSV/NPZ (``kind = impedance``, what ``apsam
    assess --grid`` reads); more: the multi-port CSV of :mod:`emt.farm.multiport_io`. Network
    dq frame; the meta holds each port's frame rotation to its device scan's frame
    (``apsam sweep --device``).

    Frequencies where the linearised ``Y_net`` is singular or unbounded
    (:data:`SINGULAR_COND`) are left out and listed: there a tone drives an unbounded
    current (a ramp that would leak into every bin of its run), so a measurement is left
    out there too, before its runs are designed.
    """
    from pathlib import Path

    import numpy as np

    from emt.farm.network_port import network_ports, port_indices
    from emt.farm.report import solve_network

    exact = bool(getattr(args, "exact", False))
    what = "an exact response" if exact else "a measured network response"
    for flag, given in (("--device", args.device), ("--set", args.overrides),
                        ("--adaptive", args.adaptive), ("--resume", args.resume),
                        ("--noise", args.noise),
                        ("--executor", getattr(args, "executor", "local") != "local")):
        if given:
            raise InputError(f"{flag} does not apply with --network-at ({what})")
    out = Path(args.out)
    if out.exists() and not args.force:
        raise InputError(f"{out}: file exists (use --force to overwrite)")
    fp, op, _ = solve_network(str(args.scenario))
    ks = port_indices(fp, [n.strip() for n in args.network_at.split(",") if n.strip()])
    if len(ks) > 1 and out.suffix.lower() != ".csv":
        raise InputError(f"--out {out}: a multi-port response ({len(ks)} ports) is written "
                         "as .csv only")
    net = network_ports(fp, op, ks)
    plan = plan_from(args, fp.network.f_hz)
    f_all = np.asarray(plan.freq_hz, dtype=float)
    sing = np.linalg.cond(net.admittance(f_all)) > SINGULAR_COND
    if np.all(sing):
        raise InputError("the network's admittance at the ports is singular at every "
                         "frequency of the plan")
    if np.any(sing):
        print(f"note: left out {', '.join(f'{x:g}' for x in f_all[sing])} Hz, where the "
              "network's admittance at the ports is singular or unbounded", file=sys.stderr)
    if exact:
        f = f_all[~sing]
        y = net.admittance(f)
        meta = {"source": "exact linearisation of the network without the port devices"}
    else:
        f, y, meta = _measured_ports(args, fp, op, ks, plan, sing)
    _write_network_ports(args, out, fp, op, ks, net, f, y, f_all[sing], meta)
    summary = {"file": str(out), "ports": list(net.ports), "n_freq": int(f.size),
               "n_states": int(net.a.shape[0]), "measured": not exact}
    if not exact:
        summary["runs"] = meta["runs"]
    if args.json:
        print(json.dumps(summary))
    elif not args.quiet:
        how = (f"exact from {net.a.shape[0]} states" if exact else
               f"measured, {meta['runs']['n_runs']} runs")
        print(f"network {fp.network.name}: impedance seen from {', '.join(net.ports)} "
              f"({2 * len(ks)}x{2 * len(ks)} MSD, {f.size} frequencies, {how}); wrote {out}")
    return 0


def _measured_ports(args, fp, op, ks, plan, sing):
    """``(freq_hz, Y_net, meta)`` of the virtual multi-port sweep over the plan's
    frequencies not in ``sing`` (:mod:`sweep.multiport`)."""
    from emt.farm.network_port import reduced_network
    from sweep.multiport import measure_network
    from sweep.plan import make_plan

    kept = make_plan([fk for fk, bad in zip(plan.freqs, sing, strict=True) if not bad],
                     plan.f1_hz, plan.name)
    # the plan lets the rig take a step that resolves the network's resonances in it
    res = measure_network(reduced_network(fp, op, ks, freq_hz=kept.freq_hz), kept,
                          amplitude=args.amplitude,
                          settle_s=args.settle, mirror=not args.no_mirror,
                          multitone=not args.no_multitone,
                          adaptive_step=not args.no_adaptive_step, quiet=args.quiet)
    for w in res.meta["ill_conditioned"][:1]:
        print(f"apsam sweep: warning: {len(res.meta['ill_conditioned'])} frequencies have "
              f"an ill-conditioned voltage matrix, first at {w['freq_hz']} Hz",
              file=sys.stderr)
    return res.freq_hz, res.matrix, res.meta


def _write_network_ports(args, out, fp, op, ks, net, f, y, left_out, meta) -> None:
    """Write ``Z_net = Y_net^-1`` at ``f`` (one port: native file; more: multi-port CSV)."""
    import numpy as np

    from apsam.formats.native import write_response
    from apsam.response import FrequencyResponse
    from emt.farm.multiport_io import write_multiport_csv
    from emt.farm.terminal import device_at_terminal

    z = np.linalg.inv(y)
    meta = {**meta, "network": fp.network.name, "ports": list(net.ports),
            "left_out_hz": [float(x) for x in left_out],
            "port_buses": list(net.buses), "port_counts": list(net.counts),
            "port_frame_rotation_deg": [
                float(np.degrees(device_at_terminal(fp, op, k).rotation_rad)) for k in ks]}
    if len(ks) == 1:
        write_response(FrequencyResponse(f, z, f1_hz=fp.network.f_hz, kind="impedance",
                                         meta=meta), out, overwrite=True)
    else:
        write_multiport_csv(out, f, z, kind="impedance", f1_hz=fp.network.f_hz,
                            ports=net.ports, meta=meta, overwrite=True)


#: Default excitation of a network's validation: the single device's (a 2 % dip of the
#: infinite bus's voltage from 0.2 to 0.22 s, :data:`apsam.app.validation.ringdown.DEFAULT_DIP`).
#: Recording every 0.5 ms (25 steps of 20 us): 1000 Hz, far above the fitter's 60 Hz band.
VALIDATE_DT_S, VALIDATE_DECIMATE = 20e-6, 25


def _critical_device(e, mode: int) -> str:
    """The device entry taking the largest part in eigenvalue ``mode`` (the first of ties)."""
    by = {k: v for k, v in e.by("owner", mode).items() if k != "network"}
    # identical units share a participation to rounding (1e-13): ties go to the first
    return max(by, key=lambda k: (round(by[k], 9), -list(by).index(k)))


def network_validation(scenario: str, device: str | None = None, dip=None,
                       t_end: float | None = None) -> dict:
    """Ringdown of one device's current after an infinite-bus voltage dip, fitted
    (:func:`apsam.app.validation.ringdown.fit_ringdown`, matrix pencil on its d and q current in the
    network's frame) and set against the critical oscillatory eigenvalue of the whole, both
    as stationary-frame poles on the fit's branch. JSON-ready.

    Parameters
    ----------
    scenario : str
        Network scenario (built-in name or file).
    device : str, optional
        Device entry whose current is fitted (default: the one taking the largest part in
        the critical mode).
    dip : emt.events.VoltageDip, optional
        Default :data:`apsam.app.validation.ringdown.DEFAULT_DIP`.
    t_end : float, optional
        End of the run, s (default 2.5 s after the dip, at least 3 s).
    """
    import numpy as np

    from apsam.app.validation import ringdown as rd
    from apsam.app.validation.results import dq_to_branch_pole
    from emt.farm.report import solve_network
    from emt.farm.simulation import fastest_mode, simulate_dip
    from emt.farm.terminal import device_index

    depth, t0, t1 = rd.DEFAULT_DIP if dip is None else (dip.depth, dip.t_start, dip.t_end)
    t_end = max(3.0, t1 + 2.5) if t_end is None else float(t_end)
    if not (math.isfinite(t_end) and t_end > t1):
        raise InputError(f"--t-end {t_end:g} s must be after the dip's end {t1:g} s")
    sample = VALIDATE_DT_S * VALIDATE_DECIMATE
    if abs((t1 - t0) / sample - round((t1 - t0) / sample)) > 1e-6:
        raise InputError(f"--dip {depth:g}@{t0:g}:{t1:g}: on a network scenario its duration "
                         f"must be a multiple of {sample * 1e3:g} ms (the record's sample time)")
    fp, op, e = solve_network(scenario)
    crit = e.critical_oscillatory()
    name = device or _critical_device(e, crit)
    k = device_index(fp, name)
    if fastest_mode(e.a) * VALIDATE_DT_S > 2.5:
        raise InputError(f"network {fp.network.name!r}: its fastest mode needs a step below "
                         f"{VALIDATE_DT_S:g} s (RK4's stability)")
    run = simulate_dip(fp, op, depth, t0, t1, t_end, dt=VALIDATE_DT_S,
                       decimate=VALIDATE_DECIMATE)
    u = fp.units[k]
    sig = np.column_stack((run.i_g[:, k].real, run.i_g[:, k].imag))
    amp = rd.oscillation_amplitude(run.t, sig, rd.AMPLITUDE_WIDTH_S) / u.i_base_a
    if np.max(amp[run.t >= t1 + rd.SETTLE_S], initial=0.0) < rd.EXCITED_PU:
        raise InputError(f"the dip {depth:g}@{t0:g}:{t1:g} leaves {name}'s current below "
                         f"{rd.EXCITED_PU:g} pu: nothing to fit (use a deeper dip)")
    window = rd.choose_window(run.t, amp, t1 + rd.SETTLE_S, floor=rd.FLOOR_PU,
                              limit=rd.LIMIT_PU)
    fit = rd.fit_ringdown(run.t, sig, window, fp.network.f_hz,
                          (f"{name}.i_g_d", f"{name}.i_g_q"))
    lam = complex(e.eigenvalues[crit])
    eig = dq_to_branch_pole(lam, fp.network.f_hz, fit.pole.branch)
    return {"network": fp.network.name, "device": name, "f1_hz": fp.network.f_hz,
            "excitation": {"kind": "infinite-bus voltage dip",
                           "label": f"infinite bus x {1 - depth:g} from {t0:g} to {t1:g} s",
                           "t_quiet_s": t1},
            "t_end_s": t_end, "diverged": run.diverged,
            "eigen": {"real": eig.real, "imag": eig.imag, "freq_hz": eig.freq_hz,
                      "branch": eig.branch, "eigenvalue_dq": [lam.real, lam.imag]},
            "participation": dict(sorted(e.by("owner", crit).items(), key=lambda kv: -kv[1])),
            "ringdown": fit.to_json(),
            "differences": {"d_sigma": fit.pole.real - eig.real,
                            "d_freq_hz": fit.pole.freq_hz - eig.freq_hz},
            "peak_current_pu": float(np.max(amp))}


def run_validate_network(args) -> int:
    """``apsam validate --scenario NETWORK [--device NAME] [--dip D@T0:T1] [--t-end S]``:
    print :func:`network_validation` (text or ``--json``)."""
    from apsam.app.cli.common import parse_dip

    for flag, given in (("--set", args.sets), ("--event", args.events),
                        ("--disturb", args.disturb), ("--with-sweep", args.with_sweep),
                        ("--plot", args.plot)):
        if given:
            raise InputError(f"{flag} does not apply to a network scenario yet")
    dip = None if args.dip is None else parse_dip(args.dip)
    res = network_validation(str(args.scenario), args.device, dip, args.t_end)
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    r, ev, d = res["ringdown"], res["eigen"], res["differences"]
    print(f"network {res['network']}: ringdown of {res['device']}'s current")
    print(f"excitation: {res['excitation']['label']}")
    print("critical mode, stationary frame sigma + j omega (1/s, rad/s):")
    print(f"  eigenvalue (linearised whole): {ev['real']:+.4f} + j{ev['imag']:.3f} "
          f"({ev['freq_hz']:.4f} Hz, branch {ev['branch']})")
    print(f"  ringdown fit:                  {r['real']:+.4f} + j{r['imag']:.3f} "
          f"({r['freq_hz']:.4f} Hz), residual {r['fit_residual']:.2e}, window "
          f"{r['window_s'][0]:.3f}-{r['window_s'][1]:.3f} s")
    print(f"  ringdown - eigenvalue: d_sigma = {d['d_sigma']:+.5f} 1/s, "
          f"d_f = {d['d_freq_hz']:+.5f} Hz")
    top = list(res["participation"].items())[:4]
    print("participation in the mode: " + ", ".join(f"{k} {v:.3f}" for k, v in top))
    return 0
