"""The impedance form's RHP-zero count: the winding of ``D_imp det Y_DFIG``.

In the impedance form ``D_imp = det(I + Z_DFIG Y_grid)`` winds ``Z - P`` times, ``P`` the
RHP zeros of ``det Y_DFIG`` (the RHP poles of ``Z_DFIG``); :func:`impedance_form_correction`
reads ``Z`` from the winding of the product ``D_imp det Y_DFIG = det(Y_DFIG + Y_grid)`` on one
path, and :func:`_impedance_count` turns it into the assessment's count and notes
(:func:`apsam.assess.read_path`, which re-exports :func:`impedance_form_correction`).
Derivation and measured cases: ``docs/method/verdict.md``.
"""

from __future__ import annotations

import numpy as np

from ..determinant import adj2, det2
from ..response import invert_matrix
from . import crossings as cr
from . import idta


def _det_winding(freq_hz, d, f1_hz, noise):
    """Clockwise turns of a sampled determinant's closed curve (as for D), or a reason."""
    f_ref, d_ref = cr.refine_path(freq_hz, d)
    _, types, _, _ = cr.locate_crossings(f_ref, d_ref)
    if np.any(d == 0) or (types == 0).any() or idta.level_skips(types).size:
        return None, "it passes through the origin"
    amb = cr.ambiguous_intervals(freq_hz, d, noise)
    if amb:
        return None, f"it passes the origin ambiguously in [{amb[0].fmin_hz:g}, " \
                     f"{amb[0].fmax_hz:g}] Hz"
    w = idta.winding(f_ref, d_ref, types, f1_hz)
    if not w.converged:
        return None, f"its ends do not fix the closure (slopes {w.slopes[0]:.2f}, " \
                     f"{w.slopes[1]:.2f})"
    return int(w.rhp_zeros), ""


def impedance_form_correction(freq_hz: np.ndarray, z_grid: np.ndarray, y_dfig: np.ndarray,
                              f1_hz: float, noise_rel: float = 0.0,
                              uncertainty: np.ndarray | None = None):
    """RHP zeros of D for the impedance form: the winding of ``D_imp det Y_DFIG``.

    ``D_imp = det(I + Z_DFIG Y_grid)`` winds ``Z - P`` times, ``P`` the RHP zeros of
    ``det Y_DFIG`` (module docstring). Adding ``P``, the winding of ``det Y_DFIG`` on the same
    contour, is adding phases step by step, i.e. taking the winding of the product
    ``D_imp det Y_DFIG = det(Y_DFIG + Y_grid)`` on one path. That is what is computed: the
    product is smooth where a zero of ``det Y_DFIG`` sits close to the axis (the EMT DFIG has
    one 0.5 1/s right of f1, where no sample can be taken), whereas each factor alone then
    swings by half a turn in one sample gap and its own path is a guess; the guesses need not
    cancel. Its closure is :func:`apsam.winding.idta.winding`'s (``Y ~ 1/s`` per entry gives
    ``det ~ s^-2``, ``k = -2``; the degree is estimated from the data's ends, not assumed).
    ``det Y_DFIG``'s own winding is given beside it for the report.

    Parameters
    ----------
    freq_hz : ndarray, shape (n,)
        Hz, without the grid's axis poles.
    z_grid, y_dfig : ndarray, shape (n, 2, 2)
        Ohm and siemens, MSD.
    f1_hz : float
        Fundamental frequency, Hz.
    noise_rel : float
        Declared relative noise of every entry of ``Y_DFIG``.
    uncertainty : ndarray, shape (n, 2, 2), optional
        Per-point relative errors of ``Y_DFIG``, used in place of ``noise_rel``.

    Returns
    -------
    zeros : int or None
        RHP zeros of D, or None where the data do not settle it.
    own : int or None
        Winding of ``det Y_DFIG`` on its own path (None where unclear).
    why : str
        Why ``zeros`` is None (empty otherwise).
    """
    yy = np.asarray(y_dfig, dtype=complex)
    m = yy + invert_matrix(np.asarray(z_grid, dtype=complex))
    prod = det2(m)
    # first-order std of det(Y + Y_grid) for independent relative noise on each entry of Y:
    # d det M = tr(adj(M) dY)
    noise = None
    if uncertainty is not None:
        noise = np.sqrt(np.sum(np.abs(np.swapaxes(adj2(m), 1, 2) * yy * uncertainty) ** 2,
                               axis=(1, 2)))
    elif noise_rel > 0:
        noise = noise_rel * np.sqrt(np.sum(np.abs(np.swapaxes(adj2(m), 1, 2) * yy) ** 2,
                                           axis=(1, 2)))
    zeros, why = _det_winding(freq_hz, prod, f1_hz, noise)
    if zeros is not None and zeros < 0:
        zeros, why = None, "det(Y_DFIG + Y_grid) winds counter-clockwise: RHP poles"
    own, _ = _det_winding(freq_hz, det2(yy), f1_hz, None)
    return zeros, own, ("det(Y_DFIG + Y_grid) = D_imp det Y_DFIG: " + why) if why else ""


def _impedance_count(prep, rhp: int, noise_rel: float, hard: list[str],
                     notes: list[str], uncertainty: np.ndarray | None = None) -> int | None:
    """The impedance form's winding corrected by the RHP poles of Z_DFIG (module docstring);
    ``prep`` an :class:`apsam.assess.Prepared`."""
    zeros, own, why = impedance_form_correction(prep.f, prep.z, prep.y.matrix, prep.f1,
                                                noise_rel, uncertainty)
    if zeros is None:
        hard.append("the impedance form's winding counts the RHP zeros of D minus the RHP "
                    "poles of Z_DFIG (the RHP zeros of det Y_DFIG), and their number could not "
                    f"be read from the data ({why}): use the admittance form")
        return None
    if zeros != rhp or (own is not None and own != 0):
        if own == zeros - rhp:
            notes.append(f"Z_DFIG has {own} RHP pole(s) (det Y_DFIG winds {own} time(s) "
                         "clockwise around the origin): the impedance form's winding "
                         f"{rhp} was corrected to {zeros} RHP zero(s) of D")
        else:
            own_txt = "unclear" if own is None else f"{own} time(s)"
            notes.append(f"Z_DFIG has RHP poles: the impedance form's winding {rhp} was "
                         f"corrected to {zeros} RHP zero(s) of D, the winding of "
                         "D_imp det Y_DFIG = det(Y_DFIG + Y_grid) on one path; det "
                         f"Y_DFIG alone winds {own_txt} on its own samples, so the "
                         "impedance form's own curve (its crossings and IDTA) is wrong "
                         "where a zero of det Y_DFIG lies close to the axis between "
                         "samples, which the product cancels")
    return zeros
