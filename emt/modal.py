"""Modal identification of sampled waveforms: matrix pencil and Prony ringdown fits.

A ringdown after a small event is a sum of damped exponentials plus noise,

    x_c(t) = offset_c + sum_k A_kc exp(s_k (t - t0)),    s_k = sigma_k + j omega_k,

with the poles ``s_k`` shared by every channel ``c``. The fitters here estimate the poles
(``sigma`` in 1/s, ``omega`` in rad/s), the per-channel complex amplitudes, a relative fit
residual, and a standard uncertainty of every sigma and omega.

Frames. The fitters know nothing about frames: a pole is reported in the frame of the signal
given. Phase (abc) or stationary space-vector signals give stationary-frame poles; a
synchronous (dq) space vector from :func:`to_synchronous` gives dq-frame poles. A dq-frame
pole ``s_dq`` is the stationary-frame pole ``s_dq + j omega1`` (the synchronous frame
``x_dq = x_ab exp(-j omega1 t)`` of the README's "Conventions"); see :func:`stationary_pole`
and :func:`synchronous_pole`. A dq-frame oscillation at ``f_d`` therefore shows in a phase
current at ``f1 + f_d`` and ``f1 - f_d``.

Real and complex signals. For a real signal the poles come in conjugate pairs; each physical
mode is reported once with ``omega >= 0`` and amplitude ``A`` such that the mode contributes
``Re(A exp(s (t - t0)))``. For a complex signal (a space vector) positive and negative
frequencies are different modes and the contribution is ``A exp(s (t - t0))``.

Samples are first along axis 0: ``signals`` has shape ``(n,)`` or ``(n, channels)``.

References: Y. Hua and T. K. Sarkar, "Matrix pencil method for estimating parameters of
exponentially damped/undamped sinusoids in noise", IEEE Trans. ASSP 38(5), 1990;
M. Gavish and D. L. Donoho, "The optimal hard threshold for singular values is 4/sqrt(3)",
IEEE Trans. IT 60(8), 2014.

Layout: :mod:`emt.modal_types` (:class:`Mode`, :class:`ModalFit`, picking modes),
:mod:`emt.modal_signals` (frames, window, decimation) and :mod:`emt.modal_fit` (the
fitters); every public name is importable from here.
"""

from __future__ import annotations

from .modal_fit import hankel_singular_values, matrix_pencil, prony, select_order
from .modal_signals import (
    decimate,
    decimation_factor,
    select_window,
    space_vector,
    stationary_pole,
    synchronous_pole,
    to_synchronous,
)
from .modal_types import ModalFit, Mode, critical_mode, dominant_mode, modal_signal

__all__ = [
    "ModalFit",
    "Mode",
    "critical_mode",
    "decimate",
    "decimation_factor",
    "dominant_mode",
    "hankel_singular_values",
    "matrix_pencil",
    "modal_signal",
    "prony",
    "select_order",
    "select_window",
    "space_vector",
    "stationary_pole",
    "synchronous_pole",
    "to_synchronous",
]
