"""The virtual multi-port sweep: the network seen from device terminals, measured.

What a measurement campaign at ``p`` device terminals gives (``apsam sweep --scenario
NETWORK --network-at``): the reduced network of :func:`emt.farm.network_port.reduced_network`
(the port devices out, each port a fixed-voltage bus behind the device's own series branch;
every other device and the network's states running in :mod:`emt.farm.kernel`), perturbed
by small tones added to one port bus's voltage at a time, every port current recorded.

Contract: the same runs as a device's sweep (:func:`sweep.injection.design_sweep`: frequency
plan, mirror, collision-free multitone groups, adaptive step), each run made once per port
(``2p`` independent injections per frequency: run "a" at ``fp``, run "b" at ``2 f1 - fp``, at
port ``j``); spectra at the exact bins (:func:`sweep.extraction.spectra_at`) of the
stationary-frame port voltages and of the currents flowing from the ports *into the network*;
``Y_net(fp) = [I_1a I_1b ... I_pb] [U_1a ... U_pb]^-1`` with each column the ``2p`` MSD vector
``[V1(fp), conj(V1(2f1-fp)), ...]``: the sign, frame and ordering of
:meth:`emt.farm.network_port.NetworkPorts.admittance` (``docs/models/networks.md``). Reads
nothing of the linearisation but the reduced network's step bound (``dt_max_s``, as a device's
``rig_info``).
"""

from __future__ import annotations

import dataclasses
import time
import warnings

import numpy as np

from .errors import InputError
from .extraction import spectra_at
from .injection import design_sweep, tone_phasors
from .plan import FrequencyPlan
from .specs import InjectionDesign, RunSpec, SweepDesign

__all__ = ["MultiportResult", "assemble_multiport", "measure_network", "mirror_multiport",
           "port_spectra"]


@dataclasses.dataclass(frozen=True)
class MultiportResult:
    """A measured multi-port MSD admittance.

    Attributes
    ----------
    freq_hz : ndarray (n,)
        Perturbation frequencies, Hz.
    matrix : ndarray (n, 2p, 2p), complex
        ``Y_net`` in the MSD, S (current from the ports into the network).
    f1_hz : float
    ports : tuple of str
    meta : dict
        Settings, runs, CPU time, ill-conditioned frequencies.
    """

    freq_hz: np.ndarray
    matrix: np.ndarray
    f1_hz: float
    ports: tuple[str, ...]
    meta: dict


def _tone_table(spec: RunSpec, bus: int, v_base_v: float) -> np.ndarray:
    """Rows ``[bus, f_hz, re, im]`` of a run's tones on ``bus`` (:mod:`emt.farm.kernel`)."""
    ph = tone_phasors(spec, v_base_v)
    return np.array([[bus, float(f), z.real, z.imag] for f, z in zip(spec.tones_hz, ph,
                                                                      strict=True)])


def port_spectra(red, spec: RunSpec, port: int) -> tuple[np.ndarray, np.ndarray]:
    """One run of the reduced network ``red`` with ``spec``'s tones at port ``port``.

    Returns
    -------
    v, i : ndarray (p, n_bins), complex
        Spectra at ``spec.bins_hz`` of every port's stationary-frame voltage (V) and of its
        current into the network (A), two-sided, referred to t = 0.

    Raises
    ------
    RuntimeError
        If the run diverges.
    """
    from emt.farm import kernel as kn
    from emt.farm.simulation import simulate

    fp, op = red.pack, red.op
    tones = _tone_table(spec, red.port_bus[port], red.v_base_v[port])
    w1 = 2.0 * np.pi * red.f1_hz
    n_settle = round(spec.settle_s / spec.dt_s)
    x = op.x0
    if n_settle:
        # the settling part: only its last state is kept (decimate = every step of it)
        first = simulate(fp, op, n_settle * spec.dt_s, dt=spec.dt_s, decimate=n_settle,
                         tones=tones)
        if first.diverged:
            raise RuntimeError(f"run diverged at t = {first.t_stop:.6g} s (state "
                               f"{first.diverged_state})")
        x = first.x[-1]
    run = simulate(fp, op, float(spec.window_s), dt=spec.dt_s, decimate=spec.decimate,
                   x_start=x, tones=tones, t0=spec.settle_s)
    if run.diverged or not np.isfinite(run.x).all():
        raise RuntimeError(f"run diverged at t = {run.t_stop:.6g} s (state "
                           f"{run.diverged_state})")
    t = run.t
    rot = np.exp(1j * w1 * t)
    v_s, i_s = [], []
    for j, bus in enumerate(red.port_bus):
        # the port bus's voltage as the kernel applies it: fixed dq value plus the tones
        vdq = np.full(t.size, complex(fp.bus_f[bus, kn.BUS_VD], fp.bus_f[bus, kn.BUS_VQ]))
        if j == port:
            for _, f, re, im in tones:
                vdq = vdq + (re + 1j * im) * np.exp(1j * (2.0 * np.pi * f - w1) * t)
        o = red.port_current[j]
        # the branch current flows into the devices: into the network is its negative
        idq = -(run.x[:, o] + 1j * run.x[:, o + 1])
        v_s.append(spectra_at(t, vdq * rot, spec.bins_hz, spec.settle_s, spec.window_s,
                              spec.sample_s))
        i_s.append(spectra_at(t, idq * rot, spec.bins_hz, spec.settle_s, spec.window_s,
                              spec.sample_s))
    return np.array(v_s), np.array(i_s)


def _msd_column(spectra: np.ndarray, a: int, b: int) -> np.ndarray:
    """The ``2p`` MSD vector ``[X1(fp), conj(X1(2f1-fp)), ...]`` from (p, n_bins) spectra
    at bin positions ``a`` (fp) and ``b`` (2 f1 - fp)."""
    out = np.empty(2 * spectra.shape[0], dtype=complex)
    out[0::2] = spectra[:, a]
    out[1::2] = np.conj(spectra[:, b])
    return out


def mirror_multiport(y: np.ndarray) -> np.ndarray:
    """``Y(2 f1 - fp)`` from ``Y(fp)`` (``(..., 2p, 2p)``): ``P conj(Y) P`` with ``P`` the
    swap of every port's two components (the measured waveforms are real)."""
    n = y.shape[-1]
    perm = np.arange(n).reshape(-1, 2)[:, ::-1].ravel()
    return np.conj(y[..., perm, :][..., :, perm])


def assemble_multiport(sd: SweepDesign, spectra: dict, n_ports: int) -> tuple[
        np.ndarray, list[dict]]:
    """``Y_net`` (n, 2p, 2p) at every plan frequency from ``spectra[(run, port)] = (V, I)``
    (module docstring); the list of frequencies whose voltage matrix is ill-conditioned."""
    f1k = sd.plan.grid[2]
    n2 = 2 * n_ports
    mat = np.empty((len(sd.plan), n2, n2), dtype=complex)
    ill = []
    for k, (rep, ra, rb, mirrored) in enumerate(sd.sources):
        u = np.empty((n2, n2), dtype=complex)
        i = np.empty((n2, n2), dtype=complex)
        for j in range(n_ports):
            for c, r in enumerate((ra, rb)):
                where = {bk: m for m, bk in enumerate(sd.runs[r].bin_k)}
                a, b = where[rep], where[2 * f1k - rep]
                v, cur = spectra[(r, j)]
                u[:, 2 * j + c] = _msd_column(v, a, b)
                i[:, 2 * j + c] = _msd_column(cur, a, b)
        y = i @ np.linalg.inv(u)
        mat[k] = mirror_multiport(y) if mirrored else y
        cond = float(np.linalg.cond(u))
        if cond > sd.design.cond_warn:
            ill.append({"freq_hz": str(sd.plan.freqs[k]), "cond": cond})
    if ill:
        warnings.warn(f"{len(ill)} frequencies have an ill-conditioned voltage matrix "
                      f"(cond > {sd.design.cond_warn:g}), first at {ill[0]['freq_hz']} Hz",
                      stacklevel=2)
    return mat, ill


def measure_network(red, plan: FrequencyPlan, *, amplitude: float = 0.01,
                    settle_s: float | None = None, mirror: bool = True,
                    multitone: bool = True, adaptive_step: bool = True, max_tones: int = 96,
                    points_per_cycle: float = 40.0, quiet: bool = True) -> MultiportResult:
    """Measure ``Y_net`` of the reduced network ``red`` over ``plan`` (module docstring).

    Parameters
    ----------
    red : emt.farm.network_port.ReducedNetwork
        The network without the port devices (:func:`emt.farm.network_port.reduced_network`).
    plan : FrequencyPlan
        For the network's f1.
    amplitude : float
        Tone amplitude, pu of each port device's rated voltage (default 0.01).
    settle_s : float, optional
        Settling time before the FFT window, s (default ``red.settle_s``).
    mirror, multitone, adaptive_step, max_tones, points_per_cycle
        As :func:`sweep.core.run_sweep`.
    quiet : bool
        No progress bar.

    Returns
    -------
    MultiportResult
        In this process, run after run (``2p`` runs per group of tones).
    """
    if plan.f1_hz != _fraction(red.f1_hz):
        raise InputError(f"plan is for f1 = {plan.f1_hz} Hz but the network runs at "
                         f"{red.f1_hz:g} Hz")
    design = InjectionDesign(amplitude_pu=float(amplitude),
                             settle_s=float(red.settle_s if settle_s is None else settle_s),
                             mirror=mirror, multitone=multitone, adaptive_step=adaptive_step,
                             max_tones=max_tones, points_per_cycle=points_per_cycle)
    sd = design_sweep(plan, design, dt_s=red.dt_s, dt_max_s=red.dt_max_s)
    p = len(red.ports)
    cpu = time.process_time()
    spectra = {}
    with _progress(len(sd.runs) * p, quiet) as bar:
        for spec in sd.runs:
            for j in range(p):
                spectra[(spec.index, j)] = port_spectra(red, spec, j)
                bar.update(1)
    mat, ill = assemble_multiport(sd, spectra, p)
    runs = sd.to_meta()
    runs["n_runs"] = len(sd.runs) * p
    runs["simulated_s"] *= p
    meta = {"source": "virtual multi-port sweep of the network without the port devices",
            "amplitude_pu": design.amplitude_pu, "settle_s": design.settle_s,
            "plan": plan.to_meta(),
            "tricks": {"mirror": mirror, "multitone": multitone,
                       "adaptive_step": adaptive_step, "max_tones": max_tones,
                       "points_per_cycle": points_per_cycle},
            "runs": runs, "injections_per_frequency": 2 * p,
            "cpu_s": time.process_time() - cpu, "ill_conditioned": ill}
    return MultiportResult(plan.freq_hz, mat, float(red.f1_hz), tuple(red.ports), meta)


def _fraction(x: float):
    from fractions import Fraction

    return Fraction(repr(float(x)))


def _progress(total: int, quiet: bool):
    from .core import _NoBar

    if quiet:
        return _NoBar()
    import sys

    from tqdm import tqdm

    return tqdm(total=total, desc="network sweep", unit="run", file=sys.stderr)
