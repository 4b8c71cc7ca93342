"""What a sweep returns: the measured 2x2 MSD admittance, as plain arrays.

``apsam`` wraps it (``apsam.response.FrequencyResponse.of``); the field names are the
frequency-response object's, so that wrapping is a copy of references.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """A measured frequency response.

    Attributes
    ----------
    freq_hz : ndarray (n,)
        Perturbation frequencies, Hz (stationary frame; negative allowed).
    matrix : ndarray (n, 2, 2), complex
        MSD admittance ``[[Y_pp, Y_pn], [Y_np, Y_nn]]`` at ``(f, f - 2 f1)``, S, current into
        the device (seed eq. TF_obtain).
    f1_hz : float
        Fundamental frequency, Hz.
    meta : dict
        Settings of the sweep (device, plan, runs, injection, noise, failures).
    kind : str
        Always ``"admittance"``.
    uncertainty : ndarray (n, 2, 2) float or None
        The rms relative error of every MSD entry from the rig's own checks
        (:mod:`sweep.uncertainty`), in the ``noise_rel`` sense of :mod:`apsam.noise`
        (``Y_meas = Y (1 + u eps)``, ``E |eps|^2 = 1``): entry ``ij``'s absolute rms error
        is ``u_ij |Y_ij|``. None when no check ran; NaN where a check's runs failed.
    """

    freq_hz: np.ndarray
    matrix: np.ndarray
    f1_hz: float
    meta: dict = dataclasses.field(default_factory=dict)
    kind: str = "admittance"
    uncertainty: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.freq_hz.size)

    def replace(self, **changes) -> SweepResult:
        """A copy with some fields changed (see :func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)


def mirror_pair(matrix: np.ndarray) -> np.ndarray:
    """The MSD matrix at the mirror frequency ``2 f1 - f`` from the one at ``f``:
    ``P conj(Y) P`` with ``P`` the swap, because the measured waveforms are real (the
    spectrum of a real signal at ``-f`` is the conjugate of that at ``f``). ``(n, 2, 2)``.

    ``apsam.msd.mirror_matrix`` states the same relation for data; the sweep needs it only
    to fill the half of a plan it measured as mirrors, and ``tests/test_sweep_result.py``
    checks the two agree.
    """
    return np.conj(matrix[..., ::-1, ::-1])
