"""The frequency-response object: a 2x2 MSD response sampled over frequency.

Following scikit-rf's ``Network``, the object holds frequency-first arrays and every method
delegates to a plain array function that can be used and tested on its own
(:func:`invert_matrix`, :func:`complete_by_mirror`, :mod:`apsam.msd`).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Mapping
from typing import Any

import numpy as np

from . import msd
from .errors import InputError

KINDS = ("admittance", "impedance")

#: Two frequencies closer than this (Hz) are the same frequency.
FREQ_ATOL_HZ = 1e-9


def invert_matrix(matrix: np.ndarray) -> np.ndarray:
    """Invert a stack of 2x2 matrices, ``(n, 2, 2) -> (n, 2, 2)``, in closed form.

    Raises
    ------
    InputError
        If a matrix is singular (its inverse does not exist), naming the row.
    """
    m = np.asarray(matrix, dtype=complex)
    det = m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]
    scale = np.max(np.abs(m), axis=(-2, -1)) ** 2
    bad = np.flatnonzero(np.abs(det) <= 1e-14 * np.where(scale > 0, scale, 1.0))
    if bad.size:
        raise InputError(f"matrix at row {int(bad[0])} is singular and cannot be inverted")
    out = np.empty_like(m)
    out[..., 0, 0] = m[..., 1, 1]
    out[..., 1, 1] = m[..., 0, 0]
    out[..., 0, 1] = -m[..., 0, 1]
    out[..., 1, 0] = -m[..., 1, 0]
    return out / det[..., None, None]


def complete_by_mirror(
    freq_hz: np.ndarray, matrix: np.ndarray, f1_hz: float
) -> tuple[np.ndarray, np.ndarray]:
    """Add the mirror image ``Y(2 f1 - fp) = P conj(Y(fp)) P`` of every sample.

    Mirrored samples that fall on an existing frequency are dropped (the measured one is
    kept). The result is sorted by frequency.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Frequencies in Hz.
    matrix : ndarray, shape (n, 2, 2)
        MSD response at ``freq_hz``.
    f1_hz : float
        Fundamental frequency in Hz.

    Returns
    -------
    freq_hz, matrix : ndarray
        The completed, sorted data.
    """
    f = np.asarray(freq_hz, dtype=float)
    m = np.asarray(matrix, dtype=complex)
    fm = msd.mirror_freq(f, f1_hz)
    mm = msd.mirror_matrix(m)
    # keep a mirrored sample only where no measured sample already sits
    near = np.abs(fm[:, None] - f[None, :]) <= FREQ_ATOL_HZ
    keep = ~near.any(axis=1)
    f_all = np.concatenate([f, fm[keep]])
    m_all = np.concatenate([m, mm[keep]])
    order = np.argsort(f_all, kind="stable")
    return f_all[order], m_all[order]


@dataclasses.dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """A 2x2 frequency-coupled response in the modified sequence domain.

    Parameters
    ----------
    freq_hz : array_like, shape (n,)
        Perturbation frequencies ``fp`` in Hz, strictly increasing after construction
        (unsorted input is sorted with a warning; a repeated frequency is an error).
    matrix : array_like, shape (n, 2, 2)
        Complex response acting on ``[X(fp), conj(X(2 f1 - fp))]``; siemens for an
        admittance, ohms for an impedance.
    f1_hz : float
        Fundamental frequency in Hz.
    kind : {"admittance", "impedance"}
        What ``matrix`` is. An admittance maps the terminal-voltage perturbation to the
        current flowing *into* the device (the sign convention of the README's "Conventions").
    meta : mapping, optional
        Free metadata (source, scenario, sweep settings, ...); JSON-serialisable values.
    """

    freq_hz: np.ndarray
    matrix: np.ndarray
    f1_hz: float = 50.0
    kind: str = "admittance"
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        f = np.array(self.freq_hz, dtype=float).reshape(-1)
        m = np.array(self.matrix, dtype=complex)
        if m.ndim != 3 or m.shape[1:] != (2, 2):
            raise InputError(f"matrix must have shape (n, 2, 2), got {m.shape}")
        if m.shape[0] != f.shape[0]:
            raise InputError(
                f"freq_hz has {f.shape[0]} values but matrix has {m.shape[0]} rows"
            )
        if self.kind not in KINDS:
            raise InputError(f"kind must be 'admittance' or 'impedance', got {self.kind!r}")
        f1 = float(self.f1_hz)
        if not np.isfinite(f1) or f1 <= 0:
            raise InputError(f"f1_hz must be a positive number of Hz, got {self.f1_hz!r}")
        bad = np.flatnonzero(~np.isfinite(f))
        if bad.size:
            raise InputError(f"freq_hz at row {int(bad[0])} is not finite")
        bad = np.flatnonzero(~np.isfinite(m).all(axis=(1, 2)))
        if bad.size:
            raise InputError(
                f"matrix at row {int(bad[0])} (freq {f[bad[0]]:g} Hz) has a non-finite value"
            )
        if f.size > 1 and np.any(np.diff(f) < 0):
            warnings.warn("frequencies were not increasing; the data were sorted", stacklevel=3)
            order = np.argsort(f, kind="stable")
            f, m = f[order], m[order]
        if f.size > 1:
            dup = np.flatnonzero(np.diff(f) <= FREQ_ATOL_HZ)
            if dup.size:
                raise InputError(f"duplicate frequency {f[dup[0]]:g} Hz")
        f.setflags(write=False)
        m.setflags(write=False)
        object.__setattr__(self, "freq_hz", f)
        object.__setattr__(self, "matrix", m)
        object.__setattr__(self, "f1_hz", f1)
        object.__setattr__(self, "meta", dict(self.meta))

    # -- basic views -------------------------------------------------------------------
    def __len__(self) -> int:
        return self.freq_hz.shape[0]

    @property
    def omega(self) -> np.ndarray:
        """Angular frequencies ``2 pi fp`` in rad/s."""
        return 2.0 * np.pi * self.freq_hz

    @property
    def s(self) -> np.ndarray:
        """Complex frequencies ``j 2 pi fp`` in rad/s."""
        return 1j * self.omega

    def entry(self, i: int, j: int) -> np.ndarray:
        """Entry ``(i, j)`` (1-based, as in ``Y11``) over frequency."""
        return self.matrix[:, i - 1, j - 1]

    # -- transformations ---------------------------------------------------------------
    def replace(self, **changes) -> FrequencyResponse:
        """A copy with some fields changed (see :func:`dataclasses.replace`)."""
        return dataclasses.replace(self, **changes)

    def inverted(self) -> FrequencyResponse:
        """Admittance <-> impedance, by inverting every 2x2 matrix."""
        other = "impedance" if self.kind == "admittance" else "admittance"
        return self.replace(matrix=invert_matrix(self.matrix), kind=other)

    def completed_by_mirror(self) -> FrequencyResponse:
        """Add the mirror-frequency samples (``Y(2f1 - fp) = P conj(Y(fp)) P``)."""
        f, m = complete_by_mirror(self.freq_hz, self.matrix, self.f1_hz)
        return self.replace(freq_hz=f, matrix=m)

    def select(self, mask_or_index) -> FrequencyResponse:
        """A subset of the samples (boolean mask or index array)."""
        return self.replace(freq_hz=self.freq_hz[mask_or_index], matrix=self.matrix[mask_or_index])

    def between(self, fmin_hz: float, fmax_hz: float) -> FrequencyResponse:
        """The samples with ``fmin_hz <= fp <= fmax_hz``."""
        return self.select((self.freq_hz >= fmin_hz) & (self.freq_hz <= fmax_hz))

    def __repr__(self) -> str:
        if len(self):
            span = f"{self.freq_hz[0]:g}..{self.freq_hz[-1]:g} Hz"
        else:
            span = "empty"
        return f"FrequencyResponse({self.kind}, n={len(self)}, {span}, f1={self.f1_hz:g} Hz)"
