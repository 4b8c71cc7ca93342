"""Markdown report, figures and ``results.json`` of a reproduced study
(:mod:`apsam.app.reproduce`; the figures: :mod:`apsam.app.report_figures`).

Every number printed in ``report.md`` is formatted from ``Study.results`` (the content of
``results.json``); the only other source is the seed's tables, read at run time and cited
as the seed's values. The prose states the reasons for differences; where a reason depends
on a number, the number is taken from the results, never typed in.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from apsam.app.report_figures import figure_key, make_figures
from apsam.app.reproduce_cases import CaseKey, Section, hil_key, sim_key
from apsam.errors import InputError

REPORT_NAME = "report.md"
RESULTS_NAME = "results.json"


# --------------------------------------------------------------------------------------------
# Formatting
# --------------------------------------------------------------------------------------------


def fnum(x, digits: int = 4) -> str:
    """A number with ``digits`` significant digits, ``-`` for None/NaN."""
    if x is None:
        return "-"
    x = float(x)
    if not math.isfinite(x):
        return "-"
    return f"{x:.{digits}g}"


def fpole(z, digits: int = 5) -> str:
    """``sigma + j omega`` from ``[sigma, omega]`` (None -> ``-``)."""
    if z is None:
        return "-"
    s, w = float(z[0]), float(z[1])
    sign = "+" if w >= 0 else "-"
    return f"{s:.{max(digits - 2, 3)}g} {sign} j{abs(w):.{digits}g}"


def table(header, rows) -> list[str]:
    """A markdown table."""
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return [*out, ""]


def verdict(a: dict | None) -> str:
    if a is None:
        return "-"
    v = "stable" if a["stable"] else "unstable"
    if not a["resolved"]:
        v += " (not resolved)"
    v = f"{v}, {a['rhp_zeros']} RHP zero(s)"
    rule = a.get("seed_rule_stable")
    if rule is not None and rule != a["stable"] and a["resolved"]:
        # the seed's rule reads the last crossing only; the phase of D before the first and
        # after the last crossing and on the closing arc complete the count (apsam.idta)
        v += (f"; the seed's last-crossing rule alone says {'stable' if rule else 'unstable'}"
              " (it ignores the phase of D outside the first and last crossings and on the "
              f"closing arc, D ~ s^{a.get('end_degree')}; see apsam/idta.py)")
    return v


def _short_verdict(a: dict | None) -> str:
    return "-" if a is None else ("stable" if a["stable"] else "unstable")


def _side_by_side(rows, seed_header: str) -> list[str]:
    """Literal beside calibrated beside the seed: ``rows`` of ``(case, literal entry,
    calibrated entry or None, seed pole [sigma, omega] or verdict text)``; nothing when no
    calibrated entry exists (apsam.app.reproduce_calibrated)."""
    if not any(cal for _, _, cal, _ in rows):
        return []
    body = []
    for label, lit, cal, seed in rows:
        cal = cal or {}
        body.append([label, fpole(lit.get("eigen")), fpole((lit.get("ours") or {}).get("z_o")),
                     _short_verdict(lit.get("assessment")), fpole(cal.get("eigen")),
                     fpole((cal.get("ours") or {}).get("z_o")),
                     _short_verdict(cal.get("assessment")),
                     seed if isinstance(seed, str) else fpole(seed)])
    head = ["case", "literal eigenvalue", "literal APSAM", "literal verdict",
            "calibrated eigenvalue", "calibrated APSAM", "calibrated verdict", seed_header]
    return ["**Literal beside calibrated.** `paper-sim-calibrated` is `paper-sim` with the "
            "values the seed does not give and the rotor-side gain base fitted to the seed's "
            "reference modes (Table_f_jiange, Krp 0.15 and 0.1) by `apsam calibrate`; its "
            "sweeps settle 4 s (a slow DC-link device mode). Eigenvalue, APSAM on the sweep "
            "and APSAM's verdict of each:", "", *table(head, body)]


def _row(label, r):
    if r is None:
        return [label, "-", "-", "-", "-", "-"]
    return [label, fnum(r["f_hz"], 5), fnum(r["re_d"]), fnum(r["a"]), fnum(r["b"]),
            fpole(r["z_o"])]


def _seed_rows(label, r) -> list[list[str]]:
    """The seed's printed row and the same row's (f, Re D, a, b) through eq. damping."""
    rows = [_row(label, r)]
    if r is not None and r.get("z_o_by_eq_damping") is not None:
        rows.append([f"{label.split(':')[0]}: seed's (f, Re D, a, b) through eq. damping",
                     "", "", "", "", fpole(r["z_o_by_eq_damping"])])
    return rows


def _seed_check(cases, key="seed") -> str:
    """Which seed rows satisfy their own eq. damping (sigma to 2 % or 0.002 1/s)."""
    bad = []
    for c in cases:
        r = c.get(key)
        if r is None or r.get("z_o_by_eq_damping") is None:
            continue
        s_p, s_e = r["z_o"][0], r["z_o_by_eq_damping"][0]
        if abs(s_p - s_e) > max(0.02 * abs(s_e), 2e-3):
            bad.append(f"{fpole(r['z_o'])} (eq. damping: {fpole(r['z_o_by_eq_damping'])})")
    if not bad:
        return ("Every seed row here satisfies the seed's own eq. damping to 2 % in sigma.")
    return ("Seed rows whose printed sigma does not follow from their own (f, Re D, a, b) by "
            "eq. damping (to 2 %): " + "; ".join(bad) + ".")


def _seed_missing(res) -> bool:
    return res["meta"]["seed_tables"] is None


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------


def _img(figs, case: CaseKey, kind: str, caption: str) -> list[str]:
    key = figure_key(case, kind)
    return [f"![{caption}]({figs[key]})", ""] if key in figs else []


def _s1(res, figs) -> list[str]:
    s = res["s1"]
    out = ["## 1. Simulation case (`paper-sim`, Krp = 0.15 and 0.1)", "",
           "Our sweep of our EMT model (1 Hz in (0, 100) Hz) is assessed on the scenario's "
           "series R-L grid. Critical poles are stationary-frame `sigma + j omega` (1/s, "
           "rad/s) on the seed's branch; `f, Re D, a, b` are the estimator's anchor "
           "(seed eq. `cal_a_b`).", ""]
    rows = []
    for c in s["cases"]:
        k = c["krp"]
        rows += _seed_rows(f"Krp {k}: seed (tab_omega_damp_simulation)", c["seed"])
        rows.append(_row(f"Krp {k}: ours, seed's method (linear)", c["seed_method_linear"]))
        rows.append(_row(f"Krp {k}: ours, yfit estimator", c["ours"]))
        rows.append([f"Krp {k}: eigenvalue of our model", "", "", "", "", fpole(c["eigen"])])
    out += table(["case", "f (Hz)", "Re D", "a", "b", "z_o"], rows)
    out += table(["Krp", "our verdict (IDTA)", "IDTA levels", "GNC RHP zeros",
                  "seed time domain", "our ringdown", "sweep points"],
                 [[c["krp"], verdict(c["assessment"]),
                   " ".join(str(v) for v in c["assessment"]["levels"]),
                   c["assessment"]["gnc_rhp_zeros"], fpole(c["seed_time_domain"]),
                   fpole((c["time_domain"] or {}).get("ringdown")), c["sweep_points"]]
                  for c in s["cases"]])
    out += _side_by_side([(f"Krp {c['krp']}", c, c.get("calibrated"),
                           c["seed"] and c["seed"]["z_o"]) for c in s["cases"]],
                         "seed (tab_omega_damp_simulation)")
    out += table(["Krp", "seed time domain", "literal ringdown", "calibrated ringdown"],
                 [[c["krp"], fpole(c["seed_time_domain"]),
                   fpole((c["time_domain"] or {}).get("ringdown")),
                   fpole(((c.get("calibrated") or {}).get("time_domain") or {}).get("ringdown"))]
                  for c in s["cases"] if c.get("calibrated")])
    agree = [c for c in s["cases"] if c["seed"] is not None
             and (c["seed"]["z_o"][0] < 0) == c["assessment"]["stable"]]
    c0 = s["cases"][0]
    out += ["**Why ours differ from the seed.** Our verdict agrees with the seed's sign of "
            f"sigma in {len(agree)} of {len(s['cases'])} cases, and our sweep-based poles "
            "are compared with our own eigenvalue and ringdown above. The model is not the "
            "seed's PSCAD model: the assumptions the seed leaves open (gain units, PLL "
            "units, the GSC feed-forward filter, DC link, power level; scenario notes "
            "`gains`, `pll`, `feed_forward`, `dc_link`, `power_level` below) put our "
            f"critical mode at {fnum(c0['eigen'][1] / (2 * math.pi), 4)} Hz instead of the "
            f"seed's {fnum(c0['seed']['z_o'][1] / (2 * math.pi), 4) if c0['seed'] else '-'}"
            " Hz and move its damping. " + _seed_check(s["cases"]) + " The "
            "seed's method anchors at the least-|D| sample, which may be the mirror branch "
            "(`2 f1 - f`); its zero is shown on the seed's branch.", ""]
    for c in s["cases"]:
        key = sim_key(c["krp"])
        out += _img(figs, key, "dt", f"DT curves, Krp {c['krp']}")
        out += _img(figs, key, "traj", f"D trajectory, Krp {c['krp']}")
        out += _img(figs, key, "idta", f"IDTA, Krp {c['krp']}")
        out += _img(figs, key, "td", f"phase-A current, Krp step to {c['krp']}")
        out += _img(figs, key, "gnc", f"GNC eigenloci, Krp {c['krp']}")
    return out


def _s2(res, figs) -> list[str]:
    s = res["s2"]
    out = ["## 2. APSAM vs GNC computational burden", "",
           f"{s['points']} frequency points over (-1000, 1000) Hz, {s['data']}; best of "
           f"{s['repeat']} (timeit), peak memory traced by tracemalloc; machine: "
           f"{s['machine']}.", ""]
    out += table(["method", "time (ms)", "peak memory (MiB)", "RHP zeros"],
                 [["APSAM (D, crossings, IDTA, winding)", fnum(s["apsam"]["time_ms"]),
                   fnum(s["apsam"]["peak_mib"]), s["apsam"]["rhp_zeros"]],
                  ["GNC (eigenloci, tracking, encirclements)", fnum(s["gnc"]["time_ms"]),
                   fnum(s["gnc"]["peak_mib"]), s["gnc"]["rhp_zeros"]]])
    out += [f"GNC / APSAM: time {fnum(s['ratio_time'], 3)}, memory "
            f"{fnum(s['ratio_memory'], 3)}. Seed: "
            f"{s['seed'] or 'unavailable'}.", ""]
    return out


def _s3(res, figs) -> list[str]:
    s = res["s3"]
    out = ["## 3. HIL-like case (`paper-hil`, series capacitor Cs)", "",
           "The seed's RTDS/HIL controller is a black box: `paper-hil` stands in for it with "
           "the control of `paper-sim` (scenario notes `controller`, `line`, `capacitor`).", ""]
    rows = []
    for c in s["cases"]:
        cs = fnum(c["cs_uf"])
        rows += _seed_rows(f"{cs} uF: seed (tab_omega_damp)", c["seed"])
        rows.append(_row(f"{cs} uF: ours, seed's method (linear)", c["seed_method_linear"]))
        rows.append(_row(f"{cs} uF: ours, yfit", c["ours"]))
        rows.append([f"{cs} uF: eigenvalue of our model", "", "", "", "", fpole(c["eigen"])])
    out += table(["case", "f (Hz)", "Re D", "a", "b", "z_o"], rows)
    out += table(["Cs (uF)", "our verdict", "GNC RHP zeros", "seed experiment waveform",
                  "our ringdown after the Cs step"],
                 [[fnum(c["cs_uf"]), verdict(c["assessment"]),
                   c["assessment"]["gnc_rhp_zeros"], fpole(c["seed_experiment"]),
                   fpole((c["time_domain"] or {}).get("ringdown"))] for c in s["cases"]])
    out += ["**Why ours differ.** The line and its X/R are inferred (scenario note `line`: "
            "the critical sigma is very sensitive to X/R), so the margins differ from the "
            "seed's; compare the trend (less Cs, less damping) and the verdicts. "
            + _seed_check(s["cases"]) + " The seed's HIL omegas follow from its rows only "
            "with the opposite sign of `b` in the omega correction (`apsam/critical_pole.py`"
            "; compare the rows above). A \"not resolved\" verdict "
            "repeats the assessment's own warning (e.g. the GNC count differs from the D "
            "winding next to the capacitor's axis poles).", ""]
    out += _img(figs, CaseKey(Section.HIL), "idta", "IDTA, HIL-like case")
    for c in s["cases"]:
        out += _img(figs, hil_key(c["cs_uf"]), "td", f"phase-A current, Cs step to "
                    f"{c['cs_uf']:g} uF")
    return out


def _s4(res, figs) -> list[str]:
    s = res["s4"]
    out = ["## 4. Frequency-interval study", "",
           "Sweep intervals inside (0, 100) Hz; coarser plans are subsets of the finest sweep "
           "(the same injections). Reference: our eigenvalue (the seed had only a finer "
           "sweep as its reference).", ""]
    rows = []
    seed = s.get("seed") or {}
    for c in s["cases"]:
        k = str(c["krp"])
        for row in c["rows"]:
            sd = seed.get(fnum(row["step_hz"]), {})
            rows.append([k, fnum(row["step_hz"]), row["points"],
                         fpole(sd.get(k) if sd else None), fpole(row["linear"]["z_o"]),
                         fpole(row["yfit"]["z_o"]),
                         fnum(row["linear"]["error"] and row["linear"]["error"][0], 3),
                         fnum(row["yfit"]["error"] and row["yfit"]["error"][0], 3)])
        ref = seed.get("reference", {})
        rows.append([k, "reference", "", fpole(ref.get(k) if ref else None),
                     "eigenvalue:", fpole(c["eigen"]), "", ""])
    out += table(["Krp", "interval (Hz)", "points", "seed (Table_f_jiange)",
                  "ours, linear", "ours, yfit", "|d sigma| linear", "|d sigma| yfit"], rows)
    out += ["The seed's method (eq. `damping` at one axis point) degrades with the interval "
            "because D is far from linear over a sample interval next to a lightly damped "
            "device pole; the local rational fit holds that pole and stays close to the "
            "eigenvalue at every interval. In quick mode the 0.5 Hz row is not run.", ""]
    return out


def _s5(res, figs) -> list[str]:
    s = res["s5"]
    seed = s.get("seed") or {}
    out = ["## 5. Frequency-response processing", "",
           "Critical poles of the HIL-like case at 800 and 600 uF (1 Hz sweep, 0.1 Hz "
           "resampling), errors = mean |error| over the two cases (the seed's definition); "
           "ours against our eigenvalue, the seed's against its experiment waveform.", ""]
    rows = []
    for r in s["rows"]:
        sd = seed.get(r["label"], {})
        rows.append([r["label"], fpole(r["Cs_800uF"]), fpole(r["Cs_600uF"]),
                     fnum(r["error_real"], 3), fnum(r["error_imag"], 3),
                     fpole(sd.get("Cs_800uF")), fpole(sd.get("Cs_600uF")),
                     fnum(sd.get("error_real"), 3), fnum(sd.get("error_imag"), 3)])
    ex = seed.get("experimental data", {})
    rows.append(["reference (ours: eigenvalue; seed: experiment)",
                 fpole(s["eigen"]["Cs_800uF"]), fpole(s["eigen"]["Cs_600uF"]), "", "",
                 fpole(ex.get("Cs_800uF")), fpole(ex.get("Cs_600uF")), "", ""])
    out += table(["method", "ours 800 uF", "ours 600 uF", "err re", "err im", "seed 800 uF",
                  "seed 600 uF", "seed err re", "seed err im"], rows)
    out += ["The seed's errors include the mismatch between its HIL plant and its experiment "
            "(and the sign issue of `b`), ours only the estimator's error on a noiseless "
            "sweep, so the magnitudes are not comparable; the ranking of the three seed "
            "options is what can be compared.", ""]
    return out


def _s6(res, figs) -> list[str]:
    s = res["s6"]
    out = ["## 6. Appendix A: the off-diagonal admittance (K_rp,d = 0.15, K_rp,q = 0.1)", "",
           "The same sweep assessed as measured and with `Y12 = Y21 = 0`. Eigenvalue of "
           f"our model: {fpole(s['eigen'])}.", ""]
    rows = []
    for c in s["cases"]:
        rows += _seed_rows(f"{c['situation']}: seed (mis_cri_z)", c["seed"])
        rows.append(_row(f"{c['situation']}: ours", c["ours"]) )
    out += table(["case", "f (Hz)", "Re D", "a", "b", "z_o"], rows)
    out += table(["situation", "our verdict"],
                 [[c["situation"], verdict(c["assessment"])] for c in s["cases"]])
    cal = s.get("calibrated") or {"cases": [None] * len(s["cases"])}
    out += _side_by_side([(c["situation"], {**c, "eigen": s["eigen"]},
                           k and {**k, "eigen": cal.get("eigen")},
                           c["seed"] and c["seed"]["z_o"])
                          for c, k in zip(s["cases"], cal["cases"], strict=True)],
                         "seed (mis_cri_z)")
    ours = {c["situation"].split()[0]: c for c in s["cases"]}
    flip = ours["with"]["assessment"]["stable"] != ours["without"]["assessment"]["stable"]
    zw, zo = (ours[k]["ours"] and ours[k]["ours"]["z_o"] for k in ("with", "without"))
    shift = "-" if zw is None or zo is None else fnum(zo[0] - zw[0], 3)
    out += ["In the seed the full model is (barely) unstable and the diagonal-only one "
            "stable: leaving out the coupling misjudges the system. In ours, dropping "
            f"`Y12, Y21` shifts sigma of the critical pole by {shift} 1/s and the verdict "
            f"{'flips' if flip else 'does not flip'}. Our Appendix A system has a different "
            "margin from the seed's (the model differences of section 1), so the direction "
            "of the misjudgment need not match; the point of the appendix, that the "
            "off-diagonal terms can decide the verdict, is tested on our numbers here.", ""]
    out += _img(figs, CaseKey(Section.APPENDIX_A, variant="with"), "idta",
                "IDTA with the off-diagonal admittance")
    out += _img(figs, CaseKey(Section.APPENDIX_A, variant="without"), "idta",
                "IDTA without the off-diagonal admittance")
    return out


def _s7(res, figs) -> list[str]:
    s = res["s7"]
    out = ["## 7. Appendix B: admittance vs impedance form", "",
           "`det(I + Z_grid Y_DFIG)` vs `det(I + Z_DFIG Y_grid)` on the same sweep.", ""]
    rows = []
    for c in s["cases"]:
        k = c["krp"]
        rows += _seed_rows(f"Krp {k}: seed, impedance form (imp_cri_z)",
                           c["seed_impedance"])
        rows.append(_row(f"Krp {k}: ours, admittance form", c["admittance"]["ours"]))
        rows.append(_row(f"Krp {k}: ours, impedance form", c["impedance"]["ours"]))
        rows.append(_row(f"Krp {k}: ours, impedance form, linear",
                         c["impedance"]["seed_method_linear"]))
        rows.append([f"Krp {k}: eigenvalue", "", "", "", "", fpole(c["eigen"])])
    out += table(["case", "f (Hz)", "Re D", "a", "b", "z_o"], rows)
    out += [_seed_check(s["cases"], "seed_impedance"), ""]
    out += table(["Krp", "verdict, admittance form", "verdict, impedance form"],
                 [[c["krp"], verdict(c["admittance"]["assessment"]),
                   verdict(c["impedance"]["assessment"])] for c in s["cases"]])
    out += ["The critical zero is the same in both forms (as the seed finds). The RHP-zero "
            "count is not always: `det(I + Z_DFIG Y_grid) = det(Y_DFIG + Y_grid) / "
            "det(Y_DFIG)`, so RHP zeros of `det Y_DFIG` become RHP poles of the impedance-form "
            "D; the seed's eq. `im_ad_eq` equates the zero-minus-pole counts, which is the "
            "number of closed-loop RHP poles only when Y_DFIG has no RHP zeros. Our "
            "assessment therefore counts the impedance form on `det(Y_DFIG + Y_grid)` (the "
            "same path) and says how many RHP poles of `Z_DFIG` it added back:", ""]
    for c in s["cases"]:
        notes = [w for w in c["impedance"]["assessment"].get("warnings", [])
                 if "Z_DFIG" in w] or ["no correction was needed"]
        out += [f"- Krp {c['krp']}: " + " ".join(notes)]
    out += [""]
    for c in s["cases"]:
        out += _img(figs, CaseKey(Section.FORM, c["krp"], "impedance"), "idta",
                    f"IDTA, impedance form, Krp "
                    f"{c['krp']}")
    return out


def _s8(res, figs) -> list[str]:
    s = res["s8"]
    t = s["turbine"]
    out = ["## 8. Wind-speed study", "",
           "Operating points from `emt/devices/dfig/wind.py`: Heier's Cp(lambda, beta) curve "
           f"(lambda_opt = {fnum(s['tsr_opt'])}, Cp_max = {fnum(s['cp_max'])}), MPPT speed "
           f"proportional to wind up to {fnum(t['speed_rated_pu'])} pu at "
           f"{fnum(t['v_rated_m_s'])} m/s, clipped at {fnum(t['speed_min_pu'])} pu; "
           f"`paper-sim` at Krp = {s['krp']} (the seed does not state its Krp here).", ""]
    rows = []
    for c in s["cases"]:
        op = c["operating_point"]
        rows.append([fnum(c["wind_m_s"]), fnum(op["speed_pu"]), fnum(op["p_stator_pu"]),
                     fnum(op["cp"], 3), verdict(c["assessment"]), fpole(c["ours"] and
                                                                         c["ours"]["z_o"]),
                     fpole(c["eigen"]), c["seed_verdict"] or "-"])
    out += table(["wind (m/s)", "speed (pu)", "stator P (pu)", "Cp", "our verdict",
                  "our critical pole", "eigenvalue", "seed verdict (Fig. dif_Vw1)"], rows)
    out += _side_by_side([(f"{fnum(c['wind_m_s'])} m/s", c, c.get("calibrated"),
                           c["seed_verdict"] or "-") for c in s["cases"]],
                         "seed verdict")
    out += ["The seed gives no turbine data and no numbers for this figure, only verdicts; "
            "ours follow from the assumed turbine (emt/devices/dfig/wind.py docstring) and our "
            "model. "
            "Compare the trend: lower wind, lower power and speed, smaller margin.", ""]
    out += _img(figs, CaseKey(Section.WIND), "idta", "IDTA per wind speed")
    return out


def render(res: dict, figs: dict) -> str:
    """The report's markdown from the results (and figure file names)."""
    m = res["meta"]
    out = ["# The seed's study reproduced with apsam", "",
           "Seed: T. Zhang, Z. Hao, S. Yang, H. Ma, B. Zhang, \"An Argument-Principle Based "
           "Stability Assessment Method for Grey-Box DFIG Systems\" (sections IV, V and the "
           "appendices). Our numbers come from our own averaged EMT model (`emt`), measured "
           "by our own virtual frequency sweep (`sweep`) and assessed by `apsam`; the "
           "eigenvalues of the linearised model are the reference.", ""]
    if _seed_missing(res):
        out += ["**The seed's values are unavailable** (no seed_tables.json found; pass "
                "`--seed-tables PATH`): the seed columns are empty.", ""]
    else:
        out += [f"The seed's values are read from `{m['seed_tables']}` ({m['seed_source']}) "
                "and cited as the seed's values.", ""]
    tm = res["timing"]
    out += [f"Run: {'--quick' if m['quick'] else 'full'}, workers {m['workers']}, executor "
            f"{m['executor']}; total {fnum(tm['total_s'], 3)} s on {m['machine']}.", ""]
    for fn in (_s1, _s2, _s3, _s4, _s5, _s6, _s7, _s8):
        out += fn(res, figs)
    out += ["## Model assumptions (scenario notes)", ""]
    for name, notes in res["scenario_notes"].items():
        out += [f"**{name}**", ""] + [f"- `{k}`: {v}" for k, v in notes.items()] + [""]
    out += ["## Timing", ""]
    out += table(["section", "time (s)"], [[k, fnum(v, 3)] for k, v in
                                           tm["sections_s"].items()])
    return "\n".join(out) + "\n"


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def check_target(outdir, force: bool) -> Path:
    """The output directory; InputError if it holds a report and ``force`` is not set."""
    outdir = Path(outdir)
    if (outdir / REPORT_NAME).exists() and not force:
        raise InputError(f"{outdir / REPORT_NAME} exists (refusing to overwrite it; use "
                         "--force)")
    if outdir.exists() and not outdir.is_dir():
        raise InputError(f"{outdir}: not a directory")
    return outdir


def write_report(study, outdir, *, force: bool = False) -> dict:
    """Write ``report.md``, its PNG figures and ``results.json`` into ``outdir``.

    Returns
    -------
    dict
        ``{"report": path, "results": path, "figures": [paths]}``.
    """
    outdir = check_target(outdir, force)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{outdir}: cannot create directory ({exc.strerror or exc})") from None
    figs = make_figures(study, outdir)
    res = _jsonable(study.results)
    (outdir / RESULTS_NAME).write_text(json.dumps(res, indent=1) + "\n")
    (outdir / REPORT_NAME).write_text(render(res, figs))
    return {"report": str(outdir / REPORT_NAME), "results": str(outdir / RESULTS_NAME),
            "figures": [str(outdir / f) for f in figs.values()]}


__all__ = ["check_target", "fnum", "fpole", "make_figures", "render", "write_report"]
