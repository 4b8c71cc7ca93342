"""The determinant of the return difference matrix, D(jw) (seed eq. for D and Appendix B).

* admittance form: ``D = det(I + Z_grid Y_DFIG)`` (the seed's main form);
* impedance form:  ``D = det(I + Z_DFIG Y_grid)`` with ``Z_DFIG = Y_DFIG^-1``,
  ``Y_grid = Z_grid^-1`` (seed Appendix B).

The two differ by the factor ``det(Z_grid Y_DFIG)``, which has no RHP zeros or poles for a
passive grid and a self-stable, minimum-phase device, so they have the same RHP zeros.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .response import FrequencyResponse, invert_matrix

FORMS = ("admittance", "impedance")


def det2(m: np.ndarray) -> np.ndarray:
    """Determinants of a stack of 2x2 matrices, ``(..., 2, 2) -> (...)``."""
    return m[..., 0, 0] * m[..., 1, 1] - m[..., 0, 1] * m[..., 1, 0]


def return_difference_det(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    """``det(I + first @ second)`` for stacks of 2x2 matrices, ``(n, 2, 2) -> (n,)``."""
    return det2(np.eye(2) + np.asarray(first) @ np.asarray(second))


def determinant_from_matrices(z_grid: np.ndarray, y_dfig: np.ndarray,
                              form: str = "admittance") -> np.ndarray:
    """D(jw) from sampled MSD matrices of the grid impedance and the device admittance.

    Parameters
    ----------
    z_grid : ndarray, shape (n, 2, 2)
        Grid impedance, ohm.
    y_dfig : ndarray, shape (n, 2, 2)
        Device admittance, S (current into the device).
    form : {"admittance", "impedance"}
    """
    if form == "admittance":
        return return_difference_det(z_grid, y_dfig)
    if form == "impedance":
        return return_difference_det(invert_matrix(y_dfig), invert_matrix(z_grid))
    raise InputError(f"form must be 'admittance' or 'impedance', got {form!r}")


def determinant(device: FrequencyResponse, grid, form: str = "admittance") -> np.ndarray:
    """D(jw) at the device's frequencies.

    Parameters
    ----------
    device : FrequencyResponse
        The device's admittance (an impedance is inverted first).
    grid : object with ``impedance(freq_hz, f1_hz) -> (n, 2, 2)``
        E.g. :class:`apsam.grid.SeriesRLC` or :class:`apsam.grid.MeasuredGrid`.
    form : {"admittance", "impedance"}
    """
    y = device if device.kind == "admittance" else device.inverted()
    z = grid.impedance(y.freq_hz, y.f1_hz)
    return determinant_from_matrices(z, y.matrix, form)
