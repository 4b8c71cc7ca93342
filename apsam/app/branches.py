"""The two stationary-frame branches of one dq mode, for the application's pole tables.

A dq-frame mode ``sigma +- j w_d`` is, in the modified sequence domain, the pair of MSD
zeros ``sigma + j(w1 + w_d)`` and ``sigma + j(w1 - w_d)`` (seed eq. 7: the MSD model at
``fp`` acts on ``[X(fp), conj(X(2 f1 - fp))]``, so a zero at ``fp`` has its partner at the
mirror frequency ``2 f1 - fp``, :func:`apsam.msd.mirror_freq`). The pole tables name a
branch ``"f1+fd"`` (above ``w1``) or ``"f1-fd"`` (below it). The mirror relation itself lives
in :mod:`apsam.msd`; a dq mode's stationary pole pair with its damping in
:func:`apsam.app.models.stationary_pole`. This module only puts a pole on a named branch.
"""

from __future__ import annotations

import math

from apsam.errors import InputError
from apsam.msd import mirror_freq

#: The branch names, upper first.
BRANCHES = ("f1+fd", "f1-fd")


def check_branch(branch: str) -> str:
    """``branch`` if it is one of :data:`BRANCHES`, else InputError."""
    if branch not in BRANCHES:
        raise InputError(f"branch must be 'f1+fd' or 'f1-fd', got {branch!r}")
    return branch


def branch_of(omega: float, f1_hz: float) -> str:
    """``"f1+fd"`` if a stationary ``omega`` (rad/s) lies above ``w1``, else ``"f1-fd"``."""
    return "f1+fd" if omega >= 2.0 * math.pi * f1_hz else "f1-fd"


def dq_on_branch(s_dq: complex, f1_hz: float, branch: str) -> complex:
    """dq-frame pole ``sigma + j w_d`` -> stationary MSD zero ``sigma + j(w1 +- |w_d|)`` on
    ``branch`` (1/s, rad/s)."""
    w1 = 2.0 * math.pi * f1_hz
    s_dq = complex(s_dq)
    wd = abs(s_dq.imag)
    return complex(s_dq.real, w1 + wd if check_branch(branch) == "f1+fd" else w1 - wd)


def on_branch(z: complex, f1_hz: float, branch: str) -> complex:
    """A stationary MSD zero ``z`` (1/s, rad/s) or its mirror ``sigma + j(2 w1 - omega)``,
    whichever lies on ``branch`` (the same dq mode, see the module docstring)."""
    w1 = 2.0 * math.pi * f1_hz
    z = complex(z)
    return dq_on_branch(complex(z.real, z.imag - w1), f1_hz, branch)


def mirror_omega(omega: float, f1_hz: float) -> float:
    """The MSD partner ``2 w1 - omega`` of a stationary ``omega`` (rad/s):
    :func:`apsam.msd.mirror_freq` in rad/s."""
    return float(mirror_freq(omega, 2.0 * math.pi * f1_hz))


__all__ = ["BRANCHES", "branch_of", "check_branch", "dq_on_branch", "mirror_omega",
           "on_branch"]
