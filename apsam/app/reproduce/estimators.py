"""Sections 4 and 5 of ``apsam reproduce``'s report (:mod:`apsam.app.reproduce.report`): the
estimators against the sweep interval and the seed's frequency-response processing
options. Every comparison sentence is computed from the rows beside it.
"""

from __future__ import annotations

from apsam.app.reproduce.cases import SEED_ESTIMATORS, CaseKey, Section
from apsam.app.reproduce.figures import image_lines
from apsam.app.reproduce.formatting import (
    NO_ROOT,
    NOT_IN_SEED,
    NOT_RUN_QUICK,
    fnum,
    fpole,
    no_seed,
    spole,
    table,
)


def frequency_interval(res, figs) -> list[str]:
    s, miss = res["s4"], no_seed(res)
    out = ["## 4. Frequency-interval study", "",
           "Sweep intervals inside (0, 100) Hz; coarser plans are subsets of the finest sweep "
           "(the same injections). Reference: our eigenvalue (the seed's reference is its own "
           "finer sweep). The assessed column is `apsam assess --noise-model per-point`'s "
           "critical pole (the other sections keep the default, the estimated level: "
           "docs/method/verdict.md says why) with its "
           "1-sigma error bars, propagated from the sweep's per-point bars: the rig's own "
           "checks of each point (" + _checks_text(s) + "), no model and no eigenvalue. "
           "\"vs finest\" says whether the difference from the finest interval's assessed "
           "pole is larger than the combined bars sqrt(u^2 + u_finest^2) (real) or not; the "
           "coarser plans are subsets of the finest sweep, so their errors are correlated and "
           "that bar is conservative.", ""]
    seed = s.get("seed") or {}
    run = {fnum(v) for v in s["steps_hz"]}
    rows = []
    for c in s["cases"]:
        k = str(c["krp"])
        ours = {fnum(r["step_hz"]): r for r in c["rows"]}
        for step in (fnum(v) for v in s.get("all_steps_hz", s["steps_hz"])):
            sd = (seed.get(step) or {}).get(k)
            r = ours.get(step)
            if r is None:
                rows.append([k, step, NOT_RUN_QUICK if step not in run else "", spole(sd, miss),
                             NOT_RUN_QUICK, NOT_RUN_QUICK, "", "", NOT_RUN_QUICK, ""])
                continue
            rows.append([k, step, r["points"], spole(sd, miss), fpole(r["linear"]["z_o"]),
                         fpole(r["yfit"]["z_o"]),
                         fnum(r["linear"]["error"] and r["linear"]["error"][0], 3),
                         fnum(r["yfit"]["error"] and r["yfit"]["error"][0], 3),
                         fbars(r.get("assessed")), vs_finest_text(r.get("assessed"))])
        ref = (seed.get("reference") or {}).get(k)
        rows.append([k, "reference (seed: its own; ours: the eigenvalue)", "",
                     spole(ref, miss), fpole(c["eigen"]), fpole(c["eigen"]), "", "",
                     fpole(c["eigen"]), ""])
    out += table(["Krp", "interval (Hz)", "points", "seed (Table_f_jiange)",
                  "ours, linear", "ours, yfit", "|d sigma| linear", "|d sigma| yfit",
                  "ours, assessed (sigma +- u, omega +- u)", "vs finest"], rows)
    out += [" ".join(_s4_findings(s, seed) + _bars_findings(s)), ""]
    out += image_lines(figs, CaseKey(Section.SIM), "interval",
                       "Critical pole against the sweep interval, 1-sigma bands")
    return out


def _checks_text(s) -> str:
    """The rig's checks behind the bars (from the sweeps' metadata), as text."""
    checks = sorted({ch for c in s["cases"] for ch in (c.get("checks") or [])})
    return ", ".join(checks) if checks else "none recorded: the sweep ran no checks"


def fbars(p: dict | None) -> str:
    """An assessed pole ``sigma +- u, omega +- u`` (1/s, rad/s; the pole alone without
    bars) and, when the row has it, its assessment's verdict (an unresolved verdict is
    said so: the pole is then the best reading, not a decision)."""
    if p is None or p.get("z_o") is None:
        return NO_ROOT
    (sg, om), u = p["z_o"], p.get("uncertainty")
    text = (f"{fpole(p['z_o'])} (no bars)" if u is None else
            f"{sg:.4g} +- {u[0]:.2g}, {om:.6g} +- {u[1]:.2g}")
    if "resolved" in p:
        text += (" (unresolved)" if not p["resolved"] else
                 " (stable)" if p["stable"] else " (unstable)")
    return text


def vs_finest_text(p: dict | None) -> str:
    """The "vs finest" cell of an assessed pole (:func:`~apsam.app.reproduce.rows.
    versus_finest`): ``finest``, ``real (sigma)``/``(omega)``/``(sigma, omega)``, ``within
    bars`` or ``no bars``."""
    v = None if p is None else p.get("vs_finest")
    if v is None:
        return "no bars"
    if v["finest"]:
        return "finest"
    parts = [n for n, real in zip(("sigma", "omega"), v["real"], strict=True) if real]
    return f"real ({', '.join(parts)})" if parts else "within bars"


def _bars_findings(s) -> list[str]:
    """The bars' sentences: which differences from the finest interval are real, and how
    many assessed poles have the eigenvalue within 2 u (a check of the bars, which never
    read it)."""
    real, within, inside, total = [], [], 0, 0
    for c in s["cases"]:
        for r in c["rows"]:
            p = r.get("assessed") or {}
            lab = f"Krp {c['krp']} at {fnum(r['step_hz'])} Hz"
            v = p.get("vs_finest")
            if v is not None and not v["finest"]:
                (real if any(v["real"]) else within).append(lab)
            if p.get("error") is not None and p.get("uncertainty") is not None:
                total += 1
                inside += all(e <= 2.0 * u for e, u in zip(p["error"], p["uncertainty"],
                                                           strict=True))
    if not any((r.get("assessed") or {}).get("uncertainty") for c in s["cases"]
               for r in c["rows"]):
        return ["No assessed pole has error bars (the sweeps ran without their checks)."]
    return ["Against the finest interval, the assessed pole moves by more than the bars in "
            + ("; ".join(real) if real else "no row") + ", within them in "
            + ("; ".join(within) if within else "no row") + "."
            f" The eigenvalue lies within 2 u of the assessed pole (both parts) in {inside} "
            f"of {total} rows."]


def _flips(pairs) -> list[str]:
    """The ``(label, estimate sigma, reference sigma)`` whose signs differ."""
    return [f"{lab} ({fnum(e, 3)} against {fnum(r, 3)})" for lab, e, r in pairs
            if e is not None and r is not None and (e < 0) != (r < 0)]


def _s4_findings(s, seed) -> list[str]:
    """Section 4's sentences: the sign flips (seed's and ours), the linear method's trend
    and the yfit's largest error, each computed from the table."""
    text = []
    seed_pairs = []
    for c in s["cases"]:
        k = str(c["krp"])
        ref = (seed.get("reference") or {}).get(k)
        for step in ("2", "1", "0.5"):
            sd = (seed.get(step) or {}).get(k)
            if sd is not None and ref is not None:
                seed_pairs.append((f"Krp {k} at {step} Hz", float(sd[0]), float(ref[0])))
    ours = [(f"Krp {c['krp']} at {fnum(r['step_hz'])} Hz", (r["linear"]["z_o"] or [None])[0],
             c["eigen"][0]) for c in s["cases"] for r in c["rows"]]
    ours_yfit = [(lab, (r["yfit"]["z_o"] or [None])[0], c["eigen"][0]) for c in s["cases"]
                 for r in c["rows"] for lab in [f"Krp {c['krp']} at {fnum(r['step_hz'])} Hz"]]
    sf, of, yf = _flips(seed_pairs), _flips(ours), _flips(ours_yfit)
    if seed_pairs:
        text.append("The seed's estimate has the opposite sign of sigma to its reference in "
                    + ("; ".join(sf) if sf else "no row") + ".")
        seed_2hz = [p for p in sf if " at 2 Hz" in p]
        ours_2hz = [p for p in of if " at 2 Hz" in p]
        if seed_2hz:
            text.append("The seed's 2 Hz sign flip is " + (
                "reproduced by the seed's method (linear) on our sweep: " + "; ".join(ours_2hz)
                if ours_2hz else "not reproduced: on our sweep the seed's method (linear) "
                "keeps the eigenvalue's sign of sigma at 2 Hz") + ".")
    text.append("Ours, the seed's method (linear), against the eigenvalue: sign of sigma wrong "
                "in " + ("; ".join(of) if of else "no row")
                + "; yfit: " + ("; ".join(yf) if yf else "in no row") + ".")
    worse = [c for c in s["cases"] if len(c["rows"]) > 1 and all(
        r["linear"]["error"] is not None for r in c["rows"])]
    if worse:
        grows = [c["krp"] for c in worse if c["rows"][0]["linear"]["error"][0]
                 > c["rows"][-1]["linear"]["error"][0]]
        coarse, fine = (fnum(worse[0]["rows"][k]["step_hz"]) for k in (0, -1))
        text.append(f"The linear method's |d sigma| is larger at {coarse} Hz than at {fine} "
                    f"Hz for {len(grows)} of {len(worse)} Krp.")
    errs = [r["yfit"]["error"][0] for c in s["cases"] for r in c["rows"]
            if r["yfit"]["error"] is not None]
    if errs:
        text.append(f"The yfit estimator's largest |d sigma| over the rows run is "
                    f"{fnum(max(errs), 3)} 1/s.")
    return text


def _rank(errors: dict) -> list[str]:
    """Labels ordered by error (least first); entries without an error left out."""
    return [k for k, v in sorted(errors.items(), key=lambda kv: kv[1]) if v is not None]


def response_processing(res, figs) -> list[str]:
    s, miss = res["s5"], no_seed(res)
    seed = s.get("seed") or {}
    out = ["## 5. Frequency-response processing", "",
           "Critical poles of the HIL-like case at 800 and 600 uF (1 Hz sweep, 0.1 Hz "
           "resampling), errors = mean |error| over the two cases (the seed's definition); "
           "ours against our eigenvalue, the seed's against its experiment.", ""]
    rows = []
    for r in s["rows"]:
        sd = seed.get(r["label"].lower())
        m = miss if r["estimator"] in SEED_ESTIMATORS else NOT_IN_SEED
        rows.append([r["label"], fpole(r["Cs_800uF"]), fpole(r["Cs_600uF"]),
                     fnum(r["error_real"], 3), fnum(r["error_imag"], 3),
                     spole(sd and sd["Cs_800uF"], m), spole(sd and sd["Cs_600uF"], m),
                     (sd or {}).get("error_real") or m, (sd or {}).get("error_imag") or m])
    ex = seed.get("experimental data") or {}
    rows.append(["reference (ours: eigenvalue; seed: experiment)",
                 fpole(s["eigen"]["Cs_800uF"]), fpole(s["eigen"]["Cs_600uF"]), "", "",
                 spole(ex.get("Cs_800uF"), miss), spole(ex.get("Cs_600uF"), miss), "", ""])
    out += table(["method", "ours 800 uF", "ours 600 uF", "err re", "err im", "seed 800 uF",
                  "seed 600 uF", "seed err re", "seed err im"], rows)
    caveat = ("The seed's errors are against its experiment, ours against our eigenvalue on a "
              "noiseless sweep, so the magnitudes are not compared; the rankings of the seed's "
              "three options are. ") if seed else ""
    out += [caveat + " ".join(_s5_ranking(s, seed)), ""]
    return out


def _s5_ranking(s, seed) -> list[str]:
    """The estimator rankings by the real and the imaginary error, ours and the seed's."""
    text = []
    short = {"linear": "linear", "cubic": "cubic", "lagrange": "Lagrange"}
    ours_rows = [r for r in s["rows"] if r["estimator"] in SEED_ESTIMATORS]
    for col, what in (("error_real", "sigma"), ("error_imag", "omega")):
        ours = _rank({short[r["estimator"]]: r[col] for r in ours_rows})
        line = f"By the error of {what}: ours " + " < ".join(ours)
        sd = {short[r["estimator"]]: (seed.get(r["label"].lower()) or {}).get(col)
              for r in ours_rows}
        sd = {k: float(v) for k, v in sd.items() if v is not None}
        if len(sd) == len(ours_rows):
            theirs = _rank(sd)
            line += (", the seed's " + " < ".join(theirs) + " ("
                     + ("the same order" if theirs == ours else "a different order") + ")")
        text.append(line + ".")
    return text


__all__ = ["fbars", "frequency_interval", "response_processing", "vs_finest_text"]
