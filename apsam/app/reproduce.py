"""The seed's study (sections IV, V and the appendices) rebuilt from our own EMT model.

:func:`run_study` computes every section and returns a :class:`Study`: ``results`` holds
every number the report prints (JSON-ready; written as ``results.json``), ``artifacts`` the
objects the figures are drawn from (assessments, validation runs). Nothing here plots or
writes markdown: :mod:`apsam.app.report` does, from this data alone.

The grey-box measurement is our own virtual frequency sweep (:func:`sweep.run_sweep`) of our
own EMT model; the reference every estimate is judged against is the eigenvalue of the
linearised model (:func:`emt.closed_loop_eigen`), which the sweep never reads. The seed's
published values are read at run time from ``seed_tables.json`` (never stored in the
project) and set beside ours.

Frames. Every pole is stationary-frame ``sigma + j omega`` (1/s, rad/s). A dq mode appears
as two MSD zeros ``sigma + j(w1 +- w_d)``; each comparison puts ours, the eigenvalue and the
seed's on the seed's branch (the one its printed ``omega`` lies on).

Sweeps are shared: one sweep per case feeds every section that needs that case (the
frequency-interval study subsamples the finest sweep, which measures exactly the points a
coarser sweep would, with the same injections).

This module ties the packages together (like the command line): it imports :mod:`emt` and
:mod:`sweep`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
import sys
import time
import timeit
import tracemalloc
import warnings
from collections.abc import Callable
from pathlib import Path

import numpy as np

from apsam.app import models
from apsam.assess import assess
from apsam.errors import InputError
from apsam.response import FrequencyResponse

#: Default location of the seed's transcribed tables, relative to the repository root (and
#: tried relative to the working directory).
SEED_TABLES_REL = Path("..") / "shared" / "reference" / "seed_tables.json"

#: Plan of the seed (-1000, 1000) Hz with 0.5 Hz steps in (0, 100) Hz: the finest interval
#: of the seed's Table_f_jiange; 1 Hz and 2 Hz plans are its subsets.
FINE_PLAN = "-1000:-210:10,-200:-5:5,0:100:0.5,105:200:5,210:1000:10"

#: The dense band of every plan, Hz: the interval study varies the step only inside it.
DENSE_BAND_HZ = (0.0, 100.0)

#: Wind speeds of the seed's Fig. dif_Vw1, m/s (quick: three of them).
WIND_SPEEDS = (4.0, 6.0, 8.0, 10.0, 12.0)
WIND_SPEEDS_QUICK = (4.0, 8.0, 12.0)

#: Krp of the wind-speed study. The seed does not state it; 0.15 is its stable case of
#: section V-A (the wind study's base system is the simulation case).
WIND_KRP = 0.15

#: Krp of the simulation case (seed V-A) and Cs of the HIL-like case (seed V-B), uF.
SIM_KRP = (0.15, 0.1)
HIL_CS_UF = (1000.0, 800.0, 600.0)
HIL_CS_UF_QUICK = (800.0, 600.0)

#: Appendix A: K_rp,d and K_rp,q.
APPENDIX_A = ("rsc.kp_d=0.15", "rsc.kp_q=0.1")

#: Frequency points of the computational-burden comparison (seed's Fig., 5000 points).
BURDEN_POINTS = 5000

#: The seed's three processing options (tab_com_do) and ours, estimator names of
#: :mod:`apsam.critical_pole`.
SEED_ESTIMATORS = ("linear", "cubic", "lagrange")
OUR_ESTIMATOR = "yfit"
ESTIMATOR_LABELS = {"linear": "piecewise linear interpolation",
                    "cubic": "cubic polynomial fitting",
                    "lagrange": "Lagrange interpolation",
                    "yfit": "ours: local rational fit of Y, exact grid, Newton off the axis"}


@dataclasses.dataclass(frozen=True)
class StudyConfig:
    """How to run the study.

    Attributes
    ----------
    quick : bool
        Coarser plans and fewer cases (see :func:`run_study`).
    workers : int or None
        Sweep processes (None: all cores).
    executor : {"local", "dask"}
    scheduler : str or None
        Dask scheduler address.
    seed_tables : path-like or None
        The seed's tables (None: the default location, if present).
    """

    quick: bool = False
    workers: int | None = None
    executor: str = "local"
    scheduler: str | None = None
    seed_tables: str | None = None


@dataclasses.dataclass(frozen=True, eq=False)
class Study:
    """Result of :func:`run_study`.

    Attributes
    ----------
    results : dict
        Every number of the report, JSON-ready (sections ``s1`` ... ``s8``, ``meta``,
        ``timing``).
    artifacts : dict
        Objects for the figures: ``assessments`` (name -> Assessment), ``responses``
        (name -> FrequencyResponse), ``validations`` (name -> ValidationResult).
    """

    results: dict
    artifacts: dict


# --------------------------------------------------------------------------------------------
# Plain helpers
# --------------------------------------------------------------------------------------------


def find_seed_tables(path=None) -> Path | None:
    """The seed tables' path: ``path`` if given (InputError if missing), else the default
    location relative to the repository root or the working directory, else None."""
    if path is not None:
        p = Path(path)
        if not p.is_file():
            raise InputError(f"--seed-tables {path}: no such file")
        return p
    for base in (Path(__file__).resolve().parents[1], Path.cwd()):
        p = base / SEED_TABLES_REL
        if p.is_file():
            return p
    return None


def load_seed_tables(path=None) -> tuple[dict | None, str | None]:
    """``(tables, path)`` of the seed's published values, or ``(None, None)`` if absent."""
    p = find_seed_tables(path)
    if p is None:
        return None, None
    try:
        return json.loads(p.read_text()), str(p)
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: cannot read the seed tables ({exc})") from None


def branch_of(omega: float, f1_hz: float) -> str:
    """``"f1+fd"`` if a stationary ``omega`` (rad/s) lies above ``w1``, else ``"f1-fd"``."""
    return "f1+fd" if omega >= 2.0 * math.pi * f1_hz else "f1-fd"


def on_branch(z: complex, f1_hz: float, branch: str) -> complex:
    """A stationary MSD zero ``z`` (1/s, rad/s) or its mirror ``sigma + j(2 w1 - omega)``,
    whichever lies on ``branch`` (the same dq mode, design.md item 5)."""
    w1 = 2.0 * math.pi * f1_hz
    z = complex(z)
    wd = abs(z.imag - w1)
    return complex(z.real, w1 + wd if branch == "f1+fd" else w1 - wd)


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
    """Rightmost oscillatory closed-loop eigenvalue as a stationary MSD zero on the
    ``f1+fd`` branch, ``sigma + j(w1 + w_d)`` (1/s, rad/s)."""
    import emt

    res = emt.closed_loop_eigen(scenario)
    md = res.critical_oscillatory()
    if md is None:
        raise InputError(f"scenario {scenario.name}: the linearised model has no oscillatory "
                         "mode")
    ev = complex(md.eigenvalue)
    return complex(ev.real, 2.0 * math.pi * res.f1_hz + abs(ev.imag))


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


def seed_row(seed: dict | None) -> dict | None:
    """A seed critical-pole row in our keys, with the row's own ``(f, Re D, a, b)`` put
    through eq. ``damping`` (``z_o_by_eq_damping``): the check of
    ``apsam/critical_pole.py``'s docstring, recomputed here."""
    from apsam.critical_pole import damping_zero

    if seed is None:
        return None
    z = damping_zero(2.0 * math.pi * seed["f_Hz"], seed["Re_D"], seed["a"], seed["b"])
    return {"f_hz": seed["f_Hz"], "re_d": seed["Re_D"], "a": seed["a"], "b": seed["b"],
            "z_o": seed["z_o"], "z_o_by_eq_damping": pair(complex(z))}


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
            "warnings": list(a.warnings)}


def seed_table(tables: dict | None, key: str) -> dict | None:
    """A table of the seed (None if the tables are unavailable)."""
    return None if tables is None else tables.get(key)


def _seed_rows(tables, key: str) -> dict:
    """Rows of a seed table keyed by their first column (as a string)."""
    t = seed_table(tables, key)
    if t is None:
        return {}
    return {str(r[0]): dict(zip(t["columns"], r, strict=True)) for r in t["rows"]}


def _quiet_assess(y, grid, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return assess(y, grid, **kw)


def _estimate(y, grid, estimator: str, form: str = "admittance"):
    from apsam.critical_pole import estimate_critical_pole

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            return estimate_critical_pole(y, grid, form=form, estimator=estimator)
        except (InputError, np.linalg.LinAlgError, ValueError):
            return None


# --------------------------------------------------------------------------------------------
# The computational burden (section 2)
# --------------------------------------------------------------------------------------------


def burden_frequencies(n: int, f1_hz: float) -> np.ndarray:
    """``n`` frequencies uniformly over (-1000, 1000) Hz, f1 left out, Hz."""
    f = np.linspace(-1000.0, 1000.0, n + 1)
    return f[np.abs(f - f1_hz) > 1e-9][:n]


def apsam_criterion(f, z, y, f1_hz):
    """APSAM on sampled data: D, refined path, crossings, IDTA levels, winding -> RHP zeros
    (the same steps as ``benchmarks/bench_apsam_vs_gnc.py``)."""
    from apsam import crossings as cr
    from apsam import idta
    from apsam.determinant import determinant_from_matrices

    d = determinant_from_matrices(z, y)
    fr, dr = cr.refine_path(f, d)
    _, types, _, _ = cr.locate_crossings(fr, dr)
    idta.idta_levels(types)
    return idta.winding(fr, dr, types, f1_hz).rhp_zeros


def gnc_criterion(f, z, y, f1_hz):
    """GNC on the same data: eigenloci, tracking, encirclements -> RHP zeros."""
    from apsam.gnc import gnc

    return gnc(f, z, y, f1_hz)[0].rhp_zeros


def time_and_memory(fn, args, repeat: int) -> tuple[float, int, int]:
    """``(best time per call (s), peak traced memory (bytes), result)`` of ``fn(*args)``."""
    result = fn(*args)
    timer = timeit.Timer(lambda: fn(*args))
    loops, _ = timer.autorange()
    best = min(timer.repeat(repeat=repeat, number=loops)) / loops
    tracemalloc.start()
    fn(*args)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return best, peak, result


# --------------------------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------------------------


class _Runner:
    """Sweeps (cached by case), eigenvalues and progress lines."""

    def __init__(self, config: StudyConfig, progress: Callable[[str], None]):
        self.config = config
        self.progress = progress
        self.sweeps: dict[str, FrequencyResponse] = {}
        self.sweep_s: dict[str, float] = {}
        self.t0 = time.perf_counter()

    def step(self, text: str) -> None:
        self.progress(f"[{time.perf_counter() - self.t0:6.1f} s] {text}")

    def scenario(self, name: str, overrides):
        import emt

        return emt.load_scenario(name, overrides=tuple(overrides))

    def sweep(self, key: str, scenario, plan) -> FrequencyResponse:

        if key not in self.sweeps:
            self.step(f"sweep {key}")
            t = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                y = models.run_sweep(scenario, plan, workers=self.config.workers,
                                    executor=self.config.executor,
                                    scheduler=self.config.scheduler)
            self.sweep_s[key] = time.perf_counter() - t
            self.sweeps[key] = y
        return self.sweeps[key]


def _time_domain(r: _Runner, art, name: str, base: tuple[str, list[str]], event: str,
                 f1_hz: float, branch: str) -> dict:
    """EMT event study of case ``name``: scenario ``base`` (name, overrides) with the step
    ``event``; its ringdown pole (1/s, rad/s, on ``branch`` about ``f1_hz`` Hz), window (s)
    and excitation, or ``{"error": message}`` when the study cannot be run or fitted."""
    from .validation import run_validation

    try:
        v = run_validation(r.scenario(*base), events=[event])
        art["validations"][name] = v
        return {"ringdown": pair(on_branch(complex(v.ringdown.pole.real,
                                                   v.ringdown.pole.imag), f1_hz, branch)),
                "window_s": [float(w) for w in v.ringdown.window],
                "excitation": v.excitation.label, "diverged": bool(v.diverged)}
    except InputError as exc:
        return {"error": str(exc)}


def _sim_plan(quick: bool):
    return "seed" if quick else FINE_PLAN


def section1(r: _Runner, tables, art) -> dict:
    """Simulation case: DT curves, IDTA, critical poles vs tab_omega_damp_simulation and the
    eigenvalue, the Krp step in the time domain."""

    seed_rows = _seed_rows(tables, "tab_omega_damp_simulation")
    seed_td = seed_table(tables, "simulation_time_domain_poles") or {}
    out = {"cases": []}
    for krp in SIM_KRP:
        sc = r.scenario("paper-sim", [f"rsc.kp={krp}"])
        y_fine = r.sweep(f"sim-krp{krp}", sc, _sim_plan(r.config.quick))
        y = subsample_dense(y_fine, 1.0)
        grid = models.grid_impedance(sc)
        a = _quiet_assess(y, grid)
        f1 = y.f1_hz
        seed = seed_rows.get(str(krp))
        branch = branch_of(seed["z_o"][1], f1) if seed else "f1+fd"
        eig = on_branch(eigen_zero(sc), f1, branch)
        name = f"sim-krp{krp}"
        art["assessments"][name] = a
        art["responses"][name] = y
        ours = pole_row(a.critical_pole, f1, branch)
        seed_method = pole_row(_estimate(y, grid, "linear"), f1, branch)
        r.step(f"time-domain Krp 0.2 -> {krp} at 0.2 s")
        td = _time_domain(r, art, name, ("paper-sim", ["rsc.kp=0.2"]), f"rsc.kp={krp}@0.2",
                          f1, branch)
        out["cases"].append({
            "krp": krp, "branch": branch, "assessment": assessment_summary(a),
            "ours": ours, "seed_method_linear": seed_method, "eigen": pair(eig),
            "seed": seed_row(seed),
            "seed_time_domain": seed_td.get(f"Krp_{krp}"),
            "time_domain": td,
            "sweep_points": len(y), "sweep_failed": len(y_fine.meta.get("failed", []))})
    return out


def section2(r: _Runner, tables, art) -> dict:
    """APSAM vs GNC time and memory on 5000 frequency points of the exact admittance of
    paper-sim (Krp 0.15) on its grid."""

    r.step("computational burden: APSAM vs GNC on 5000 points")
    sc = r.scenario("paper-sim", [f"rsc.kp={SIM_KRP[0]}"])
    f1 = float(sc.params.machine.f_rated_hz)
    f = burden_frequencies(BURDEN_POINTS, f1)
    y = models.device_admittance(sc, f).matrix
    z = models.grid_impedance(sc).impedance(f, f1)
    repeat = 3 if r.config.quick else 7
    res = {}
    for name, fn in (("apsam", apsam_criterion), ("gnc", gnc_criterion)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            t, mem, count = time_and_memory(fn, (f, z, y, f1), repeat)
        res[name] = {"time_ms": t * 1e3, "peak_mib": mem / 2**20, "rhp_zeros": int(count)}
    return {"points": int(f.size), "repeat": repeat, "data": "exact admittance of paper-sim "
            f"Krp {SIM_KRP[0]} (linearised model) on its grid", **res,
            "ratio_time": res["gnc"]["time_ms"] / res["apsam"]["time_ms"],
            "ratio_memory": res["gnc"]["peak_mib"] / res["apsam"]["peak_mib"],
            "machine": f"{platform.platform()}, {cpu_name()}",
            "seed": seed_table(tables, "gnc_cost_comparison")}


def cpu_name() -> str:
    """The processor's model name (``/proc/cpuinfo``, else :func:`platform.processor`)."""
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown cpu"


def section3(r: _Runner, tables, art) -> dict:
    """HIL-like case: IDTA and critical poles vs tab_omega_damp, the Cs step."""

    seed_rows = _seed_rows(tables, "tab_omega_damp")
    seed_wave = seed_table(tables, "experiment_waveform_poles") or {}
    out = {"cases": []}
    cs_list = HIL_CS_UF_QUICK if r.config.quick else HIL_CS_UF
    for cs in cs_list:
        sc = r.scenario("paper-hil", [f"grid.cs={cs * 1e-6!r}"])
        y = r.sweep(f"hil-cs{cs:g}", sc, "seed")
        grid = models.grid_impedance(sc)
        a = _quiet_assess(y, grid)
        f1 = y.f1_hz
        seed = seed_rows.get(str(int(cs)))
        branch = branch_of(seed["z_o"][1], f1) if seed else "f1-fd"
        name = f"hil-cs{cs:g}"
        art["assessments"][name] = a
        art["responses"][name] = y
        td = None
        if cs != 1000.0:
            r.step(f"time-domain Cs 1000 -> {cs:g} uF at 0.8 s")
            td = _time_domain(r, art, name, ("paper-hil", ["grid.cs=0.001"]),
                              f"grid.cs={cs * 1e-6!r}@0.8", f1, branch)
        out["cases"].append({
            "cs_uf": cs, "branch": branch, "assessment": assessment_summary(a),
            "ours": pole_row(a.critical_pole, f1, branch),
            "seed_method_linear": pole_row(_estimate(y, grid, "linear"), f1, branch),
            "eigen": pair(on_branch(eigen_zero(sc), f1, branch)),
            "seed": seed_row(seed),
            "seed_experiment": seed_wave.get(f"Cs_{int(cs)}uF"),
            "time_domain": td, "sweep_points": len(y)})
    return out


def section4(r: _Runner, tables, art) -> dict:
    """Frequency-interval study: 2, 1, 0.5 Hz in the dense band, eigenvalue as reference."""

    t = seed_table(tables, "Table_f_jiange")
    seed = {}
    if t is not None:
        for row in t["rows"]:
            seed[str(row[0])] = {"0.15": row[1], "0.1": row[2]}
    steps = (2.0, 1.0) if r.config.quick else (2.0, 1.0, 0.5)
    out = {"steps_hz": list(steps), "cases": [], "seed": seed or None}
    for krp in SIM_KRP:
        sc = r.scenario("paper-sim", [f"rsc.kp={krp}"])
        y_fine = r.sweep(f"sim-krp{krp}", sc, _sim_plan(r.config.quick))
        grid = models.grid_impedance(sc)
        f1 = y_fine.f1_hz
        eig = on_branch(eigen_zero(sc), f1, "f1+fd")
        rows = []
        for step in steps:
            y = subsample_dense(y_fine, step)
            est = {}
            for name in ("linear", OUR_ESTIMATOR):
                cp = _estimate(y, grid, name)
                z = None if cp is None else on_branch(cp.zero, f1, "f1+fd")
                est[name] = {"z_o": pair(z),
                             "error": None if z is None else [abs(z.real - eig.real),
                                                              abs(z.imag - eig.imag)]}
            rows.append({"step_hz": step, "points": len(y), **est})
        out["cases"].append({"krp": krp, "eigen": pair(eig), "rows": rows})
    return out


def section5(r: _Runner, tables, art) -> dict:
    """Frequency-response processing: the seed's three options and ours on the HIL-like
    800 and 600 uF sweeps, errors against the eigenvalue (seed: against its experiment)."""

    t = seed_table(tables, "tab_com_do")
    seed = None
    if t is not None:
        seed = {str(row[0]): {"Cs_800uF": row[1], "Cs_600uF": row[2], "error_real": row[3],
                              "error_imag": row[4]} for row in t["rows"]}
    cases = []
    for cs in (800.0, 600.0):
        sc = r.scenario("paper-hil", [f"grid.cs={cs * 1e-6!r}"])
        y = r.sweep(f"hil-cs{cs:g}", sc, "seed")
        grid = models.grid_impedance(sc)
        f1 = y.f1_hz
        eig = on_branch(eigen_zero(sc), f1, "f1-fd")
        cases.append((cs, y, grid, f1, eig))
    rows = []
    for name in (*SEED_ESTIMATORS, OUR_ESTIMATOR):
        zs = []
        for _cs, y, grid, f1, _eig in cases:
            cp = _estimate(y, grid, name)
            zs.append(None if cp is None else on_branch(cp.zero, f1, "f1-fd"))
        err = mean_abs_errors(zip(zs, [c[4] for c in cases], strict=True))
        rows.append({"estimator": name, "label": ESTIMATOR_LABELS[name],
                     "Cs_800uF": pair(zs[0]), "Cs_600uF": pair(zs[1]),
                     "error_real": None if err is None else err[0],
                     "error_imag": None if err is None else err[1]})
    return {"eigen": {"Cs_800uF": pair(cases[0][4]), "Cs_600uF": pair(cases[1][4])},
            "rows": rows, "seed": seed}


def section6(r: _Runner, tables, art) -> dict:
    """Appendix A: K_rp,d = 0.15, K_rp,q = 0.1 with and without the off-diagonal
    admittance."""

    sc = r.scenario("paper-sim", APPENDIX_A)
    y = r.sweep("appendix-a", sc, "seed")
    grid = models.grid_impedance(sc)
    f1 = y.f1_hz
    diag = y.matrix.copy()
    diag[:, 0, 1] = 0.0
    diag[:, 1, 0] = 0.0
    y_diag = y.replace(matrix=diag)
    rows_seed = _seed_rows(tables, "mis_cri_z")
    out = {"overrides": list(APPENDIX_A), "eigen": pair(on_branch(eigen_zero(sc), f1, "f1+fd")),
           "cases": []}
    for key, resp, seed_key in (("with", y, "with off-diagonal admittance"),
                                ("without", y_diag, "without off-diagonal admittance")):
        a = _quiet_assess(resp, grid)
        art["assessments"][f"appendix-a-{key}"] = a
        seed = rows_seed.get(seed_key)
        out["cases"].append({
            "situation": f"{key} off-diagonal admittance",
            "assessment": assessment_summary(a),
            "ours": pole_row(a.critical_pole, f1, "f1+fd"),
            "seed": seed_row(seed)})
    return out


def section7(r: _Runner, tables, art) -> dict:
    """Appendix B: admittance form det(I + Z_grid Y_DFIG) vs impedance form
    det(I + Z_DFIG Y_grid) on the simulation case."""

    seed_rows = _seed_rows(tables, "imp_cri_z")
    out = {"cases": []}
    for krp in SIM_KRP:
        sc = r.scenario("paper-sim", [f"rsc.kp={krp}"])
        y = subsample_dense(r.sweep(f"sim-krp{krp}", sc, _sim_plan(r.config.quick)), 1.0)
        grid = models.grid_impedance(sc)
        f1 = y.f1_hz
        forms = {}
        for form in ("admittance", "impedance"):
            a = (r_a if form == "admittance" and (r_a := art["assessments"].get(
                f"sim-krp{krp}")) is not None else _quiet_assess(y, grid, form=form))
            art["assessments"][f"form-{form}-krp{krp}"] = a
            forms[form] = {"assessment": assessment_summary(a),
                           "ours": pole_row(a.critical_pole, f1, "f1+fd"),
                           "seed_method_linear": pole_row(_estimate(y, grid, "linear", form),
                                                          f1, "f1+fd")}
        seed = seed_rows.get(str(krp))
        out["cases"].append({"krp": krp, "eigen": pair(on_branch(eigen_zero(sc), f1, "f1+fd")),
                             **forms,
                             "seed_impedance": seed_row(seed)})
    return out


def section8(r: _Runner, tables, art) -> dict:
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
        y = r.sweep(f"wind-{v:g}", sc, "seed")
        a = _quiet_assess(y, models.grid_impedance(sc))
        art["assessments"][f"wind-{v:g}"] = a
        eig = eigen_zero(sc)
        cp = a.critical_pole
        branch = "f1+fd" if cp is None else branch_of(cp.imag, y.f1_hz)
        out["cases"].append({
            "wind_m_s": v, "operating_point": wop.to_json(),
            "assessment": assessment_summary(a),
            "ours": pole_row(cp, y.f1_hz, branch),
            "eigen": pair(on_branch(eig, y.f1_hz, branch)),
            "seed_verdict": None if seed is None else seed["verdicts"].get(f"{v:g}")})
    return out


SECTIONS = (
    ("s1", "Simulation case", section1),
    ("s2", "APSAM vs GNC computational burden", section2),
    ("s3", "HIL-like case", section3),
    ("s4", "Frequency-interval study", section4),
    ("s5", "Frequency-response processing", section5),
    ("s6", "Appendix A: the off-diagonal admittance", section6),
    ("s7", "Appendix B: admittance vs impedance form", section7),
    ("s8", "Wind-speed study", section8),
)


def _scenario_notes() -> dict:
    import emt

    notes = {}
    for name in ("paper-sim", "paper-hil"):
        sc = emt.load_scenario(name)
        notes[name] = dict(getattr(sc, "notes", {}) or {})
    return notes


def run_study(config: StudyConfig = StudyConfig(),
              progress: Callable[[str], None] | None = None) -> Study:
    """Run every section of the seed's study on our own model.

    Parameters
    ----------
    config : StudyConfig
        ``quick`` uses the seed plan (1 Hz in the dense band) instead of 0.5 Hz for the
        simulation case (so the interval study has 2 and 1 Hz only), the HIL-like case at
        800 and 600 uF only, three wind speeds, and fewer timing repeats.
    progress : callable, optional
        Receives one line per step (default: print to stderr).

    Returns
    -------
    Study
    """
    if config.executor not in ("local", "dask"):
        raise InputError(f"--executor must be local or dask, got {config.executor!r}")
    if config.workers is not None and config.workers < 1:
        raise InputError(f"--workers must be >= 1, got {config.workers}")
    if progress is None:
        def progress(line):
            print(line, file=sys.stderr, flush=True)
    tables, tables_path = load_seed_tables(config.seed_tables)
    r = _Runner(config, progress)
    art = {"assessments": {}, "responses": {}, "validations": {}}
    results: dict = {"meta": {
        "quick": bool(config.quick), "workers": config.workers, "executor": config.executor,
        "seed_tables": tables_path, "seed_source": None if tables is None
        else tables.get("source"),
        "python": platform.python_version(), "numpy": np.__version__,
        "machine": f"{platform.platform()}, {cpu_name()}"}}
    section_s = {}
    for key, title, fn in SECTIONS:
        t = time.perf_counter()
        r.step(f"section {key[1:]}: {title}")
        results[key] = {"title": title, **fn(r, tables, art)}
        section_s[key] = time.perf_counter() - t
    results["scenario_notes"] = _scenario_notes()
    results["timing"] = {"total_s": time.perf_counter() - r.t0, "sections_s": section_s,
                         "sweeps_s": dict(r.sweep_s)}
    r.step("study done")
    return Study(results=results, artifacts=art)


__all__ = ["FINE_PLAN", "SECTIONS", "Study", "StudyConfig", "apsam_criterion", "branch_of",
           "burden_frequencies", "cpu_name", "eigen_zero", "find_seed_tables", "gnc_criterion",
           "load_seed_tables", "mean_abs_errors", "on_branch", "pair", "run_study",
           "subsample_dense", "time_and_memory"]
