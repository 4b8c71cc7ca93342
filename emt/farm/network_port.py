"""The network seen from a set of device terminals: its multi-port admittance and impedance,
exact from the linearisation of the whole (``apsam sweep --scenario NETWORK --network-at``).

:func:`network_ports` takes the chosen device entries (the *ports*) out and linearises
everything else at the operating point of the whole (the network's branches and shunts, the
other devices, and the chosen devices' own series branches, ``grid.*`` of their scenarios).
Port ``i`` is the terminal of entry ``i`` (the voltage a grey-box scan of that device
applies, :mod:`.terminal`). ``Y_net(s)`` maps the port voltages to the currents flowing
from the ports *into the network*, ``Z_net = Y_net^-1``; with
``Y_dev = blockdiag(count_i Y_i)`` (:func:`.linear.terminal_state_space`, one unit) the
eigenvalues of the whole are the zeros of ``det(Y_net + Y_dev)``, i.e. of
``det(I + Z_net Y_dev)``, unless a pole of ``Z_net`` cancels one. ``A`` and ``B`` are exact
(:func:`.kernel.farm_rhs` on :class:`emt.jacobian.Dual` numbers, as :mod:`.linear`).

Frames and arrays: dq of the infinite bus, SI. The MSD of ``m`` ports is the 2x2 MSD per
port (:mod:`apsam.msd`'s convention): vector
``[V1(fp), conj(V1(2f1-fp)), V2(fp), conj(V2(2f1-fp)), ...]``, ``T = blockdiag(A_MSD)``,
``Y_msd(fp) = T Y_dq(j 2 pi (fp - f1)) T^-1`` (:func:`msd_from_dq`); arrays frequency first
``(n, 2m, 2m)``.

:func:`reduced_network` is what :mod:`sweep.multiport` measures (the port devices out, a
fixed-voltage bus per port), with the step that resolves its modes near a plan's tones
(:func:`mode_step`: the linearisation chooses the step, never the measured values).

The definition, the construction of the reduced network and its check:
``docs/models/networks.md``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from emt.errors import InputError

from . import kernel as kn
from .equilibrium import FarmOperatingPoint
from .packing import FarmPack

#: dq -> MSD of one port (the same matrix as ``apsam.msd.A_MSD``: emt cannot import apsam).
A_MSD = np.array([[1.0, 1.0j], [1.0, -1.0j]]) / np.sqrt(2.0)
#: Largest scaled residual of the reduced network at the whole's operating point: the
#: whole's own tolerance (1e-10, :data:`.equilibrium.RESIDUAL_TOL`) with a margin of 100 for
#: the rounding of the rebuilt branch currents.
REDUCED_RESIDUAL_TOL = 1e-8
#: Largest relative error RK4's step may make in any mode's response at a measured tone
#: (:func:`mode_step`): a quarter of the measured network's tolerance (1e-3 of
#: ``||Y_net||``, ``tests/test_farm_network_measured.py``), for the other errors (tones'
#: products, the injection transient, about 1e-5 measured) and the model's own (a few %).
STEP_ERROR_TARGET = 2.5e-4
#: :func:`mode_step` takes no step below the cap over this: a tone on an undamped mode has an
#: unbounded response that no step measures (such frequencies are left out of the plan).
STEP_FLOOR_RATIO = 64.0


@dataclasses.dataclass(frozen=True)
class NetworkPorts:
    """The network seen from ``ports`` (module docstring; ``docs/models/networks.md``).

    Attributes
    ----------
    ports, buses : tuple of str
        Port device entries (network order) and their buses.
    counts : tuple of int
        Units of each entry.
    v_terminal : tuple of complex
        Each port's terminal voltage at the operating point, network dq frame, V peak.
    a, b, c : ndarray
        ``dx = A x + B v``, ``i_net = C x`` (dq, SI; ``v``, ``i_net`` ordered
        ``[d1, q1, d2, q2, ...]``; ``i_net`` the currents into the network).
    states : tuple of str
        Names of the reduced network's states.
    f1_hz : float
        Fundamental, Hz.
    """

    ports: tuple[str, ...]
    buses: tuple[str, ...]
    counts: tuple[int, ...]
    v_terminal: tuple[complex, ...]
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    states: tuple[str, ...]
    f1_hz: float

    def admittance_dq(self, s_dq) -> np.ndarray:
        """``Y_net`` in dq at complex dq-frame ``s`` (rad/s), ``(n, 2m, 2m)``, S."""
        s = np.atleast_1d(np.asarray(s_dq, dtype=complex))
        eye = np.eye(self.a.shape[0])
        return np.array([self.c @ np.linalg.solve(sk * eye - self.a, self.b) for sk in s])

    def admittance_at(self, s) -> np.ndarray:
        """``Y_net`` in the MSD at complex stationary-frame ``s`` (rad/s), ``(n, 2m, 2m)``."""
        s = np.asarray(s, dtype=complex)
        return msd_from_dq(self.admittance_dq(s - 2j * np.pi * self.f1_hz))

    def admittance(self, freq_hz) -> np.ndarray:
        """``Y_net`` in the MSD at ``freq_hz`` (Hz), ``(n, 2m, 2m)``, S."""
        return self.admittance_at(2j * np.pi * np.asarray(freq_hz, dtype=float))

    def impedance(self, freq_hz) -> np.ndarray:
        """``Z_net = Y_net^-1`` in the MSD at ``freq_hz`` (Hz), ``(n, 2m, 2m)``, ohm."""
        return np.linalg.inv(self.admittance(freq_hz))

    def port_labels(self) -> tuple[str, ...]:
        """Names of the ``2m`` MSD components: ``NAME+`` (at fp), ``NAME-`` (at 2f1-fp)."""
        return tuple(f"{p}{s}" for p in self.ports for s in "+-")


def msd_from_dq(y_dq: np.ndarray) -> np.ndarray:
    """Multi-port dq ``(..., 2m, 2m)`` to the MSD: ``T Y T^-1``, ``T = blockdiag(A_MSD)``."""
    m = y_dq.shape[-1] // 2
    t = np.kron(np.eye(m), A_MSD)
    return t @ y_dq @ np.linalg.inv(t)


def port_indices(fp: FarmPack, names) -> list[int]:
    """Device entries named by ``names`` (device names, or bus names: every entry at that
    bus), in the network's order.

    Raises
    ------
    InputError
        One line listing the devices and buses when a name is neither, or nothing is named.
    """
    devs = [u.name for u in fp.units]
    buses = [b.name for b in fp.network.buses]
    chosen = set()
    for name in names:
        if name in devs:
            chosen.add(devs.index(name))
        elif name in buses and any(fp.network.buses[u.bus].name == name for u in fp.units):
            chosen |= {k for k, u in enumerate(fp.units) if fp.network.buses[u.bus].name == name}
        else:
            at = sorted({buses[u.bus] for u in fp.units})
            raise InputError(f"network {fp.network.name!r}: {name!r} is neither a device nor a "
                             f"bus with devices (devices: {', '.join(devs)}; buses: "
                             f"{', '.join(at)})")
    if not chosen:
        raise InputError("--network-at needs at least one device or bus")
    return sorted(chosen)


def _reduced(fp: FarmPack, op: FarmOperatingPoint, ports: list[int]):
    """Packed arrays, state and port-bus rows of the network without the ``ports`` devices
    and with their series branches to fixed-voltage port buses (module docstring)."""
    from emt.devices.dfig import model as m

    from .linear import active_states, dual_eval

    n = m.N_STATES
    n_dev = len(fp.units)
    kept = [k for k in range(n_dev) if k not in ports]
    _, _, aux, _ = dual_eval(fp, op.x0, op.pdev, [])
    shift = -n * len(ports)
    act = set(active_states(fp).tolist())
    x = [op.x0[k * n:(k + 1) * n] for k in kept] + [op.x0[n_dev * n:]]
    n_net = fp.n_states - n_dev * n
    # kept devices' active states renumbered, then every network state
    keep = [j * n + i % n for j, k in enumerate(kept) for i in sorted(act) if i // n == k]
    keep += list(range(n * len(kept), n * len(kept) + n_net))
    names = [fp.names[k * n + i] for k in kept for i in range(n)] + list(fp.names[n_dev * n:])
    br_int, br_f = fp.br_int.copy(), fp.br_f.copy()
    br_int[:, kn.BR_X] += shift
    br_int[br_int[:, kn.BR_CAP] >= 0, kn.BR_CAP] += shift
    bus_int, bus_f = fp.bus_int.copy(), fp.bus_f.copy()
    bus_int[bus_int[:, kn.BUS_X] >= 0, kn.BUS_X] += shift
    scales = [fp.scales[k * n:(k + 1) * n] for k in kept] + [fp.scales[n_dev * n:]]
    off0 = n * len(kept) + n_net
    new_br, new_brf, new_x, new_s, port_bus = [], [], [], [], []
    for k in ports:
        p, u = op.pdev[k], fp.units[k]
        port_bus.append(bus_int.shape[0] + len(port_bus))
        inv_c = p[m.P_INV_CS] / u.count
        o = off0 + len(new_x)
        new_br.append((u.bus, port_bus[-1], o, o + 2 if inv_c > 0 else -1))
        new_brf.append((p[m.P_RG] / u.count, p[m.P_LG] / u.count, u.count / p[m.P_LG],
                        fp.dev_f[k, kn.DEV_REF], inv_c))
        # the branch current flows to the port (into the devices): -count i_g; its capacitor
        # voltage drops along it: -v_c of the device's own branch
        new_x.extend((-u.count * aux[k, m.A_IG_D], -u.count * aux[k, m.A_IG_Q]))
        new_s.extend((u.count * u.i_base_a,) * 2)
        names.extend((f"{u.name}.port_i_d", f"{u.name}.port_i_q"))
        if inv_c > 0:
            xk = op.x0[k * n:(k + 1) * n]
            new_x.extend((-xk[m.X_VC_D], -xk[m.X_VC_Q]))
            new_s.extend((u.scenario.params.machine.v_rated_v,) * 2)
            names.extend((f"{u.name}.port_v_c_d", f"{u.name}.port_v_c_q"))
    keep.extend(range(off0, off0 + len(new_x)))
    off = off0 + len(new_x)
    bus_int = np.vstack((bus_int, np.full((len(ports), 1), -1, dtype=np.int64)))
    vt = [complex(aux[k, m.A_VT_D], aux[k, m.A_VT_Q]) for k in ports]
    bus_f = np.vstack((bus_f, [(0.0, 0.0, v.real, v.imag) for v in vt]))
    sub = dataclasses.replace(
        fp, units=tuple(fp.units[k] for k in kept), pdev=op.pdev[kept].copy(),
        dev_int=fp.dev_int[kept].copy(), dev_f=fp.dev_f[kept].copy(),
        br_int=np.vstack((br_int, np.array(new_br, dtype=np.int64).reshape(-1, 4))),
        br_f=np.vstack((br_f, np.array(new_brf).reshape(-1, 5))), bus_int=bus_int,
        bus_f=bus_f, x_guess=np.concatenate([*x, np.array(new_x)]), names=tuple(names),
        scales=np.concatenate([*scales, np.array(new_s)]),
        owner=tuple(fp.units[k].name for k in kept for _ in range(n))
        + ("network",) * (off - n * len(kept)))
    return sub, np.array(sorted(set(keep)), dtype=np.int64), port_bus, vt


def _port_input_columns(sub: FarmPack, port_bus: list[int]) -> np.ndarray:
    """``d dx / d v_port`` (n, 2m): the kernel on Dual numbers with the port buses' fixed
    voltages as the seeds (the device states and parameters held)."""
    from emt.devices.dfig.model import N_AUX
    from emt.jacobian import gradients, seeded

    from .linear import _rhs_copy

    n_seed = 2 * len(port_bus)
    # seed k: bus port_bus[k // 2]'s d (k even) or q (k odd) voltage
    bus_f = seeded(sub.bus_f, [(b, col) for b in port_bus for col in (kn.BUS_VD, kn.BUS_VQ)],
                   np.eye(n_seed))
    n_bus = sub.bus_int.shape[0]
    dx = np.zeros(sub.n_states, dtype=object)
    aux = np.zeros((sub.pdev.shape[0], N_AUX), dtype=object)
    _rhs_copy()(0.0, sub.x_guess.astype(object), sub.pdev.astype(object), sub.dev_int,
                sub.dev_f, sub.br_int, sub.br_f, sub.bus_int, bus_f, sub.w1,
                np.zeros((0, 3)), np.zeros((n_bus, 2), dtype=object),
                np.zeros((n_bus, 2), dtype=object), dx, aux)
    return gradients(dx, n_seed)


@dataclasses.dataclass(frozen=True)
class ReducedNetwork:
    """The network without the port devices, with a fixed-voltage bus per port
    (``docs/models/networks.md``, "Construction"), packed for :mod:`.kernel` and at its
    equilibrium: what a measurement at the ports runs (:func:`.simulation.simulate` with
    tones on the port buses; ``sweep.multiport``).

    Attributes
    ----------
    pack : FarmPack
        The reduced network (its ``x_guess`` the equilibrium state, SI).
    op : FarmOperatingPoint
        That equilibrium (``x0``, the kept devices' packed rows).
    keep : ndarray of int
        Its states that are not constant by construction.
    ports, counts : tuple
        Port device entries (network order) and their units.
    port_bus : tuple of int
        Each port's fixed-voltage bus (a row of ``pack.bus_int``; its voltage the port's).
    port_current : tuple of int
        Offset in the state of each port's branch current ``i_d`` (``i_q`` next): the
        current flowing from the network *into the devices* of the entry (all units), A.
    v_terminal : tuple of complex
        Each port's voltage at the equilibrium, network dq frame, V peak.
    v_base_v : tuple of float
        Each port device's rated space-vector peak voltage, V (the tones' pu base).
    residual : float
        Scaled residual of the equilibrium (as the whole's).
    a : ndarray
        State matrix over ``keep`` (dq, SI; exact, :func:`.linear.jacobian`).
    eigenvalues : ndarray of complex
        Of ``a``, 1/s (dq frame): what the measurement's step is chosen from.
    f1_hz, dt_s, dt_max_s, settle_s : float
        What a time-domain measurement needs (as ``emt.rig_info`` of a device): the
        fundamental; the default step (20 us, :func:`.simulation.simulate`, or ``dt_max_s``
        if smaller); the largest step: the smallest of every device's own ``dt_max_s`` and
        ``2 / max |lambda|`` (RK4 is stable to 2.78 on the imaginary axis) and, for a plan
        (``reduced_network(..., freq_hz=)``), the step that resolves the modes near its
        tones (:func:`mode_step`); the settling time of a run, the longest of the devices'
        own (the port devices' included: their scans settle their transformers' transients
        too), s.
    """

    pack: FarmPack
    op: FarmOperatingPoint
    keep: np.ndarray
    ports: tuple[str, ...]
    counts: tuple[int, ...]
    port_bus: tuple[int, ...]
    port_current: tuple[int, ...]
    v_terminal: tuple[complex, ...]
    v_base_v: tuple[float, ...]
    residual: float
    a: np.ndarray
    eigenvalues: np.ndarray
    f1_hz: float
    dt_s: float
    dt_max_s: float
    settle_s: float


def rk4_mode_error(lam, omega, dt_s: float) -> np.ndarray:
    """Relative error of classical RK4's periodic response of ``dx/dt = lam x + e^{j w t}``.

    The tone is evaluated at the stage times (``t, t + h/2, t + h/2, t + h``, as
    :func:`.kernel.run_farm`) and the response at the steps (what a measurement samples):
    ``x_n = X e^{j w n h}``, ``X = (h/6) (b1 + 2 b2 + 2 b3 + b4) / (e^{j w h} - R(h lam))``,
    ``R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24`` (the stages' tone terms ``b_k``), against
    the exact ``1 / (j w - lam)``.

    Parameters
    ----------
    lam : array_like of complex
        Eigenvalues, 1/s (n,).
    omega : array_like of float
        Tone angular frequencies in the same frame, rad/s (m,).
    dt_s : float
        Step, s.

    Returns
    -------
    ndarray (n, m)
        ``|X (j w - lam) - 1|``.
    """
    lam = np.asarray(lam, dtype=complex)[:, None]
    w = np.asarray(omega, dtype=float)[None, :]
    z = dt_s * lam
    half = np.exp(0.5j * w * dt_s)
    b2 = 0.5 * z + half
    b3 = 0.5 * z * b2 + half
    b4 = z * b3 + half * half
    r = 1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))
    x = dt_s / 6.0 * (1.0 + 2.0 * b2 + 2.0 * b3 + b4) / (half * half - r)
    return np.abs(x * (1j * w - lam) - 1.0)


def mode_step(eigenvalues, freq_hz, f1_hz: float, cap_s: float,
              target: float = STEP_ERROR_TARGET) -> float:
    """The largest step ``<= cap_s`` at which no mode's response at the tones of ``freq_hz``
    is off by more than ``target`` (relative), s: what a user does setting an EMT tool's
    time step from the network's resonances.

    Why: RK4 multiplies a mode by ``R(h lam) = e^{h lam} (1 - (h lam)^5 / 120 + ...)`` per
    step, so it integrates the mode at ``lam' = lam - h^4 lam^5 / 120``; the mode's response
    ``r / (j w - lam)`` is then off by ``|lam' - lam| / |j w - lam|``, at the resonance
    (``|j w - lam| = |sigma|``) ``2 Q (w0 h)^4 / 120`` with ``Q = w0 / (2 |sigma|)``: the
    per-period error ``2 pi (w0 h)^4 / 120`` accumulated over the ``Q / pi`` periods the
    ringing lasts. The error is evaluated exactly (:func:`rk4_mode_error`; near a resonance
    it is this estimate; far from one the estimate can overstate it tenfold: the wind farm's
    3.7 kHz modes at 1 kHz), over every mode
    and the tones' dq frequencies ``+-2 pi (fp - f1)`` (a run and its mirror), and the step
    found by bisection (the error grows as ``h^4``). Checked (wind farm, every device out:
    ``sigma = -4.5 1/s`` at 670.8 Hz, Q 434; ``benchmarks/bench_network_sweep.py``): the
    measured error at 670 Hz is 3.75e-4 of ``||Y_net||`` at 24 us (predicted 3.72e-4) and
    1.8e-3 at 35.7 us (predicted 1.82e-3); this rule takes 21.7 us there.

    Parameters
    ----------
    eigenvalues : array_like of complex
        Of the network measured, dq frame, 1/s.
    freq_hz : array_like of float
        The plan's frequencies, stationary frame, Hz.
    f1_hz : float
        Fundamental (the dq frame's), Hz.
    cap_s : float
        Largest step otherwise (the devices', RK4's stability), s.
    target : float
        Largest relative error of a mode's response.

    Returns
    -------
    float
        At least ``cap_s / STEP_FLOOR_RATIO``; pairs of a tone and a mode at its frequency
        with no damping (an unbounded response: ``|j w - lam| < 1e-9 max(|lam|, 1 1/s)``) do not
        count.
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    w = 2.0 * np.pi * (np.asarray(freq_hz, dtype=float) - f1_hz)
    w = np.concatenate([w, -w])
    if lam.size == 0 or w.size == 0:
        return float(cap_s)
    unbounded = (np.abs(1j * w[None, :] - lam[:, None])
                 < 1e-9 * np.maximum(np.abs(lam[:, None]), 1.0))

    def worst(h):
        return float(np.max(np.where(unbounded, 0.0, rk4_mode_error(lam, w, h))))

    lo, hi = cap_s / STEP_FLOOR_RATIO, float(cap_s)
    if worst(hi) <= target:
        return hi
    if worst(lo) > target:
        return lo
    for _ in range(30):        # geometric bisection: the ratio 64 to 1.0000002
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if worst(mid) <= target else (lo, mid)
    return float(lo)


def reduced_network(fp: FarmPack, op: FarmOperatingPoint, ports,
                    freq_hz=None) -> ReducedNetwork:
    """The network seen from device entries ``ports`` (indices), packed and checked.

    Parameters
    ----------
    fp, op : FarmPack, FarmOperatingPoint
        The whole network and its operating point.
    ports : iterable of int
        Device entries (see :func:`port_indices`).
    freq_hz : array_like of float, optional
        The plan it will be measured over (stationary frame, Hz): ``dt_max_s`` then
        resolves the modes near its tones (:func:`mode_step`). Without it, only the
        devices' steps and RK4's stability bound the step.

    Raises
    ------
    RuntimeError
        If the reduced network is not at equilibrium at the whole's operating point (a
        construction error, never bad input).
    """
    import emt

    from .linear import jacobian

    ports = sorted(set(int(k) for k in ports))
    sub, keep, port_bus, vt = _reduced(fp, op, ports)
    dx, jac, _, _ = jacobian(sub, sub.x_guess, sub.pdev, keep)
    # scaled as the whole's residual (equilibrium.py); new states by the entry's rating
    res = float(np.max(np.abs(dx[keep]) / (sub.w1 * sub.scales[keep])))
    if not res <= REDUCED_RESIDUAL_TOL:
        raise RuntimeError(f"reduced network off equilibrium: relative residual {res:.3g}")
    units = [fp.units[k] for k in ports]
    infos = [emt.rig_info(u.scenario) for u in fp.units]
    a = jac[keep]
    lam = np.linalg.eigvals(a) if a.size else np.zeros(0, dtype=complex)
    lam_max = float(np.max(np.abs(lam))) if lam.size else 0.0
    dt_max = min([i.dt_max_s for i in infos] + ([2.0 / lam_max] if lam_max > 0 else []))
    if freq_hz is not None:
        dt_max = mode_step(lam, freq_hz, fp.network.f_hz, dt_max)
    return ReducedNetwork(
        pack=sub, op=FarmOperatingPoint(x0=sub.x_guess.copy(), pdev=sub.pdev.copy(),
                                        residual=res, iterations=0),
        keep=keep, ports=tuple(u.name for u in units), counts=tuple(u.count for u in units),
        port_bus=tuple(port_bus),
        port_current=tuple(sub.names.index(f"{u.name}.port_i_d") for u in units),
        v_terminal=tuple(vt), v_base_v=tuple(emt.rig_info(u.scenario).v_base_v for u in units),
        residual=res, a=a, eigenvalues=lam, f1_hz=fp.network.f_hz, dt_s=min(20e-6, dt_max),
        dt_max_s=dt_max,
        settle_s=max(i.settle_s for i in infos))


def network_ports(fp: FarmPack, op: FarmOperatingPoint, ports) -> NetworkPorts:
    """The network seen from device entries ``ports`` (indices, see :func:`port_indices`);
    RuntimeError as :func:`reduced_network`."""
    ports = sorted(set(int(k) for k in ports))
    red = reduced_network(fp, op, ports)
    sub, keep = red.pack, red.keep
    b = _port_input_columns(sub, list(red.port_bus))[keep]
    names = [sub.names[i] for i in keep]
    c = np.zeros((2 * len(ports), keep.size))
    for i, k in enumerate(ports):
        j = names.index(f"{fp.units[k].name}.port_i_d")
        c[2 * i, j] = c[2 * i + 1, j + 1] = -1.0   # into the network = -(into the devices)
    return NetworkPorts(
        ports=red.ports,
        buses=tuple(fp.network.buses[fp.units[k].bus].name for k in ports),
        counts=red.counts, v_terminal=red.v_terminal,
        a=red.a, b=b, c=c, states=tuple(names), f1_hz=fp.network.f_hz)
