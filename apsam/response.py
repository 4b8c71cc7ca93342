"""The frequency-response object: a 2x2 MSD response sampled over frequency.

Following scikit-rf's ``Network``, the object holds frequency-first arrays and every method
delegates to a plain array function that can be used and tested on its own
(:func:`invert_matrix`, :func:`complete_by_mirror`, :mod:`apsam.msd`).

An optional per-point ``uncertainty`` (the rms relative error of each entry, in the project's
``noise_rel`` definition, :mod:`apsam.noise`) travels with the samples: selection and mirroring
move it with them, an inversion mixes the entries and propagates the absolute errors in
quadrature (:func:`inverse_uncertainty`).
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


def inverse_uncertainty(matrix: np.ndarray, uncertainty: np.ndarray) -> np.ndarray:
    """The relative uncertainty of ``M^-1`` from that of ``M``, to first order.

    ``d(M^-1) = -M^-1 dM M^-1``, so entry ``ij`` of the inverse moves by
    ``-sum_kl N_ik dM_kl N_lj`` (``N = M^-1``). The entries' errors are taken independent
    (the ``noise_rel`` model: one ``eps`` per entry), so the absolute errors add in quadrature:
    ``sigma_N,ij^2 = sum_kl |N_ik|^2 |N_lj|^2 (u_kl |M_kl|)^2``, and the result is
    ``sigma_N,ij / |N_ij|``. An exactly zero entry of the inverse cannot carry a relative
    error: its absolute error is expressed relative to the largest entry of its matrix (a
    finite, conservative stand-in).

    Parameters
    ----------
    matrix : ndarray, shape (n, 2, 2)
        The matrices ``M`` (any units).
    uncertainty : ndarray, shape (n, 2, 2)
        Relative rms errors of the entries of ``M`` (dimensionless).

    Returns
    -------
    ndarray, shape (n, 2, 2)
        Relative rms errors of the entries of ``M^-1``.
    """
    n = invert_matrix(matrix)
    sig2 = (np.asarray(uncertainty, dtype=float) * np.abs(matrix)) ** 2
    a2 = np.abs(n) ** 2
    # sigma2[n, i, j] = sum_kl a2[n, i, k] sig2[n, k, l] a2[n, l, j]
    out2 = np.einsum("nik,nkl,nlj->nij", a2, sig2, a2)
    return relative_from_absolute(n, np.sqrt(out2))


def relative_from_absolute(matrix: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """``sigma / |matrix|`` entrywise; an exactly zero entry's error relative to the largest
    entry of its matrix (see :func:`inverse_uncertainty`)."""
    mag = np.abs(np.asarray(matrix))
    row_max = np.max(mag, axis=(-2, -1), keepdims=True)
    denom = np.where(mag > 0, mag, np.where(row_max > 0, row_max, 1.0))
    return np.asarray(sigma, dtype=float) / denom


def mirror_uncertainty(uncertainty: np.ndarray) -> np.ndarray:
    """Relative errors at the mirror frequency: ``P conj(Y) P`` moves entry ``ij`` to the
    swapped place and keeps its modulus, so the relative errors are swapped the same way."""
    return np.asarray(uncertainty)[..., ::-1, ::-1]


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
    uncertainty : array_like, shape (n, 2, 2), optional
        Per-point rms relative error of each entry (dimensionless, finite, >= 0), the
        ``noise_rel`` definition of :mod:`apsam.noise`: ``M_meas = M (1 + u eps)``,
        ``E |eps|^2 = 1``, so the absolute rms error of entry ``ij`` is ``u_ij |M_ij|``.
        None (the default) when the data carry no error bars.
    """

    freq_hz: np.ndarray
    matrix: np.ndarray
    f1_hz: float = 50.0
    kind: str = "admittance"
    meta: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    uncertainty: np.ndarray | None = None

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
        u = None if self.uncertainty is None else _checked_uncertainty(self.uncertainty, f)
        if f.size > 1 and np.any(np.diff(f) < 0):
            warnings.warn("frequencies were not increasing; the data were sorted", stacklevel=3)
            order = np.argsort(f, kind="stable")
            f, m = f[order], m[order]
            u = None if u is None else u[order]
        if f.size > 1:
            dup = np.flatnonzero(np.diff(f) <= FREQ_ATOL_HZ)
            if dup.size:
                raise InputError(f"duplicate frequency {f[dup[0]]:g} Hz")
        f.setflags(write=False)
        m.setflags(write=False)
        if u is not None:
            u.setflags(write=False)
        object.__setattr__(self, "freq_hz", f)
        object.__setattr__(self, "matrix", m)
        object.__setattr__(self, "uncertainty", u)
        object.__setattr__(self, "f1_hz", f1)
        object.__setattr__(self, "meta", dict(self.meta))

    @classmethod
    def of(cls, result) -> FrequencyResponse:
        """Wrap anything with the fields ``freq_hz``, ``matrix``, ``f1_hz`` (and optionally
        ``kind``, ``meta``, ``uncertainty``), e.g. a sweep's ``sweep.result.SweepResult``
        (duck-typed: apsam does not import the sweep). The per-point uncertainty is copied
        when the result has one. The sweep marks an entry whose check failed with NaN: such
        entries get the largest finite value of the scan (unknown is taken as the worst
        measured, never as exact; ``meta["uncertainty_unknown"]`` counts them, with a
        warning); if no value is finite there is no uncertainty."""
        meta = dict(getattr(result, "meta", None) or {})
        u = getattr(result, "uncertainty", None)
        if u is not None:
            u = np.array(u, dtype=float)
            unknown = ~np.isfinite(u)
            if unknown.all():
                u = None
            elif unknown.any():
                u[unknown] = float(np.max(u[~unknown]))
                meta["uncertainty_unknown"] = int(unknown.sum())
                warnings.warn(f"{int(unknown.sum())} uncertainty entries are unknown (NaN): "
                              "the largest measured value was used for them", stacklevel=2)
        return cls(result.freq_hz, result.matrix, f1_hz=result.f1_hz,
                   kind=getattr(result, "kind", "admittance"), meta=meta, uncertainty=u)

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
        u = None if self.uncertainty is None else inverse_uncertainty(self.matrix,
                                                                      self.uncertainty)
        return self.replace(matrix=invert_matrix(self.matrix), kind=other, uncertainty=u)

    def completed_by_mirror(self) -> FrequencyResponse:
        """Add the mirror-frequency samples (``Y(2f1 - fp) = P conj(Y(fp)) P``); a per-point
        uncertainty is mirrored with them (:func:`mirror_uncertainty`)."""
        f, m = complete_by_mirror(self.freq_hz, self.matrix, self.f1_hz)
        u = None
        if self.uncertainty is not None:
            # the same completion applied to u (real, so the conjugate is itself) puts each
            # mirrored sample's swapped errors where its matrix goes
            _, uc = complete_by_mirror(self.freq_hz, self.uncertainty.astype(complex),
                                       self.f1_hz)
            u = uc.real
        return self.replace(freq_hz=f, matrix=m, uncertainty=u)

    def select(self, mask_or_index) -> FrequencyResponse:
        """A subset of the samples (boolean mask or index array)."""
        u = None if self.uncertainty is None else self.uncertainty[mask_or_index]
        return self.replace(freq_hz=self.freq_hz[mask_or_index],
                            matrix=self.matrix[mask_or_index], uncertainty=u)

    def sample_noise_rel(self) -> np.ndarray | None:
        """Per-sample relative noise ``rho_k = sqrt(sum_ij (u_ij |M_ij|)^2 / sum_ij |M_ij|^2)``
        (the rms relative error of the sample's Frobenius norm), or None without
        uncertainty."""
        if self.uncertainty is None:
            return None
        return sample_level(self.matrix, self.uncertainty)

    def between(self, fmin_hz: float, fmax_hz: float) -> FrequencyResponse:
        """The samples with ``fmin_hz <= fp <= fmax_hz``."""
        return self.select((self.freq_hz >= fmin_hz) & (self.freq_hz <= fmax_hz))

    def __repr__(self) -> str:
        if len(self):
            span = f"{self.freq_hz[0]:g}..{self.freq_hz[-1]:g} Hz"
        else:
            span = "empty"
        bars = ", with uncertainty" if self.uncertainty is not None else ""
        return (f"FrequencyResponse({self.kind}, n={len(self)}, {span}, f1={self.f1_hz:g} Hz"
                f"{bars})")


def sample_level(matrix: np.ndarray, uncertainty: np.ndarray) -> np.ndarray:
    """Per-sample relative noise of the Frobenius norm, ``(n,)`` (see
    :meth:`FrequencyResponse.sample_noise_rel`); 0 for an all-zero sample."""
    mag2 = np.abs(np.asarray(matrix)) ** 2
    num = np.sum(np.asarray(uncertainty, dtype=float) ** 2 * mag2, axis=(-2, -1))
    den = np.sum(mag2, axis=(-2, -1))
    return np.sqrt(num / np.where(den > 0, den, 1.0))


def _checked_uncertainty(uncertainty, freq_hz: np.ndarray) -> np.ndarray:
    """The uncertainty as a float (n, 2, 2) array; :class:`InputError` (one line naming what is
    wrong) for a bad shape, a non-finite or a negative value."""
    try:
        u = np.array(uncertainty, dtype=float)
    except (TypeError, ValueError):
        raise InputError("uncertainty must be real numbers (relative rms errors)") from None
    if u.shape != (freq_hz.shape[0], 2, 2):
        raise InputError(f"uncertainty must have shape ({freq_hz.shape[0]}, 2, 2) like the "
                         f"matrix, got {u.shape}")
    bad = np.flatnonzero(~np.isfinite(u).all(axis=(1, 2)))
    if bad.size:
        raise InputError(f"uncertainty at row {int(bad[0])} (freq {freq_hz[bad[0]]:g} Hz) "
                         "has a non-finite value")
    bad = np.flatnonzero((u < 0).any(axis=(1, 2)))
    if bad.size:
        raise InputError(f"uncertainty at row {int(bad[0])} (freq {freq_hz[bad[0]]:g} Hz) "
                         "is negative")
    return u
