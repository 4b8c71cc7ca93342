"""Sections 1 and 3-8 of ``apsam reproduce`` (:mod:`apsam.app.reproduce.seed_study`; section 2 is
:mod:`apsam.app.reproduce.burden`).

Each ``sectionN(r, tables, art)`` takes the :class:`~apsam.app.reproduce.cases.Runner`
(sweeps shared between sections by their :class:`~apsam.app.reproduce.cases.CaseKey`), the
seed's tables (or None) and the artifacts dict it adds its assessments, responses and
validation runs to, keyed by case; it returns the section's JSON-ready numbers. Each
comparison puts ours and the eigenvalue on the branch every command reports
(:func:`apsam.app.branches.reported_branch`, the convention of :mod:`apsam.critical_pole.branch`).
"""

from __future__ import annotations

import dataclasses

from apsam.app import models
from apsam.app.branches import branch_of, on_branch, reported_branch
from apsam.app.reproduce import calibrated as cal
from apsam.app.reproduce.cases import (
    APPENDIX_A,
    ESTIMATOR_LABELS,
    FINE_PLAN,
    HIL_CS_UF,
    HIL_CS_UF_QUICK,
    OUR_ESTIMATOR,
    SEED_ESTIMATORS,
    SIM_KRP,
    WIND_KRP,
    WIND_SPEEDS,
    WIND_SPEEDS_QUICK,
    CaseKey,
    Runner,
    Section,
    hil_key,
    sim_key,
)
from apsam.app.reproduce.rows import (
    assessed_pole,
    assessment_summary,
    eigen_zero,
    estimate,
    mean_abs_errors,
    pair,
    pole_row,
    printed_pole,
    quiet_assess,
    seed_row,
    subsample_dense,
    versus_finest,
)
from apsam.app.reproduce.seed_tables import printed, seed_rows, seed_table
from apsam.errors import InputError


def _time_domain(r: Runner, art, key: CaseKey, base: tuple[str, list[str]], event: str,
                 f1_hz: float, branch: str) -> dict:
    """EMT event study of case ``name``: scenario ``base`` (name, overrides) with the step
    ``event``; its ringdown pole (1/s, rad/s, on ``branch`` about ``f1_hz`` Hz), window (s)
    and excitation, or ``{"error": message}`` when the study cannot be run or fitted."""
    from ..validation.event_study import run_validation

    try:
        v = run_validation(r.scenario(*base), events=[event])
        art["validations"][key] = v
        return {"ringdown": pair(on_branch(complex(v.ringdown.pole.real,
                                                   v.ringdown.pole.imag), f1_hz, branch)),
                "window_s": [float(w) for w in v.ringdown.window],
                "excitation": v.excitation.label, "diverged": bool(v.diverged)}
    except InputError as exc:
        return {"error": str(exc)}


def _sim_plan(quick: bool):
    return "seed" if quick else FINE_PLAN


def section1(r: Runner, tables, art) -> dict:
    """Simulation case: DT curves, IDTA, critical poles vs tab_omega_damp_simulation and the
    eigenvalue, the Krp step in the time domain."""

    by_case = seed_rows(tables, "tab_omega_damp_simulation")
    seed_td = seed_table(tables, "simulation_time_domain_poles") or {}
    out = {"cases": []}
    for krp in SIM_KRP:
        sc = r.scenario("paper-sim", [f"rsc.kp={krp}"])
        key = sim_key(krp)
        y_fine = r.sweep(key, sc, _sim_plan(r.config.quick))
        y = subsample_dense(y_fine, 1.0)
        grid = models.grid_impedance(sc)
        a = quiet_assess(y, grid)
        f1 = y.f1_hz
        seed = by_case.get(str(krp))
        branch = reported_branch(sc)
        eig = on_branch(eigen_zero(sc), f1, branch)
        art["assessments"][key] = a
        art["responses"][key] = y
        ours = pole_row(a.critical_pole, f1, branch)
        seed_method = pole_row(estimate(y, grid, "linear"), f1, branch)
        r.step(f"time-domain Krp 0.2 -> {krp} at 0.2 s")
        td = _time_domain(r, art, key, ("paper-sim", ["rsc.kp=0.2"]), f"rsc.kp={krp}@0.2",
                          f1, branch)
        out["cases"].append({
            "krp": krp, "branch": branch, "assessment": assessment_summary(a),
            "ours": ours, "seed_method_linear": seed_method, "eigen": pair(eig),
            "seed": seed_row(seed),
            "seed_time_domain": printed_pole(seed_td.get(f"Krp_{krp}")),
            "time_domain": td,
            "sweep_points": len(y), "sweep_failed": len(y_fine.meta.get("failed", [])),
            "calibrated": cal.sim_case(r, krp, f1, branch)})
    return out


def section3(r: Runner, tables, art) -> dict:
    """HIL-like case: IDTA and critical poles vs tab_omega_damp, the Cs step."""

    by_case = seed_rows(tables, "tab_omega_damp")
    seed_wave = seed_table(tables, "experiment_waveform_poles") or {}
    out = {"cases": []}
    cs_list = HIL_CS_UF_QUICK if r.config.quick else HIL_CS_UF
    for cs in cs_list:
        sc = r.scenario("paper-hil", [f"grid.cs={cs * 1e-6!r}"])
        key = hil_key(cs)
        y = r.sweep(key, sc, "seed")
        grid = models.grid_impedance(sc)
        a = quiet_assess(y, grid)
        f1 = y.f1_hz
        seed = by_case.get(str(int(cs)))
        branch = reported_branch(sc)
        art["assessments"][key] = a
        art["responses"][key] = y
        td = None
        if cs != 1000.0:
            r.step(f"time-domain Cs 1000 -> {cs:g} uF at 0.8 s")
            td = _time_domain(r, art, key, ("paper-hil", ["grid.cs=0.001"]),
                              f"grid.cs={cs * 1e-6!r}@0.8", f1, branch)
        out["cases"].append({
            "cs_uf": cs, "branch": branch, "assessment": assessment_summary(a),
            "ours": pole_row(a.critical_pole, f1, branch),
            "seed_method_linear": pole_row(estimate(y, grid, "linear"), f1, branch),
            "eigen": pair(on_branch(eigen_zero(sc), f1, branch)),
            "seed": seed_row(seed),
            "seed_experiment": printed_pole(seed_wave.get(f"Cs_{int(cs)}uF")),
            "time_domain": td, "sweep_points": len(y)})
    return out


def section4(r: Runner, tables, art) -> dict:
    """Frequency-interval study: 2, 1, 0.5 Hz in the dense band, eigenvalue as reference.

    Each row: the linear and yfit estimates (as before) and ``assessed``, the assessment's
    critical pole with its bars from the sweep's per-point errors and ``vs_finest``
    (:func:`~apsam.app.reproduce.rows.versus_finest`); each case names the rig's ``checks``
    behind the bars."""

    t = seed_table(tables, "Table_f_jiange")
    seed = {}
    if t is not None:
        for row in t["rows"]:
            seed[printed(row[0]).lower()] = {"0.15": printed_pole(row[1]),
                                             "0.1": printed_pole(row[2])}
    steps = (2.0, 1.0) if r.config.quick else (2.0, 1.0, 0.5)
    out = {"steps_hz": list(steps), "all_steps_hz": [2.0, 1.0, 0.5], "cases": [],
           "seed": seed or None}
    for krp in SIM_KRP:
        sc = r.scenario("paper-sim", [f"rsc.kp={krp}"])
        y_fine = r.sweep(sim_key(krp), sc, _sim_plan(r.config.quick))
        grid = models.grid_impedance(sc)
        f1 = y_fine.f1_hz
        branch = reported_branch(sc)
        eig = on_branch(eigen_zero(sc), f1, branch)
        rows = []
        for step in steps:
            y = subsample_dense(y_fine, step)
            est = {}
            for name in ("linear", OUR_ESTIMATOR):
                cp = estimate(y, grid, name)
                z = None if cp is None else on_branch(cp.zero, f1, branch)
                est[name] = {"z_o": pair(z),
                             "error": None if z is None else [abs(z.real - eig.real),
                                                              abs(z.imag - eig.imag)]}
            # the assessment's critical pole with the bars of the sweep's own checks: the
            # per-point noise model here (the other sections keep the estimated level, the
            # default: docs/method/verdict.md, per-point noise), so that the table says which
            # of the intervals' differences the measurement itself resolves
            a = quiet_assess(y, grid, use_uncertainty=True)
            rows.append({"step_hz": step, "points": len(y), **est,
                         "assessed": assessed_pole(a, f1, branch, eig)})
        versus_finest(rows)
        out["cases"].append({"krp": krp, "eigen": pair(eig), "rows": rows,
                             "checks": (y_fine.meta.get("uncertainty") or {}).get("checks")})
    return out


def section5(r: Runner, tables, art) -> dict:
    """Frequency-response processing: the seed's three options and ours on the HIL-like
    800 and 600 uF sweeps, errors against the eigenvalue (seed: against its experiment)."""

    t = seed_table(tables, "tab_com_do")
    seed = None
    if t is not None:
        seed = {printed(row[0]).lower(): {
            "Cs_800uF": printed_pole(row[1]), "Cs_600uF": printed_pole(row[2]),
            "error_real": None if row[3] is None else printed(row[3]),
            "error_imag": None if row[4] is None else printed(row[4])} for row in t["rows"]}
    cases = []
    for cs in (800.0, 600.0):
        sc = r.scenario("paper-hil", [f"grid.cs={cs * 1e-6!r}"])
        y = r.sweep(hil_key(cs), sc, "seed")
        grid = models.grid_impedance(sc)
        f1 = y.f1_hz
        branch = reported_branch(sc)
        cases.append((cs, y, grid, f1, on_branch(eigen_zero(sc), f1, branch), branch))
    rows = []
    for name in (*SEED_ESTIMATORS, OUR_ESTIMATOR):
        zs = []
        for _cs, y, grid, f1, _eig, branch in cases:
            cp = estimate(y, grid, name)
            zs.append(None if cp is None else on_branch(cp.zero, f1, branch))
        err = mean_abs_errors(zip(zs, [c[4] for c in cases], strict=True))
        rows.append({"estimator": name, "label": ESTIMATOR_LABELS[name],
                     "Cs_800uF": pair(zs[0]), "Cs_600uF": pair(zs[1]),
                     "error_real": None if err is None else err[0],
                     "error_imag": None if err is None else err[1]})
    return {"eigen": {"Cs_800uF": pair(cases[0][4]), "Cs_600uF": pair(cases[1][4])},
            "rows": rows, "seed": seed}


def section6(r: Runner, tables, art) -> dict:
    """Appendix A: K_rp,d = 0.15, K_rp,q = 0.1 with and without the off-diagonal
    admittance."""

    sc = r.scenario("paper-sim", APPENDIX_A)
    y = r.sweep(CaseKey(Section.APPENDIX_A), sc, "seed")
    grid = models.grid_impedance(sc)
    f1 = y.f1_hz
    diag = y.matrix.copy()
    diag[:, 0, 1] = 0.0
    diag[:, 1, 0] = 0.0
    y_diag = y.replace(matrix=diag)
    rows_seed = seed_rows(tables, "mis_cri_z")
    # the seed numbers its situations (1: with, 2: without the off-diagonal admittance)
    situations = (seed_table(tables, "mis_cri_z") or {}).get("situations")
    if situations:
        rows_seed = {situations[k].lower(): v for k, v in rows_seed.items() if k in situations}
    branch = reported_branch(sc)
    out = {"overrides": list(APPENDIX_A), "eigen": pair(on_branch(eigen_zero(sc), f1, branch)),
           "cases": []}
    for key, resp, seed_key in (("with", y, "with off-diagonal admittance"),
                                ("without", y_diag, "without off-diagonal admittance")):
        a = quiet_assess(resp, grid)
        art["assessments"][CaseKey(Section.APPENDIX_A, variant=key)] = a
        seed = rows_seed.get(seed_key)
        out["cases"].append({
            "situation": f"{key} off-diagonal admittance",
            "assessment": assessment_summary(a),
            "ours": pole_row(a.critical_pole, f1, branch),
            "seed": seed_row(seed)})
    out["calibrated"] = cal.appendix_a(r, f1)
    return out


def _impedance_own_curve(y, grid, imp, f1: float, branch: str) -> dict:
    """The impedance form read on its own curve ``det(I + Z_DFIG Y_grid)``: its critical
    pole by the yfit and linear estimators (anchored on that curve), its own winding (RHP
    zeros minus the RHP poles of Z_DFIG, seed eq. ``im_ad_eq``) and the seed's
    last-crossing rule on it."""
    from apsam.verdict.rules import path_count

    _, wind = path_count(imp.freq_hz, imp.d, f1)
    return {"yfit": pole_row(estimate(y, grid, OUR_ESTIMATOR, "impedance"), f1, branch),
            "linear": pole_row(estimate(y, grid, "linear", "impedance"), f1, branch),
            "winding": None if wind.rhp_zeros is None else int(wind.rhp_zeros),
            "seed_rule_stable": imp.extra.get("seed_rule_stable")}


def section7(r: Runner, tables, art) -> dict:
    """Appendix B: admittance form det(I + Z_grid Y_DFIG) vs impedance form
    det(I + Z_DFIG Y_grid) on the simulation case."""

    by_case = seed_rows(tables, "imp_cri_z")
    by_adm = seed_rows(tables, "tab_omega_damp_simulation")
    out = {"cases": []}
    for krp in SIM_KRP:
        sc = r.scenario("paper-sim", [f"rsc.kp={krp}"])
        y = subsample_dense(r.sweep(sim_key(krp), sc, _sim_plan(r.config.quick)), 1.0)
        grid = models.grid_impedance(sc)
        f1 = y.f1_hz
        branch = reported_branch(sc)
        adm = art["assessments"].get(sim_key(krp)) or quiet_assess(y, grid)
        imp = quiet_assess(y, grid, form="impedance")
        art["assessments"][CaseKey(Section.FORM, krp, "admittance")] = adm
        art["assessments"][CaseKey(Section.FORM, krp, "impedance")] = imp
        out["cases"].append({
            "krp": krp, "branch": branch, "eigen": pair(on_branch(eigen_zero(sc), f1, branch)),
            "admittance": {"assessment": assessment_summary(adm),
                           "ours": pole_row(adm.critical_pole, f1, branch)},
            "impedance": {"assessment": assessment_summary(imp),
                          "own_curve": _impedance_own_curve(y, grid, imp, f1, branch)},
            "seed_impedance": seed_row(by_case.get(str(krp))),
            "seed_admittance": seed_row(by_adm.get(str(krp)))})
    return out


def section8(r: Runner, tables, art) -> dict:
    """Wind-speed study: MPPT operating points (dfig.wind), IDTA and critical pole each."""
    from emt.devices.dfig.wind import Turbine, mppt_operating_point, optimum_tsr

    seed = seed_table(tables, "fig_dif_Vw1_wind_speeds")
    speeds = WIND_SPEEDS_QUICK if r.config.quick else WIND_SPEEDS
    lam, cpm = optimum_tsr(0.0)
    turbine = Turbine()
    out = {"krp": WIND_KRP, "turbine": dataclasses.asdict(turbine), "tsr_opt": lam,
           "cp_max": cpm, "cases": []}
    for v in speeds:
        wop = mppt_operating_point(v, turbine)
        sc = r.scenario("paper-sim", [f"rsc.kp={WIND_KRP}", *wop.overrides()])
        key = CaseKey(Section.WIND, v)
        y = r.sweep(key, sc, "seed")
        a = quiet_assess(y, models.grid_impedance(sc))
        art["assessments"][key] = a
        eig = eigen_zero(sc)
        cp = a.critical_pole
        branch = "f1+fd" if cp is None else branch_of(cp.imag, y.f1_hz)
        out["cases"].append({
            "wind_m_s": v, "operating_point": wop.to_json(),
            "assessment": assessment_summary(a),
            "ours": pole_row(cp, y.f1_hz, branch),
            "eigen": pair(on_branch(eig, y.f1_hz, branch)),
            "seed_verdict": None if seed is None else seed["verdicts"].get(f"{v:g}"),
            "calibrated": cal.wind_case(r, v, [f"rsc.kp={WIND_KRP}", *wop.overrides()],
                                        y.f1_hz, branch)})
    return out
