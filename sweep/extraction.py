"""Reading a sweep's runs (:mod:`sweep.injection`): spectra at exact FFT bins, the MSD
admittance from each frequency's two runs (seed eq. TF_obtain), and seeded measurement
noise on the spectra."""

from __future__ import annotations

import warnings
from fractions import Fraction

import numpy as np

from .result import mirror_pair
from .specs import SweepDesign

__all__ = ["add_noise", "assemble", "spectra_at"]


def spectra_at(t: np.ndarray, x: np.ndarray, freqs_hz, t_start: float, window_s: Fraction,
               dt_s: float) -> np.ndarray:
    """Two-sided spectrum ``X(f) = (1/N) sum_n x(t_n) exp(-j 2 pi f t_n)`` at exact bins.

    ``x`` is a complex space vector sampled at ``t`` (s); the window is the ``N`` samples
    from ``t_start`` (s) on, ``N = window / dt``. Every ``f`` must be a multiple of
    ``1 / window`` (exact Fractions), so a steady sinusoid ``a exp(j 2 pi f t)`` gives
    exactly ``a`` and the other tones nothing (no leakage). Times are absolute, so
    spectra of different signals and runs share one phase reference.

    Raises
    ------
    ValueError
        If the samples do not cover the window on the step grid, or a bin is off-grid.
    """
    n = round(float(window_s) / dt_s)
    t = np.asarray(t, dtype=float)
    k0 = int(np.searchsorted(t, t_start - 0.25 * dt_s))
    if k0 + n > t.size:
        raise ValueError(f"run has {t.size - k0} samples from t = {t_start} s, the window "
                         f"needs {n}")
    tw = t[k0:k0 + n]
    if abs(tw[0] - t_start) > 0.25 * dt_s or abs(tw[-1] - tw[0] - (n - 1) * dt_s) > \
            0.25 * dt_s:
        raise ValueError("run samples are not on the expected step grid")
    spec = np.fft.fft(np.asarray(x)[k0:k0 + n]) / n
    out = np.empty(len(freqs_hz), dtype=complex)
    for m, f in enumerate(freqs_hz):
        cycles = Fraction(f) * Fraction(window_s)
        if cycles.denominator != 1:
            raise ValueError(f"bin {f} Hz is not a multiple of 1/{window_s} Hz")
        if abs(float(f)) >= 0.5 * n / float(window_s):
            raise ValueError(f"bin {f} Hz is beyond the Nyquist frequency of the run")
        # the FFT's phase is referred to tw[0]; refer it to t = 0
        out[m] = spec[int(cycles) % n] * np.exp(-2j * np.pi * float(f) * tw[0])
    return out


def assemble(sd: SweepDesign, spectra: dict[int, tuple[np.ndarray, np.ndarray]]) -> tuple[
        np.ndarray, np.ndarray, list[dict]]:
    """The response at every plan frequency whose two runs are in ``spectra``.

    ``Y(fp) = [I_a I_b][U_a U_b]^-1`` (seed eq. TF_obtain), each column the MSD vector
    ``[X(fp), conj(X(2 f1 - fp))]`` of a run, for all frequencies at once.

    Parameters
    ----------
    sd : SweepDesign
    spectra : dict
        ``run index -> (V, I)``, each an array of the complex spectra at the run's
        ``bin_k`` (in that order).

    Returns
    -------
    ok : ndarray of bool, shape (n,)
        Plan frequencies that could be computed.
    matrix : ndarray, shape (n, 2, 2)
        MSD admittance, S (NaN where not ok).
    ill : list of dict
        Plan frequencies whose voltage matrix was ill-conditioned (also warned about).
    """
    f1k = sd.plan.grid[2]
    n = len(sd.plan)
    ok = np.zeros(n, dtype=bool)
    mat = np.full((n, 2, 2), np.nan + 0j)
    pos: dict[int, dict[int, int]] = {}
    rows, u, i = [], [], []
    for k, (rep, ra, rb, _) in enumerate(sd.sources):
        if ra not in spectra or rb not in spectra:
            continue
        cols_u, cols_i = [], []
        for r in (ra, rb):
            where = pos.get(r)
            if where is None:
                where = pos[r] = {b: m for m, b in enumerate(sd.runs[r].bin_k)}
            v, c = spectra[r]
            a, b = where[rep], where[2 * f1k - rep]
            cols_u.append((v[a], np.conj(v[b])))
            cols_i.append((c[a], np.conj(c[b])))
        rows.append(k)
        u.append(cols_u)
        i.append(cols_i)
    ill = []
    if rows:
        # stacked as [column][row] -> transpose to (n, 2 rows, 2 columns)
        um = np.transpose(np.array(u, dtype=complex), (0, 2, 1))
        im = np.transpose(np.array(i, dtype=complex), (0, 2, 1))
        y = im @ np.linalg.inv(um)
        cond = np.linalg.cond(um)
        mirrored = np.array([sd.sources[k][3] for k in rows])
        y[mirrored] = mirror_pair(y[mirrored])
        mat[rows] = y
        ok[rows] = True
        for k, c in zip(rows, cond, strict=True):
            if c > sd.design.cond_warn:
                ill.append({"freq_hz": str(sd.plan.freqs[k]), "cond": float(c)})
    if ill:
        warnings.warn(f"{len(ill)} frequencies have an ill-conditioned voltage matrix "
                      f"(cond > {sd.design.cond_warn:g}), first at {ill[0]['freq_hz']} Hz",
                      stacklevel=2)
    return ok, mat, ill


def add_noise(spectra: dict[int, tuple[np.ndarray, np.ndarray]], rel: float,
              seed: int) -> dict:
    """Measurement noise on the kept spectra, seeded per run (order-independent).

    Every kept bin ``X`` of a run's voltage (and, separately, current) spectrum (arrays in
    increasing bin order) becomes ``X + rel * s * (n1 + j n2) / sqrt(2)``, with ``n1, n2``
    standard normal from ``numpy.random.default_rng([seed, run index])`` and ``s`` the RMS
    magnitude of that signal's kept bins in the run: noise relative to the signal level of
    the measurement.
    """
    out = {}
    for idx in sorted(spectra):
        rng = np.random.default_rng([int(seed), int(idx)])
        noisy = []
        for vals in spectra[idx]:
            vals = np.asarray(vals, dtype=complex)
            s = np.sqrt(np.mean(np.abs(vals) ** 2))
            z = rng.standard_normal((2, vals.size))
            noisy.append(vals + rel * s * (z[0] + 1j * z[1]) / np.sqrt(2.0))
        out[idx] = tuple(noisy)
    return out
