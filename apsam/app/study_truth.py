"""A study point against the eigenvalues (``apsam study --truth``): the rightmost
closed-loop eigenvalue beside APSAM's verdict and critical pole, the point's outcome, and why
the two differ.

Contract: an unresolved verdict is its own outcome (:data:`UNRESOLVED`), never agreement; the
eigenvalue compared with the estimate is the stationary image of the oscillatory mode nearest
it. Used by :mod:`apsam.app.study` (which re-exports these names); the network's eigenvalues
come in the same form (:func:`apsam.app.network_study.network_truth`).
"""

from __future__ import annotations

from apsam.app.branches import BRANCHES, dq_on_branch

#: A point's ``outcome`` against the eigenvalues: an unresolved verdict is its own, never agreement.
AGREE, DISAGREE, UNRESOLVED = "agree", "disagree", "unresolved"


def _truth(scenario) -> dict:
    """The rightmost closed-loop eigenvalue (dq) and its stationary images (rad/s)."""
    import emt

    eig = emt.closed_loop_eigen(scenario)
    crit = eig.critical()
    osc = eig.critical_oscillatory()
    return {"stable": bool(eig.stable), "sigma": float(crit.eigenvalue.real),
            "osc_sigma": None if osc is None else float(osc.eigenvalue.real),
            "omega_dq": float(abs(crit.eigenvalue.imag)),
            "oscillatory": [[float(z.real), float(abs(z.imag))]
                            for z in (m.eigenvalue for m in eig.modes)
                            if abs(z.imag) > 1e-6][:6]}


def _nearest_image(truth: dict, f1_hz: float, sigma: float, omega: float):
    """Stationary image ``w1 +- w_d`` (:func:`apsam.app.branches.dq_on_branch`) of the
    oscillatory mode nearest an estimate, ``(sigma, omega)``."""
    cands = [(z.real, z.imag) for s, wd in truth["oscillatory"]
             for z in (dq_on_branch(complex(s, wd), f1_hz, b) for b in BRANCHES)]
    if not cands:
        return None
    return min(cands, key=lambda c: abs(c[0] - sigma) + abs(c[1] - omega))


def _truth_fields(rec: dict, tr: dict, f1_hz: float, cp, a) -> None:
    """Add the eigenvalue's fields of a point to ``rec`` from ``tr`` (:func:`_truth`'s
    form): the mode image nearest the estimate, the rightmost and the rightmost oscillatory
    sigma, the outcome (counted by :func:`apsam.app.study.summary`)."""
    rec["truth_stable"] = tr["stable"]
    img = _nearest_image(tr, f1_hz, cp.real, cp.imag) if cp is not None else None
    rec["truth_sigma"] = float(img[0]) if img else tr["sigma"]
    rec["truth_omega"] = float(img[1]) if img else None
    rec["truth_rightmost_sigma"] = tr["sigma"]
    # the rightmost oscillatory mode is the one the sweep can see (a real mode is a
    # zero at f1, which is never measured); is the estimate that mode?
    rec["truth_osc_sigma"] = tr["osc_sigma"]
    rec["pole_is_rightmost_oscillatory"] = bool(
        img is not None and tr["osc_sigma"] is not None
        and abs(img[0] - tr["osc_sigma"]) <= 1e-9 * max(1.0, abs(img[0])))
    rec["agree"] = None if not a.resolved else bool(a.stable == tr["stable"])  # null: neither
    rec["outcome"] = point_outcome({"resolved": a.resolved, "agree": rec["agree"]})


def point_outcome(rec: dict) -> str | None:
    """:data:`AGREE`, :data:`DISAGREE` or :data:`UNRESOLVED` of a record with truth (None
    without); a record from before ``outcome`` is read from ``resolved`` and ``agree``."""
    if "outcome" in rec or "agree" not in rec:
        return rec.get("outcome")
    return UNRESOLVED if not rec.get("resolved", True) else AGREE if rec["agree"] else DISAGREE


def explain(rec: dict) -> str:
    """Why APSAM's verdict is not the eigenvalues' (or "" when it is)."""
    from apsam.verdict.evidence import SIGNIFICANCE  # here: `apsam study` starts without it

    outcome = point_outcome(rec)
    if outcome in (None, AGREE):
        return ""
    sig, unc, tsig = rec.get("sigma"), rec.get("sigma_unc"), rec.get("truth_rightmost_sigma")
    osc = rec.get("truth_osc_sigma")
    parts = ["APSAM's verdict is not resolved (its own outcome: neither agreement nor "
             "disagreement)"] if outcome == UNRESOLVED else []
    if sig is not None and unc is not None and abs(sig) <= max(unc, 1e-12) * SIGNIFICANCE:
        parts.append(f"|sigma| = {abs(sig):.3g} 1/s is within {SIGNIFICANCE:g} x its "
                     f"uncertainty {unc:.2g} 1/s: below what the sweep resolves")
    if tsig is not None and abs(tsig) < 0.05:
        parts.append(f"the eigenvalue's |sigma| = {abs(tsig):.3g} 1/s is marginal")
    if outcome == DISAGREE and sig is not None and tsig is not None and (sig > 0) == (tsig > 0):
        parts.append("the critical pole has the eigenvalue's sign but the winding count differs")
    # an estimate to compare (truth_omega: the image nearest it; none without a pole)
    if rec.get("truth_omega") is not None and osc is not None and \
            not rec.get("pole_is_rightmost_oscillatory"):
        parts.append(f"the estimate follows another mode (sigma {rec['truth_sigma']:.3g}) "
                     f"than the rightmost oscillatory eigenvalue ({osc:.3g})")
    if not rec.get("n_points") and rec.get("convergence", "").startswith("not swept: "):
        parts.append(rec["convergence"])
    return "; ".join(parts) or "unexplained"
