"""Per-point uncertainties through a change of frame, for the files written or read in
another frame than the MSD (:mod:`.native`; the data's own change: :mod:`apsam.frames`).

The per-point rms relative error of each entry (:attr:`apsam.response.FrequencyResponse.
uncertainty`, shape ``(n, 2, 2)``) follows the data into and out of the frames of
:mod:`apsam.frames`: a frame change mixes entries, and the entries' absolute errors
(``u |M|``, taken independent) are propagated in quadrature. Contract: the same sample
selection and order as :func:`apsam.frames.to_msd` / :func:`apsam.frames.from_msd` on the
matrix.
"""

from __future__ import annotations

import numpy as np

from .. import frames
from ..msd import A_MSD, A_MSD_INV
from ..response import (
    FREQ_ATOL_HZ,
    FrequencyResponse,
    complete_by_mirror,
    relative_from_absolute,
)

__all__ = ["uncertainty_from_msd", "uncertainty_into_msd"]


def _frame_variance(var: np.ndarray, to_msd: bool) -> np.ndarray:
    """Entry variances through ``A M A^-1`` (or ``A^-1 M A``): ``|A|^2 var |B|^2`` entrywise
    squared moduli, the quadrature sum of independent entries' errors (the q-lag flip
    :data:`apsam.frames.R_LAG` changes signs only and leaves the variances)."""
    a, b = (A_MSD, A_MSD_INV) if to_msd else (A_MSD_INV, A_MSD)
    return np.abs(a) ** 2 @ var @ np.abs(b) ** 2


def uncertainty_into_msd(freq_hz, matrix, uncertainty, frame: str, f1_hz: float):
    """The MSD relative uncertainty of data given in ``frame`` (module docstring); the same
    sample selection and order as :func:`apsam.frames.to_msd` on the matrix."""
    f, m = np.asarray(freq_hz, dtype=float), np.asarray(matrix, dtype=complex)
    var = ((np.asarray(uncertainty, dtype=float) * np.abs(m)) ** 2).astype(complex)
    if frame == "pn":
        # pn <-> MSD only moves entries between frequencies (and mirrors them, which keeps
        # moduli): the variances move the same way
        _, v = frames.pn_to_msd(f, var, f1_hz)
    else:
        v = _frame_variance(var.real, to_msd=True).astype(complex)
        _, v = complete_by_mirror(f + f1_hz, v, f1_hz)
    _, mm = frames.to_msd(f, m, frame, f1_hz)
    return relative_from_absolute(mm, np.sqrt(v.real))


def uncertainty_from_msd(response: FrequencyResponse, frame: str) -> np.ndarray:
    """The relative uncertainty of ``response`` in ``frame`` (inverse of
    :func:`uncertainty_into_msd`), aligned with :func:`apsam.frames.from_msd`'s samples."""
    f, m, f1 = response.freq_hz, response.matrix, response.f1_hz
    var = ((response.uncertainty * np.abs(m)) ** 2).astype(complex)
    if frame == "pn":
        _, v = frames.msd_to_pn(f, var, f1)
    else:
        fa, va = complete_by_mirror(f, var, f1)
        v = _frame_variance(va[fa >= f1 - FREQ_ATOL_HZ].real, to_msd=False)
    _, mf = frames.from_msd(f, m, frame, f1)
    return relative_from_absolute(mf, np.sqrt(np.asarray(v).real))

