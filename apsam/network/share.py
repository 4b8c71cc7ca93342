"""Each device's share of the critical mode: which port's admittance moves D most there.

Definition. At a simple zero ``z`` of ``D = det F``, ``F = I + Z_net Y_dev``, the change of D
under a relative change ``eps_i`` of port ``i``'s admittance (``dY_i = eps_i count_i Y_i``,
every unit of the port alike) is ``dD = tr(adj F Z_net dY_dev)``, and
``adj F = c v w^H`` with ``F v = 0``, ``w^H F = 0`` (``F`` has rank ``2p - 1``). So

    s_i = |w^H Z_net[:, i] (count_i Y_i) v_i|,   share_i = s_i / sum_j s_j,

``[:, i]`` port ``i``'s two MSD columns and ``v_i`` its two entries of ``v``: dimensionless,
summing to 1, independent of the null vectors' scale. The zero moves by ``-dD / D'(z)``, so the
shares are also the relative sizes of its displacement ``|dz / d eps_i|``.
"""

from __future__ import annotations

import numpy as np

from .description import AssessmentNetwork
from .determinant import device_blocks


def device_shares(net: AssessmentNetwork, devices, counts, zero: complex) -> np.ndarray:
    """The shares (module docstring) at ``zero`` (rad/s, stationary frame), ``(p,)``.

    Parameters
    ----------
    net : AssessmentNetwork
    devices : sequence of objects with ``transfer(s) -> (n, 2, 2)``
        One unit's MSD admittance per port (S) at complex ``s``.
    counts : sequence of int
    zero : complex
        A zero of D.
    """
    at = np.array([complex(zero)])
    z = net.impedance_msd_at(at)[0]
    y = device_blocks([d.transfer(at) for d in devices], counts)[0]
    f = np.eye(z.shape[0]) + z @ y
    u, _, vh = np.linalg.svd(f)
    w, v = u[:, -1], np.conj(vh[-1])
    vals = np.array([abs(np.conj(w) @ z[:, 2 * k:2 * k + 2] @ y[2 * k:2 * k + 2,
                                                              2 * k:2 * k + 2]
                         @ v[2 * k:2 * k + 2]) for k in range(len(counts))])
    total = float(vals.sum())
    return vals / total if total > 0 else vals
