"""The rows of ``apsam reproduce``'s tables: plain helpers from assessments, critical poles,
eigenvalues and the seed's rows to JSON-ready numbers (:mod:`apsam.app.reproduce.seed_study`).

Every pole is stationary-frame ``sigma + j omega`` (1/s, rad/s), put on the seed's branch by
:mod:`apsam.app.branches`.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from apsam.app.branches import on_branch
from apsam.app.models import stationary_pole
from apsam.app.reproduce.cases import DENSE_BAND_HZ
from apsam.app.reproduce.seed_tables import printed
from apsam.assess import assess
from apsam.errors import InputError
from apsam.response import FrequencyResponse


def pair(z: complex | None) -> list[float] | None:
    """``[sigma, omega]`` of a complex pole (JSON), or None."""
    return None if z is None else [float(z.real), float(z.imag)]


def subsample_dense(resp: FrequencyResponse, step_hz: float,
                    band=DENSE_BAND_HZ) -> FrequencyResponse:
    """The samples of ``resp`` a sweep with step ``step_hz`` (Hz) inside ``band`` would have
    measured: all samples outside the open band, those on the ``step_hz`` grid inside it."""
    f = resp.freq_hz
    inside = (f > band[0]) & (f < band[1])
    on_grid = np.abs(f / step_hz - np.round(f / step_hz)) < 1e-9
    return resp.select(~inside | on_grid)


def mean_abs_errors(pairs) -> tuple[float, float] | None:
    """Mean |error| of real and imaginary parts over ``(estimate, reference)`` pairs (the
    seed's tab_com_do error columns); None if any estimate is missing."""
    pairs = list(pairs)
    if not pairs or any(e is None or r is None for e, r in pairs):
        return None
    er = [abs(complex(e).real - complex(r).real) for e, r in pairs]
    ei = [abs(complex(e).imag - complex(r).imag) for e, r in pairs]
    return float(np.mean(er)), float(np.mean(ei))


def eigen_zero(scenario) -> complex:
    """Rightmost oscillatory closed-loop eigenvalue
    (:meth:`emt.EigenResult.critical_oscillatory`) as a stationary MSD zero on the ``f1+fd``
    branch, ``sigma + j(w1 + w_d)`` (1/s, rad/s; :func:`apsam.app.models.stationary_pole`)."""
    import emt

    res = emt.closed_loop_eigen(scenario)
    md = res.critical_oscillatory()
    if md is None:
        raise InputError(f"scenario {scenario.name}: the linearised model has no oscillatory "
                         "mode")
    pole = stationary_pole(md, res.f1_hz)
    return complex(pole["real"], pole["imag"])


def pole_row(cp, f1_hz: float, branch: str) -> dict | None:
    """The seed's table columns of a critical pole (f, Re D, a, b as anchored, z_o on
    ``branch``)."""
    if cp is None:
        return None
    z = on_branch(cp.zero, f1_hz, branch)
    row = {"f_hz": float(cp.freq_hz), "re_d": float(cp.re_d), "a": float(cp.a),
           "b": float(cp.b), "z_o": pair(z), "z_o_as_estimated": pair(cp.zero),
           "estimator": cp.estimator}
    if cp.uncertainty is not None:
        row["uncertainty"] = [float(u) for u in cp.uncertainty]
    return row


def printed_pole(z) -> list[str] | None:
    """``[sigma, omega]`` of a seed pole as the seed printed them, or None."""
    return None if z is None else [printed(v) for v in z]


def seed_row(seed: dict | None) -> dict | None:
    """A seed critical-pole row in our keys, its values as printed (``printed``), and the
    row's own ``(f, Re D, a, b)`` put through eq. ``damping`` (``z_o_by_eq_damping``; with
    the sign of ``b`` reversed, ``z_o_by_eq_damping_b_reversed``): the check of
    ``apsam/critical_pole/estimate.py``'s docstring, recomputed here."""
    from apsam.critical_pole.estimate import damping_zero

    if seed is None:
        return None
    w = 2.0 * math.pi * float(seed["f_Hz"])
    re_d, a, b = float(seed["Re_D"]), float(seed["a"]), float(seed["b"])
    z = damping_zero(w, re_d, a, b)
    z_rev = damping_zero(w, re_d, a, -b)
    return {"f_hz": float(seed["f_Hz"]), "re_d": re_d, "a": a, "b": b,
            "z_o": [float(v) for v in seed["z_o"]],
            "printed": {"f_hz": printed(seed["f_Hz"]), "re_d": printed(seed["Re_D"]),
                        "a": printed(seed["a"]), "b": printed(seed["b"]),
                        "z_o": printed_pole(seed["z_o"])},
            "z_o_by_eq_damping": pair(complex(z)),
            "z_o_by_eq_damping_b_reversed": pair(complex(z_rev))}


def assessment_summary(a) -> dict:
    """Verdict numbers of an Assessment (JSON)."""
    return {"stable": bool(a.stable),
            "rhp_zeros": None if a.rhp_zeros is None else int(a.rhp_zeros),
            "resolved": bool(a.resolved), "n_points": len(a.freq_hz),
            "n_crossings": len(a.crossings),
            "levels": [int(c.level) for c in a.crossings],
            "stable_region": [int(a.stable_region[0]), int(a.stable_region[1])],
            "gnc_rhp_zeros": None if a.gnc is None else int(a.gnc.rhp_zeros),
            "seed_rule_stable": a.extra.get("seed_rule_stable"),
            "end_degree": a.extra.get("end_degree"),
            "warnings": list(a.warnings),
            "unresolved_reasons": [u.reason if "Hz" in u.reason else
                                   f"{u.reason} ({u.fmin_hz:g} to {u.fmax_hz:g} Hz)"
                                   for u in a.unresolved]}


def quiet_assess(y, grid, **kw):
    """:func:`apsam.assess.assess` without its RuntimeWarnings."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return assess(y, grid, **kw)


def assessed_pole(a, f1_hz: float, branch: str, eig: complex) -> dict:
    """The assessment ``a``'s critical pole on ``branch`` with its 1-sigma uncertainty
    (``uncertainty`` ``[u_sigma, u_omega]``, 1/s and rad/s, from the per-point error bars
    when the data have them: ``noise`` says which noise model the assessment used), its
    verdict and its error against the eigenvalue ``eig`` (JSON)."""
    cp = a.critical_pole
    z = None if cp is None else on_branch(cp.zero, f1_hz, branch)
    u = None if cp is None or cp.uncertainty is None else [float(v) for v in cp.uncertainty]
    return {"z_o": pair(z), "uncertainty": u, "stable": bool(a.stable),
            "resolved": bool(a.resolved), "noise": (a.extra.get("noise") or {}).get("model"),
            "error": None if z is None else [abs(z.real - eig.real), abs(z.imag - eig.imag)]}


def versus_finest(rows: list[dict], key: str = "assessed") -> None:
    """Add ``vs_finest`` to each row's ``rows[i][key]`` pole: its difference from the pole of
    the finest interval (the smallest ``step_hz`` whose pole has bars), ``d`` =
    ``[d sigma, d omega]`` (1/s, rad/s), the combined bar ``u = sqrt(u_row^2 + u_finest^2)``
    per part and ``real`` = ``[|d sigma| > u_sigma, |d omega| > u_omega]``.

    The coarser plans are subsets of the finest sweep, so their errors are positively
    correlated and the root-sum-of-squares bar overstates the difference's own: a
    difference called real is larger than the bars (never a noise artefact called real);
    one within them may still be real. ``vs_finest`` is ``{"finest": True}`` on the finest
    row and None where a pole or its bars are missing."""
    with_bars = [r for r in rows if r[key]["z_o"] is not None and r[key]["uncertainty"]
                 is not None and all(math.isfinite(v) for v in r[key]["uncertainty"])]
    if not with_bars:
        for r in rows:
            r[key]["vs_finest"] = None
        return
    fine = min(with_bars, key=lambda r: r["step_hz"])
    zf, uf = fine[key]["z_o"], fine[key]["uncertainty"]
    for r in rows:
        p = r[key]
        if r is fine:
            p["vs_finest"] = {"finest": True, "step_hz": float(fine["step_hz"])}
        elif any(r is w for w in with_bars):
            d = [p["z_o"][k] - zf[k] for k in (0, 1)]
            u = [math.hypot(p["uncertainty"][k], uf[k]) for k in (0, 1)]
            p["vs_finest"] = {"finest": False, "step_hz": float(fine["step_hz"]), "d": d,
                              "u": u, "real": [bool(abs(d[k]) > u[k]) for k in (0, 1)]}
        else:
            p["vs_finest"] = None


def estimate(y, grid, estimator: str, form: str = "admittance"):
    """The critical pole by ``estimator`` (:mod:`apsam.critical_pole.estimate`), None if it
    fails."""
    from apsam.critical_pole.estimate import estimate_critical_pole

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            return estimate_critical_pole(y, grid, form=form, estimator=estimator)
        except (InputError, np.linalg.LinAlgError, ValueError):
            return None


__all__ = ["assessed_pole", "assessment_summary", "eigen_zero", "estimate", "mean_abs_errors",
           "pair", "pole_row", "printed_pole", "quiet_assess", "seed_row", "subsample_dense",
           "versus_finest"]
