"""A network scenario's stability from per-device scans and its network, against the
eigenvalues of the whole (issue 29: ``wind-farm``, detailed vs aggregated).

:func:`assessment_network` writes the simulator's packed network (:mod:`emt.farm`) as the
assessment's :class:`apsam.network.AssessmentNetwork`, every device entry a port;
:func:`farm_assessment` sweeps every entry alone at its terminal (the rig, as a campaign
would: ``apsam sweep --scenario NETWORK --device NAME``), rotates each scan to the network's
frame, assesses the n-port D (:func:`apsam.network.assess_network`) and sets its critical
pole beside the critical sub-synchronous eigenvalue of the whole (:mod:`emt.farm.linear`).

Contract: the assessment never reads the linearisation; the eigenvalues are only the
reference it is compared with (``|d_sigma|``, ``|d_omega|``, stationary frame, on the
member of the MSD pair nearest the estimate).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from apsam.errors import InputError
from apsam.network import AssessmentNetwork, assess_network, network_from_mapping
from apsam.response import FrequencyResponse

TWO_PI = 2.0 * math.pi
#: The issue's acceptance: the critical pole within these of the whole's eigenvalue.
SIGMA_TOL = 0.01     # 1/s
OMEGA_TOL = 0.2      # rad/s


def farm_plan(f1_hz: float = 50.0):
    """The farm's sweep plan: 1 Hz over [-1000, 1000] Hz and 1/20 Hz within 3 Hz of 0, f1
    and 2 f1 (f1 left out). Why: the detailed farm's slow modes (ten turbines' -2.08 1/s
    real dq modes at f1, their -9.2 1/s pairs at 49.70 / 50.30 Hz, -4.3 to -10 1/s pairs at
    0.4-1 Hz and 99-99.6 Hz) are narrower than 1 Hz sampling: on a 1 Hz plan the assessment
    of the exact admittances leaves them unresolved (measured), on this plan it resolves.
    """
    from sweep.plan import make_plan, parse_freqs

    freqs = set(parse_freqs("-1000:1000:1"))
    for centre in (0.0, f1_hz, 2.0 * f1_hz):
        freqs |= set(parse_freqs(f"{centre - 3:g}:{centre + 3:g}:1/20"))
    return make_plan(sorted(freqs), f1_hz, "farm: 1 Hz, 1/20 Hz near 0, f1, 2 f1")


def assessment_network(fp) -> AssessmentNetwork:
    """The packed simulator network ``fp`` (:func:`emt.farm.packing.pack_network`) as an
    assessment network with every device entry a port.

    Buses and branches are the scenario's; each entry gets a port bus ``t:NAME`` at its
    machine's rated voltage behind its own series branch (transformer and grid of its
    scenario, :func:`emt.devices.dfig.packing.network_rlc`, referred to the machine side):
    ``count`` units in parallel behind ``R / count``, ``L / count``, ``C count``, as the
    kernel's ``count`` scales one unit's current (``emt/farm/kernel.py``).

    Parameters
    ----------
    fp : emt.farm.packing.FarmPack
        (No operating point: the network is linear and passive, its Z_net does not depend
        on it.)

    Returns
    -------
    AssessmentNetwork
        Ports in the network's device order, named as the entries.
    """
    from emt.devices.dfig.packing import network_rlc

    net = fp.network
    data = {"network": {"name": net.name, "f_hz": net.f_hz},
            "bus": [{"name": b.name, "v_kv": b.v_kv, "infinite": b.infinite,
                     **({} if b.infinite else {"c_shunt_f": b.c_shunt_f,
                                               "g_shunt_s": b.g_shunt_s})}
                    for b in net.buses],
            "branch": [{"from": br.src, "to": br.dst, "r_ohm": br.r_ohm, "l_h": br.l_h,
                        "tap": br.tap,
                        **({"c_series_f": br.c_series_f} if br.c_series_f > 0 else {})}
                       for br in net.branches],
            "port": []}
    names = {b.name for b in net.buses}
    for u in fp.units:
        bus = f"t:{u.name}"
        if bus in names:
            raise InputError(f"network {net.name!r}: a bus is named {bus!r}, the port bus "
                             f"of device {u.name!r}")
        r, ell, c = network_rlc(u.scenario.params)
        data["bus"].append({"name": bus, "v_kv": u.scenario.params.machine.v_rated_v / 1e3})
        data["branch"].append({"from": net.buses[u.bus].name, "to": bus,
                               "r_ohm": r / u.count, "l_h": ell / u.count,
                               **({"c_series_f": c * u.count} if c > 0 else {})})
        data["port"].append({"name": u.name, "bus": bus, "count": u.count})
    return network_from_mapping(data, net.name)


def exact_device_scans(fp, op, freq_hz) -> list[FrequencyResponse]:
    """Every entry's exact one-unit admittance at its terminal, network frame
    (:func:`emt.farm.linear.terminal_state_space`): the reference scans (tests, benchmark)."""
    from apsam.synthetic.devices import admittance_response
    from emt.farm.linear import terminal_state_space

    f = np.asarray(freq_hz, dtype=float)
    return [admittance_response(terminal_state_space(fp, op, k), f, fp.network.f_hz,
                                device_name=u.name, source="emt.farm.linear (exact)")
            for k, u in enumerate(fp.units)]


def measured_device_scans(fp, op, plan="seed", *, workers: int = 1,
                          amplitude="auto") -> list[FrequencyResponse]:
    """Every entry swept alone at its terminal by the rig (:func:`sweep.run_sweep` on the
    scenario of :func:`emt.farm.terminal.device_at_terminal`, its default checks behind the
    per-point bars), rotated to the network's frame
    (:func:`emt.farm.terminal.msd_to_network_frame`; the rotation is a phase: the per-entry
    relative uncertainty is kept).

    ``amplitude``: ``"auto"`` (default) lets the linearity check choose each run's amplitude
    (:mod:`sweep.amplitude`). Why: at the fixed 0.01 pu the turbines' response at 34/66 Hz
    is third-order nonlinear to 3.7e-3 of ||Y|| (2.3e-4 at a quarter of the amplitude), and
    the fits then found near-axis resonances that are not the device's (47.3-52.7 Hz,
    -0.004 to -0.03 1/s; its terminal model's poles are all left of -1 1/s): the farm was
    unresolved. A number: that fixed amplitude, pu."""
    from emt.farm.terminal import device_at_terminal, msd_to_network_frame
    from sweep import run_sweep, scenario_rig

    out = []
    for k in range(len(fp.units)):
        dev = device_at_terminal(fp, op, k)
        with warnings.catch_warnings():
            # runs left above the linearity target are listed in the scan's meta and
            # carried by its bars (the assessment reads them)
            warnings.simplefilter("ignore")
            r = run_sweep(scenario_rig(dev.scenario), plan, workers=workers, quiet=True,
                          amplitude=amplitude)
        if r.meta.get("failed"):
            raise InputError(f"device {dev.name!r}: {len(r.meta['failed'])} runs of its "
                             "terminal sweep failed")
        resp = FrequencyResponse.of(r)
        out.append(resp.replace(matrix=msd_to_network_frame(resp.matrix, dev.rotation_rad),
                                meta={**resp.meta, **dev.meta(fp.network.name)}))
    return out


def critical_eigenvalue(e) -> complex:
    """The whole's critical sub-synchronous mode: the rightmost oscillatory eigenvalue
    (:meth:`emt.farm.linear.FarmEigen.critical_oscillatory`), dq frame, 1/s and rad/s."""
    return complex(e.eigenvalues[e.critical_oscillatory()])


def rightmost_eigenvalue(e) -> complex:
    """The whole's rightmost eigenvalue, dq frame (what the assessment's critical pole, the
    rightmost zero of D, estimates)."""
    return complex(e.eigenvalues[int(np.argmax(e.eigenvalues.real))])


def _members(lam_dq: complex, f1_hz: float) -> tuple[complex, complex]:
    """A dq eigenvalue's MSD pair in the stationary frame: ``lam + j w1`` and the mirror
    ``conj(lam) + j w1``."""
    w1 = TWO_PI * f1_hz
    return complex(lam_dq.real, lam_dq.imag + w1), complex(lam_dq.real, w1 - lam_dq.imag)


def pole_difference(pole: complex, lam_dq: complex, f1_hz: float) -> tuple[float, float]:
    """``(|d_sigma|, |d_omega|)`` between a stationary-frame pole and a dq eigenvalue, on
    the member of the eigenvalue's MSD pair nearer the pole (the report takes the member
    above f1; either may be the mode's)."""
    z = min(_members(lam_dq, f1_hz), key=lambda m: abs(m - pole))
    return abs(pole.real - z.real), abs(pole.imag - z.imag)


def subsynchronous_zero(assessment, lam_dq: complex, f1_hz: float):
    """The assessment's estimate of the whole's sub-synchronous mode ``lam_dq``: its
    model's in-band zero nearest either member of that eigenvalue's MSD pair. A choice
    made for the comparison only (the verdict and critical pole never read the
    eigenvalue): on measured scans the model also holds spurious lightly damped zeros near
    f1 (measured on wind-farm's sweeps, -0.004 1/s at 52.29 Hz, the sweep's 0.9 % errors
    there), which a rule without the reference would take. The member above f1 (the
    report's) when there is one. None without zeros."""
    w1 = TWO_PI * f1_hz
    zeros = [z for z in (assessment.zeros or ()) if z.in_band]
    cand = [z for z in zeros if z.zero.imag >= w1] or zeros
    pair = _members(lam_dq, f1_hz)
    return min(cand, key=lambda z: min(abs(z.zero - m) for m in pair), default=None)


def _pole_json(z) -> dict:
    return {"real": z.zero.real, "imag": z.zero.imag, "freq_hz": z.freq_hz,
            "sigma_unc": z.uncertainty[0], "omega_unc": z.uncertainty[1]}


def _against(z, lam: complex, f1_hz: float) -> dict:
    """One estimated mode against one eigenvalue (JSON-ready)."""
    out = {"pole": None if z is None else _pole_json(z), "eigenvalue_dq": [lam.real, lam.imag],
           "d_sigma": None, "d_omega": None, "within_tolerance": False}
    if z is not None:
        ds, dw = pole_difference(z.zero, lam, f1_hz)
        out.update(d_sigma=ds, d_omega=dw,
                   within_tolerance=bool(ds <= SIGMA_TOL and dw <= OMEGA_TOL))
    return out


def compare(assessment, network: AssessmentNetwork, e, cpu_s: float | None = None) -> dict:
    """The assessment of ``network`` beside the whole's eigenvalues ``e``
    (:class:`emt.farm.linear.FarmEigen`), JSON-ready (the keys of :func:`farm_assessment`);
    the sub-synchronous mode's shares from the devices' models (:mod:`apsam.network.share`)."""
    from apsam.network.share import device_shares

    f1_hz = network.f1_hz
    cp = assessment.critical_pole
    crit = _against(cp, rightmost_eigenvalue(e), f1_hz)
    lam_sub = critical_eigenvalue(e)
    sub_zero = subsynchronous_zero(assessment, lam_sub, f1_hz)
    sub = _against(sub_zero, lam_sub, f1_hz)
    if sub_zero is not None and assessment.fits:
        vals = device_shares(network, [m.model for m in assessment.fits], network.counts,
                             sub_zero.zero)
        sub["shares"] = {p.name: float(v) for p, v in zip(network.ports, vals, strict=True)}
    out = {"verdict": ("unresolved" if not assessment.resolved
                       else "stable" if assessment.stable else "unstable"),
           "rhp_zeros": assessment.rhp_zeros, "resolved": bool(assessment.resolved),
           "eigen_rhp": int(np.sum(e.eigenvalues.real > 0)),
           "critical_pole": crit["pole"], "eigenvalue_dq": crit["eigenvalue_dq"],
           "d_sigma": crit["d_sigma"], "d_omega": crit["d_omega"],
           "within_tolerance": crit["within_tolerance"], "subsynchronous": sub,
           "shares": dict(assessment.shares), "warnings": list(assessment.notes)}
    if cpu_s is not None:
        out["cpu_s"] = cpu_s
    return out


def farm_assessment(scenario, *, plan=None, workers: int = 1, exact: bool = False,
                    noise_rel: float | None = None) -> dict:
    """A network scenario assessed from its devices' terminal sweeps and its network, beside
    the whole's eigenvalues.

    Parameters
    ----------
    scenario : str or emt.farm.description.Network
        Built-in network name, network TOML file, or a loaded network.
    plan : FrequencyPlan, "seed", str or sequence, optional
        Every device's sweep plan (:func:`sweep.run_sweep`); default :func:`farm_plan`.
    workers : int
        Sweep processes per device.
    exact : bool
        Use the exact linearised admittances instead of sweeps (a reference; no rig).
    noise_rel : float, optional
        Declared relative noise of every scan. None: the sweeps' own per-point bars
        (``assess_network(use_uncertainty=True)``; measured: with one level estimated per
        scan, 1.2e-7 to 2.6e-7, no device fit reaches it against the rig's smooth errors of
        1e-5 to 1e-4 and the farm stays unresolved; with the bars every fit does and it is
        decided); for exact scans, estimated.

    Returns
    -------
    dict
        ``network``, ``devices``, ``source``, ``verdict`` ("stable", "unstable",
        "unresolved"), ``rhp_zeros``, ``resolved``, ``critical_pole`` (stationary frame:
        ``real`` 1/s, ``imag`` rad/s, ``freq_hz``, ``sigma_unc``, ``omega_unc``),
        ``eigenvalue_dq`` (the whole's critical sub-synchronous mode), ``eigen_rhp``,
        ``d_sigma`` (1/s), ``d_omega`` (rad/s), ``within_tolerance`` (0.01 1/s, 0.2 rad/s),
        ``shares`` (device -> share of the critical mode), ``warnings``, ``cpu_s`` (process
        CPU of the sweeps plus the assessment; the eigenvalues not counted: not part of
        the method), ``cpu_eigen_s``.
    """
    from emt.farm.description import Network, load_network
    from emt.farm.equilibrium import operating_point
    from emt.farm.linear import eigen
    from emt.farm.packing import pack_network
    from sweep.core import resolve_plan

    net = scenario if isinstance(scenario, Network) else load_network(str(scenario))
    fp = pack_network(net)
    op = operating_point(fp)
    plan = farm_plan(net.f_hz) if plan is None else plan
    t0 = time.process_time()
    if exact:
        f = resolve_plan(plan, net.f_hz).freq_hz
        scans = exact_device_scans(fp, op, np.asarray(f, dtype=float))
    else:
        scans = measured_device_scans(fp, op, plan, workers=workers)
    anet = assessment_network(fp)
    a = assess_network(scans, anet, noise_rel=noise_rel, use_uncertainty=not exact)
    cpu = time.process_time() - t0
    t1 = time.process_time()
    e = eigen(fp, op.x0, op.pdev)
    out = {"network": net.name, "devices": [f"{u.name} x{u.count}" for u in fp.units],
           "source": "exact linearisation" if exact else "terminal sweeps (rig)",
           **compare(a, anet, e, cpu)}
    out["cpu_eigen_s"] = time.process_time() - t1
    return out


def _mode_text(pole, lam, ds, dw) -> str:
    est = ("-" if pole is None else f"{pole['real']:+.4f}+-{pole['sigma_unc']:.0e} "
           f"{pole['freq_hz']:8.4f} Hz")
    diff = "" if ds is None else f" |dsig| {ds:.1e} |domg| {dw:.1e}"
    return f"{est:<31} eig {lam[0]:+.4f}{lam[1]:+9.3f}j{diff}"


def table(results) -> str:
    """The results of :func:`farm_assessment` as text: one line per network and mode
    (estimate sigma +- u, stationary Hz; the dq eigenvalue; the differences)."""
    lines = [f"{'network':<22} {'verdict':<10} {'n':>2} {'mode':<8} {'estimate (1/s, Hz)':<31} "
             "whole (dq 1/s, rad/s)            CPU s"]
    for r in results:
        sub = r["subsynchronous"]
        lines.append(f"{r['network']:<22} {r['verdict']:<10} {r['rhp_zeros']!s:>2} "
                     f"{'critical':<8} "
                     + _mode_text(r["critical_pole"], r["eigenvalue_dq"], r["d_sigma"],
                                  r["d_omega"]) + f"  {r['cpu_s']:6.1f}")
        lines.append(f"{'':<22} {'':<10} {'':>2} {'sub-sync':<8} "
                     + _mode_text(sub["pole"], sub["eigenvalue_dq"], sub["d_sigma"],
                                  sub["d_omega"]))
    return "\n".join(lines)


__all__ = ["OMEGA_TOL", "SIGMA_TOL", "assessment_network", "compare", "critical_eigenvalue",
           "exact_device_scans", "farm_assessment", "farm_plan", "measured_device_scans",
           "pole_difference", "rightmost_eigenvalue", "subsynchronous_zero",
           "table"]
