"""The network of a description as an exact descriptor system, and the zeros of the n-port
``D`` from the closed loop with the devices' state-space models.

Per MSD component the network is its modified nodal equations ``M s w = K w + B i``,
``v = C w``: ``w`` the non-infinite bus voltages, the branch currents and the series
capacitors' voltages (:func:`component_pencil`); ``i`` the currents injected at the port
buses, ``v`` their voltages, so ``Z_net = C (sM - K)^-1 B``. The ``-`` component is the same
network at ``s - 2 j w1``: ``K + 2 j w1 M`` (:func:`msd_pencil`). Closing with the devices,
``i = -count Y(s) v`` with ``Y = C_d (sI - A_d)^-1 B_d + D_d + s E_d``, gives one pencil
whose finite eigenvalues are the zeros of ``D = det(I + Z_net Y_dev)``
(:func:`closed_loop_zeros`): the closed loop's characteristic polynomial is the open loop's
(``Z_net``'s and the devices' poles) times D, for minimal realisations. The devices' are
minimal (:func:`apsam.model.realisation.minimal_realisation`); network modes the ports
neither excite nor see (:func:`hidden_modes`, the PBH test) are eigenvalues of every loop and
no zeros of D, and are taken out. Poles of ``Z_net`` on the jw-axis (a series capacitor on
every path to the infinite bus: 0 Hz and 2 f1) are poles of D on the contour
(:func:`axis_poles_hz`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.linalg

from .description import AssessmentNetwork

TWO_PI = 2.0 * np.pi

#: A network mode fails the PBH test when ``[K - lambda M, B]`` (or its dual with ``C``) has a
#: singular value below this fraction of its largest: rounding on a pencil of a few dozen
#: rows of SI entries is ~1e-14 of its scale.
PBH_RTOL = 1e-9

#: A pole of ``Z_net`` with ``|Re| <= AXIS_RTOL max(|lambda|, 1)`` (1/s) is on the jw-axis
#: (an eigenvalue exactly 0 computed to rounding).
AXIS_RTOL = 1e-9


@dataclasses.dataclass(frozen=True)
class Pencil:
    """``M s w = K w + B i``, ``v = C w`` (module docstring); B (N, p), C (p, N)."""

    m: np.ndarray
    k: np.ndarray
    b: np.ndarray
    c: np.ndarray

    def transfer(self, s) -> np.ndarray:
        """``C (sM - K)^-1 B`` at complex ``s`` (rad/s), ``(n, p, p)``."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        lhs = s[:, None, None] * self.m[None] - self.k[None]
        return self.c[None] @ np.linalg.solve(lhs, np.broadcast_to(self.b, (s.size,
                                                                             *self.b.shape)))


def component_pencil(net: AssessmentNetwork) -> Pencil:
    """The network's modified nodal pencil for one MSD component (module docstring)."""
    nodes = {n: i for i, n in enumerate(net.nodes)}
    nb = len(net.branches)
    caps = [k for k, br in enumerate(net.branches) if br.c_series_f is not None]
    size = len(nodes) + nb + len(caps)
    m = np.zeros((size, size), dtype=complex)
    k_ = np.zeros((size, size), dtype=complex)
    for bus in net.buses:
        if not bus.infinite:
            j = nodes[bus.name]
            m[j, j], k_[j, j] = bus.c_shunt_f, -bus.g_shunt_s
    for k, br in enumerate(net.branches):
        row = len(nodes) + k
        m[row, row], k_[row, row] = br.l_h, -br.r_ohm
        # i / n leaves 'from', i arrives at 'to'; v_from / n - v_to drives i
        for bus, inc in ((br.src, 1.0 / br.ratio), (br.dst, -1.0)):
            if bus in nodes:
                k_[nodes[bus], row] -= inc
                k_[row, nodes[bus]] += inc
        if br.c_series_f is not None:
            cap = len(nodes) + nb + caps.index(k)
            k_[row, cap] = -1.0
            m[cap, cap], k_[cap, row] = br.c_series_f, 1.0
    b = np.zeros((size, len(net.ports)), dtype=complex)
    for p, port in enumerate(net.ports):
        b[nodes[port.bus], p] = 1.0
    return Pencil(m, k_, b, b.T.copy())


def msd_pencil(net: AssessmentNetwork) -> Pencil:
    """Both MSD components, ports laid out ``[p1+, p1-, ...]`` (:mod:`.description`)."""
    one = component_pencil(net)
    n, p = one.b.shape
    shift = 2j * TWO_PI * net.f1_hz
    m = scipy.linalg.block_diag(one.m, one.m)
    k = scipy.linalg.block_diag(one.k, one.k + shift * one.m)
    b = np.zeros((2 * n, 2 * p), dtype=complex)
    b[:n, 0::2], b[n:, 1::2] = one.b, one.b
    return Pencil(m, k, b, b.T.copy())


def _finite_eigenvalues(k: np.ndarray, m: np.ndarray) -> np.ndarray:
    alpha, beta = scipy.linalg.eig(k, m, right=False, homogeneous_eigvals=True)
    scale = np.abs(alpha) + np.abs(beta)
    finite = np.abs(beta) > 1e-9 * np.where(scale > 0, scale, 1.0)
    return alpha[finite] / beta[finite]


def _rank_deficient(mat: np.ndarray) -> bool:
    sv = np.linalg.svd(mat, compute_uv=False)
    return bool(sv.size == 0 or sv[-1] <= PBH_RTOL * max(sv[0], 1e-300))


def network_modes(net: AssessmentNetwork) -> tuple[np.ndarray, np.ndarray]:
    """Finite modes of the network with its ports open (one component, rad/s): those the
    ports excite and see (the poles of ``Z_net``) and the hidden ones (PBH test)."""
    pen = component_pencil(net)
    seen, hidden = [], []
    for lam in _finite_eigenvalues(pen.k, pen.m):
        a = pen.k - lam * pen.m
        if _rank_deficient(np.hstack([a, pen.b])) or _rank_deficient(np.vstack([a, pen.c])):
            hidden.append(lam)
        else:
            seen.append(lam)
    return np.array(seen, dtype=complex), np.array(hidden, dtype=complex)


def hidden_modes(net: AssessmentNetwork) -> np.ndarray:
    """Network modes the ports neither excite nor see, both MSD components (stationary
    frame, rad/s): closed-loop eigenvalues that are no zeros of D."""
    hidden = network_modes(net)[1]
    return np.concatenate([hidden, hidden + 2j * TWO_PI * net.f1_hz])


def axis_poles_hz(net: AssessmentNetwork) -> tuple[float, ...]:
    """Frequencies (Hz) of the poles of the MSD ``Z_net`` on the jw-axis, sorted: a pole
    ``j w`` of one component is at ``w / 2 pi`` (``+``) and ``w / 2 pi + 2 f1`` (``-``)."""
    seen = network_modes(net)[0]
    on_axis = seen[np.abs(seen.real) <= AXIS_RTOL * np.maximum(np.abs(seen), 1.0)]
    out: list[float] = []
    for lam in on_axis:
        # to 1e-9 Hz: an eigenvalue 0 comes out as ~1e-14 j (rounding), the samples sit at 0
        for f in (round(lam.imag / TWO_PI, 9), round(lam.imag / TWO_PI + 2.0 * net.f1_hz, 9)):
            if all(abs(f - g) > 1e-9 * max(1.0, abs(f)) for g in out):
                out.append(float(f))
    return tuple(sorted(out))


def closed_loop_pencil(net: AssessmentNetwork, devices, counts) -> tuple[np.ndarray, np.ndarray]:
    """``(K, M)`` of the network closed with the devices (module docstring).

    Parameters
    ----------
    devices : sequence of :class:`apsam.model.vector_fit.StateSpace`
        One unit's MSD admittance per port (2 inputs, 2 outputs; an ``e`` term allowed).
    counts : sequence of int
    """
    pen = msd_pencil(net)
    n = pen.m.shape[0]
    sizes = [d.a.shape[0] for d in devices]
    size = n + sum(sizes)
    m = np.zeros((size, size), dtype=complex)
    k = np.zeros((size, size), dtype=complex)
    m[:n, :n], k[:n, :n] = pen.m, pen.k
    off = n
    for p, (dev, count) in enumerate(zip(devices, counts, strict=True)):
        bp, cp = pen.b[:, 2 * p:2 * p + 2], pen.c[2 * p:2 * p + 2]
        nd = dev.a.shape[0]
        # injected current = -count (C_d x + D_d v + s E_d v), v = C_p w
        k[:n, :n] -= count * bp @ dev.d @ cp
        if dev.e is not None:
            m[:n, :n] += count * bp @ dev.e @ cp
        if nd:
            k[:n, off:off + nd] = -count * bp @ dev.c
            k[off:off + nd, :n] = dev.b @ cp
            k[off:off + nd, off:off + nd] = dev.a
            m[off:off + nd, off:off + nd] = np.eye(nd)
        off += nd
    return k, m


def closed_loop_zeros(net: AssessmentNetwork, devices, counts,
                      hidden: np.ndarray | None = None) -> np.ndarray:
    """Zeros of D (stationary frame, rad/s): the closed loop's finite eigenvalues without the
    network's hidden modes (one eigenvalue taken out per hidden mode, the nearest)."""
    k, m = closed_loop_pencil(net, devices, counts)
    lam = list(_finite_eigenvalues(k, m))
    for h in hidden_modes(net) if hidden is None else hidden:
        if lam:
            j = int(np.argmin([abs(x - h) for x in lam]))
            if abs(lam[j] - h) <= 1e-6 * max(abs(h), 1.0):
                lam.pop(j)
    return np.array(lam, dtype=complex)
