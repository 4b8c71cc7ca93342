"""The computations and figures behind the teaching notebooks in ``docs/notebooks/``.

Every interactive cell of a notebook calls one plain function of this module (a *callback*:
numbers in, a :class:`matplotlib.figure.Figure` out, or a dict of numbers), so that what a
student sees is tested in ``tests/test_lessons.py`` like any other code, and the notebooks
stay short. :func:`interactive` puts a callback behind ``ipywidgets`` sliders when they are
installed (``pip install "apsam[teach]"``) and otherwise shows the callback's result at its
default values (the static fallback), so every notebook also runs without widgets.

It lives in the package (not beside the notebooks) so that a notebook imports it wherever it
is opened from, with no path manipulation, and an installed ``apsam`` brings its lessons
along. Like the rest of :mod:`apsam` it does not import :mod:`emt` or :mod:`sweep` at module
level: only the lessons on the simulated DFIG (the ``sim_*``, ``dfig_*``, ``hil_*`` and
``compensation_*`` functions) need the simulator, and import it when called.

Only the project's public API is used: :mod:`apsam.assess` (the fields ``stable``,
``rhp_zeros``, ``resolved``, ``warnings``, ``critical_pole``, ``crossings``),
:mod:`apsam.synthetic`, :mod:`apsam.critical_pole`, :mod:`apsam.idta`, :mod:`apsam.plots`,
:mod:`apsam.grid`, :mod:`apsam.msd`, and ``emt``'s and ``sweep``'s public functions.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from apsam import synthetic
from apsam.app import models
from apsam.assess import assess
from apsam.critical_pole import estimate_critical_pole
from apsam.determinant import determinant
from apsam.grid import SeriesRLC
from apsam.plots import plot_dt_curves, plot_idta
from apsam.response import FrequencyResponse

#: Fundamental of every synthetic lesson, Hz.
F1_HZ = 50.0
#: Series R-L grid of the synthetic lessons (ohm, H), as in ``examples/tutorial_figures.py``.
R_OHM, L_H = 0.05, 2e-3
#: Set this environment variable to "1" to force the static fallback (the tests do).
STATIC_ENV = "APSAM_LESSONS_STATIC"
#: Where ``apsam reproduce`` looks for the seed's transcribed tables, from the repository.
SEED_TABLES_REL = Path("..") / "shared" / "reference" / "seed_tables.json"


# --------------------------------------------------------------------------------------------
# Widgets or the static fallback
# --------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Slider:
    """A numeric control: ``value`` in ``[lo, hi]`` by ``step`` (units of the callback's
    parameter)."""

    lo: float
    hi: float
    step: float
    value: float
    description: str = ""


@dataclasses.dataclass(frozen=True)
class Choice:
    """A control choosing one of ``options``; ``value`` is the default."""

    options: tuple
    value: object
    description: str = ""


def widgets_available() -> bool:
    """True when ``ipywidgets`` can be imported and :data:`STATIC_ENV` is not "1"."""
    if os.environ.get(STATIC_ENV, "") == "1":
        return False
    try:
        import ipywidgets  # noqa: F401
    except ImportError:
        return False
    return True


def defaults(controls: dict) -> dict:
    """The default value of every control, ``{name: value}``."""
    return {name: c.value for name, c in controls.items()}


def _widget(name: str, control):
    import ipywidgets as w

    label = control.description or name
    if isinstance(control, Choice):
        return w.Dropdown(options=list(control.options), value=control.value, description=label)
    return w.FloatSlider(min=control.lo, max=control.hi, step=control.step, value=control.value,
                         description=label, continuous_update=False)


def _display(obj) -> None:
    """IPython's display where there is one (a notebook), else nothing."""
    try:
        from IPython.display import display
    except ImportError:  # pragma: no cover - IPython comes with every kernel
        return
    display(obj)


def interactive(func: Callable, controls: dict, *, use_widgets: bool | None = None,
                show: bool = True, **fixed):
    """Show ``func(**fixed, **controls)`` behind sliders, or once at the defaults.

    Parameters
    ----------
    func : callable
        The callback; returns a Figure (or anything IPython can display).
    controls : dict
        ``{parameter name: Slider or Choice}``.
    use_widgets : bool, optional
        Force (True) or refuse (False) widgets; default :func:`widgets_available`.
    show : bool
        Display the widget or the static result (in a notebook).
    **fixed
        Further keyword arguments passed unchanged (e.g. measured data).

    Returns
    -------
    ipywidgets.interactive or object
        The widget (its ``result`` is the callback's last result) or, in the static
        fallback, the callback's result at the defaults.
    """
    if use_widgets is None:
        use_widgets = widgets_available()
    if not use_widgets:
        print("static figure at the default values (for sliders: pip install "
              "\"apsam[teach]\" and re-run)")
        result = func(**fixed, **defaults(controls))
        if show:
            _display(result)
        return result
    import ipywidgets as w

    def call(**kw):
        result = func(**fixed, **kw)
        _display(result)  # inside the widget's output area
        return result

    ui = w.interactive(call, **{n: _widget(n, c) for n, c in controls.items()})
    if show:
        _display(ui)
    return ui


def seed_table(name: str, root: Path | None = None) -> dict | None:
    """One of the seed's transcribed tables, or None (with a message) when the file is absent.

    The file is outside the repository (``../shared/reference/seed_tables.json`` from the
    repository root) and is never copied into it; the notebooks use it only where present.
    """
    base = Path(__file__).resolve().parents[1] if root is None else Path(root)
    path = base / SEED_TABLES_REL
    if not path.is_file():
        print(f"the seed's tables are not on this machine ({path}): skipping the comparison "
              "with the seed's printed values")
        return None
    import json

    return json.loads(path.read_text()).get(name)


# --------------------------------------------------------------------------------------------
# Lesson 1: the argument principle
# --------------------------------------------------------------------------------------------
def rational(zeros: Sequence[complex], poles: Sequence[complex], gain: float = 1.0):
    """``F(s) = gain * prod(s - z) / prod(s - p)`` as a function of complex ``s`` (rad/s)."""
    z = np.asarray(zeros, dtype=complex)
    p = np.asarray(poles, dtype=complex)

    def f(s):
        s = np.asarray(s, dtype=complex)
        return gain * np.prod(s[..., None] - z, -1) / np.prod(s[..., None] - p, -1)

    return f


def nyquist_contour(radius: float, n: int) -> np.ndarray:
    """Points of the clockwise contour round the RHP: up the jw-axis from ``-j radius`` to
    ``+j radius`` (``n`` points), then the half circle through ``+radius`` back (``n``
    points). rad/s."""
    axis = 1j * np.linspace(-radius, radius, n)
    arc = radius * np.exp(1j * np.linspace(np.pi / 2, -np.pi / 2, n)[1:-1])
    return np.concatenate([axis, arc])


def clockwise_turns(values: np.ndarray, closed: bool = True) -> float:
    """Net clockwise turns of a sampled curve round the origin.

    Each step's phase change is taken as the smallest one (wrapped into ``(-pi, pi]``): the
    sampled-data rule, right only if no step turns by half a turn or more. With ``closed``
    the step from the last sample back to the first is included.
    """
    v = np.asarray(values, dtype=complex)
    if closed:
        v = np.concatenate([v, v[:1]])
    steps = np.angle(v[1:] / v[:-1])
    return float(-steps.sum() / (2.0 * np.pi))


def largest_phase_step(values: np.ndarray) -> float:
    """Largest absolute phase change between neighbouring samples (rad): near pi the
    sampled count of :func:`clockwise_turns` can no longer be trusted."""
    v = np.asarray(values, dtype=complex)
    return float(np.max(np.abs(np.angle(v[1:] / v[:-1]))))


def argument_principle_case(zero_real: float = 1.0, n: int = 400,
                            radius: float = 100.0) -> dict:
    """The lesson's F(s): zeros at ``zero_real +- 2j`` and -2, poles at ``-1 +- 3j`` and -3.

    Returns the contour ``s``, the image ``F(s)``, its sampled clockwise turns, the
    largest phase step and ``Z``, the zeros with a positive real part (``P = 0``).
    """
    zeros = np.array([zero_real + 2j, zero_real - 2j, -2.0])
    poles = np.array([-1 + 3j, -1 - 3j, -3.0])
    s = nyquist_contour(radius, n)
    img = rational(zeros, poles)(s)
    return {"zeros": zeros, "poles": poles, "s": s, "image": img,
            "turns": clockwise_turns(img), "max_step_rad": largest_phase_step(img),
            "rhp_zeros": int(np.sum(zeros.real > 0))}


def argument_principle_view(zero_real: float = 1.0, n: float = 400) -> Figure:
    """Callback: the s-plane with the contour and F's zeros/poles, and the image of the
    contour, for zeros at ``zero_real +- 2j`` and ``n`` samples on the axis."""
    c = argument_principle_case(zero_real, int(n))
    fig = Figure(figsize=(9.5, 4.0))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14, top=0.86, wspace=0.3)
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(c["zeros"].real, c["zeros"].imag, "o", mfc="none", mec="tab:red", ms=9,
             label="zeros")
    ax1.plot(c["poles"].real, c["poles"].imag, "x", color="k", ms=9, label="poles")
    ax1.axvline(0, color="tab:blue", lw=1.5, label="contour (j\u03c9 axis)")
    ax1.set_xlim(-4, 4)
    ax1.set_ylim(-5, 5)
    ax1.set_xlabel("\u03c3 (1/s)")
    ax1.set_ylabel("\u03c9 (rad/s)")
    ax1.set_title(f"s-plane: Z = {c['rhp_zeros']} RHP zeros, P = 0", fontsize=9)
    ax1.legend(fontsize=8, loc="lower left")
    ax1.grid(True, lw=0.3)
    img = c["image"]
    ax2.plot(img.real, img.imag, ".-", ms=2, lw=0.8, color="tab:blue", label="F(contour)")
    ax2.plot([0], [0], "r+", ms=14, mew=2, label="origin")
    ax2.set_xlabel("Re F")
    ax2.set_ylabel("Im F")
    ax2.set_title(f"image: {c['turns']:.2f} clockwise turns (largest step "
                  f"{np.degrees(c['max_step_rad']):.0f}\u00b0)", fontsize=9)
    ax2.legend(fontsize=8, loc="upper right")
    ax2.grid(True, lw=0.3)
    return fig


# --------------------------------------------------------------------------------------------
# The synthetic device of lessons 2-4
# --------------------------------------------------------------------------------------------
def plan_hz(step_hz: float = 1.0) -> np.ndarray:
    """A seed-like plan (Hz): ``step_hz`` in [0, 100) Hz, 10 Hz out to +-1000 Hz, f1 out."""
    f = np.concatenate([np.arange(-1000.0, 0.0, 10.0), np.arange(0.0, 100.0, step_hz),
                        np.arange(100.0, 1001.0, 10.0)])
    return f[np.abs(f - F1_HZ) > 1e-9]


def lesson_device(sigma: float = -0.5, seed: int = 23):
    """The tutorial's exact device, scaled so that D's rightmost zero has real part ``sigma``
    (1/s) on the lesson grid. Returns ``(StateSpaceDQ, exact zero)``; rad/s, stationary
    frame."""
    base = synthetic.random_device(np.random.default_rng(seed), 4, mode_hz=(3.0, 12.0),
                                   damping=(0.05, 0.3))
    return synthetic.place_critical_zero(base, F1_HZ, R_OHM, L_H, None, sigma)


def lesson_grid() -> SeriesRLC:
    return SeriesRLC(R_OHM, L_H)


def exact_rhp_zeros(device, c_f: float | None = None) -> int:
    """RHP zeros of D from the eigenvalue problem (the independent reference)."""
    z = synthetic.closed_loop_zeros_msd(device, F1_HZ, R_OHM, L_H, c_f)
    return int(np.sum(z.real > 0))


# --------------------------------------------------------------------------------------------
# Lesson 2: the MSD and frequency coupling
# --------------------------------------------------------------------------------------------
def coupling_scaled(device, k: float):
    """The device with its MSD off-diagonal (coupling) entries multiplied by ``k``.

    ``J = [[0, -1], [1, 0]]`` is ``j`` on ``[d, q]``; in the MSD it is ``diag(j, -j)``, so
    ``J^T Y J`` keeps the MSD diagonal and flips the off-diagonal entries. Hence
    ``(1 + k)/2 Y + (1 - k)/2 J^T Y J`` scales the coupling by ``k`` and stays a real dq
    model: a state-space model with the states doubled and the same (stable) poles, whose
    closed-loop zeros :func:`apsam.synthetic.closed_loop_zeros_msd` gives exactly.
    """
    j2 = synthetic.J2
    a, b, c, d = device.a, device.b, device.c, device.d
    n = a.shape[0]
    big_a = np.zeros((2 * n, 2 * n))
    big_a[:n, :n] = a
    big_a[n:, n:] = a
    big_b = np.vstack([b, b @ j2])
    big_c = np.hstack([0.5 * (1 + k) * c, 0.5 * (1 - k) * (j2.T @ c)])
    big_d = 0.5 * (1 + k) * d + 0.5 * (1 - k) * (j2.T @ d @ j2)
    return synthetic.StateSpaceDQ(big_a, big_b, big_c, big_d)


#: The device of lesson 2 (seed Appendix A): rng seed and rightmost zero with full coupling.
COUPLING_SEED, COUPLING_SIGMA = 26, 0.3


def coupling_device():
    """Lesson 2's device: unstable (rightmost zero at ``COUPLING_SIGMA``) with its coupling,
    see :func:`coupling_case` for what dropping the coupling does."""
    return lesson_device(COUPLING_SIGMA, COUPLING_SEED)[0]


def coupling_case(k: float = 1.0, step_hz: float = 0.5) -> dict:
    """Assess lesson 2's device with its coupling scaled by ``k`` (0: ignored, 1: as is).

    Returns the assessment, the exact rightmost zero and the exact RHP-zero count.
    """
    dev = coupling_scaled(coupling_device(), k)
    a = assess(synthetic.admittance_response(dev, plan_hz(step_hz), F1_HZ), lesson_grid())
    z = synthetic.closed_loop_zeros_msd(dev, F1_HZ, R_OHM, L_H)
    return {"assessment": a, "exact_zero": complex(z[0]),
            "exact_rhp_zeros": int(np.sum(z.real > 0))}


def coupling_view(k: float = 1.0) -> Figure:
    """Callback: DT curves near f1 and the IDTA diagram with the coupling scaled by ``k``."""
    c = coupling_case(k)
    a = c["assessment"]
    fig = Figure(figsize=(10, 4.0))
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.14, top=0.84, wspace=0.25)
    ax1, ax2 = fig.subplots(1, 2)
    plot_dt_curves(a, ax=ax1, fmin_hz=35.0, fmax_hz=65.0)
    plot_idta(a, ax=ax2)
    ax2.legend(loc="best", fontsize=8)
    cp = a.critical_pole
    cp_txt = "none" if cp is None else f"{cp.real:+.3f} 1/s"
    fig.suptitle(f"coupling x {k:g}: exact rightmost zero {c['exact_zero'].real:+.3f} 1/s "
                 f"({c['exact_rhp_zeros']} RHP); APSAM critical pole {cp_txt}", fontsize=10)
    return fig


# --------------------------------------------------------------------------------------------
# Lesson 3: the IDTA by hand
# --------------------------------------------------------------------------------------------
def seed_crossings(freq_hz: np.ndarray, d: np.ndarray) -> list[tuple[float, int]]:
    """The seed's over-zero rule (eqs. OPJ1, OPJ2), applied literally to the samples.

    A sign change of Re D between samples i and i+1 (``Re_i Re_{i+1} <= 0``) is a crossing of
    the imaginary axis, type 4 if Im D there (linear interpolation) is positive, else 2; a
    sign change of Im D one of the real axis, type 1 if Re D is positive, else 3. Returns
    ``(frequency Hz, type)`` sorted by frequency. Written independently of
    :mod:`apsam.crossings` (no refinement near the origin), so the two can be compared.
    """
    f = np.asarray(freq_hz, dtype=float)
    d = np.asarray(d, dtype=complex)
    out = []
    for i in range(f.size - 1):
        for part, other, pos, neg in ((d.real, d.imag, 4, 2), (d.imag, d.real, 1, 3)):
            if part[i] * part[i + 1] <= 0 and part[i] != part[i + 1]:
                t = part[i] / (part[i] - part[i + 1])
                value = other[i] + t * (other[i + 1] - other[i])
                out.append((float(f[i] + t * (f[i + 1] - f[i])), pos if value > 0 else neg))
    out.sort()
    return out


def hand_levels(types: Sequence[int]) -> list[int]:
    """The IDTA ordinate by the seed's principles: the first level is the first type; each
    next one is the same, +1 (the next type clockwise, 4 -> 1 included) or -1."""
    levels: list[int] = []
    for t in types:
        if not levels:
            levels.append(int(t))
            continue
        step = (int(t) - (levels[-1] - 1) % 4 - 1) % 4
        levels.append(levels[-1] + {0: 0, 1: 1, 3: -1}.get(step, 2))
    return levels


def seed_rule_stable(levels: Sequence[int]) -> bool:
    """The seed's rule: stable if the last level is within the first level +- 1."""
    return True if len(levels) == 0 else abs(levels[-1] - levels[0]) <= 1


def end_degree_estimate(freq_hz: np.ndarray, d: np.ndarray, f1_hz: float = F1_HZ,
                        points: int = 10) -> float:
    """Slope of ``log|D|`` against ``log|f - f1|`` over the outer ``points`` samples of each
    end, averaged: D grows like ``s^k`` out there."""
    f = np.asarray(freq_hz, dtype=float)
    x, m = np.log(np.abs(f - f1_hz)), np.log(np.abs(np.asarray(d)))
    lo = np.polyfit(x[:points], m[:points], 1)[0]
    hi = np.polyfit(x[-points:], m[-points:], 1)[0]
    return float(0.5 * (lo + hi))


def closing_turns(d: np.ndarray, k: int) -> float:
    """Clockwise turns added by closing the sampled curve: the big arc, on which
    ``D ~ c s^k`` turns by ``k/2`` clockwise, plus the two short unseen tails between the
    range ends and the arc, ``wrap(arg D_last - arg D_first - k pi) / 2 pi`` (small when
    the data reach the asymptotic range). With :func:`clockwise_turns` of the open curve
    the sum is an integer."""
    d = np.asarray(d, dtype=complex)
    gap = np.angle(d[-1] / d[0] * np.exp(-1j * np.pi * k))
    return float((k * np.pi + gap) / (2.0 * np.pi))


def idta_case(sigma: float = -0.5, step_hz: float = 1.0) -> dict:
    """Lesson 3's numbers for the device with rightmost zero ``sigma`` (1/s).

    The samples ``freq_hz`` (Hz) and ``d`` of D, the seed's crossings and levels by hand, the
    seed rule's verdict, the clockwise turns of the *open* sampled curve, the end degree k,
    the turns of the closed curve (data + the arc's k/2 + the short tails) and, beside them,
    :func:`apsam.assess.assess` and the exact count.
    """
    dev, z = lesson_device(sigma)
    resp = synthetic.admittance_response(dev, plan_hz(step_hz), F1_HZ)
    a = assess(resp, lesson_grid())
    # D computed here from the samples (no axis poles on an R-L grid, both sides sampled), so
    # the hand count does not depend on what the assessment keeps
    f = resp.freq_hz
    d = determinant(resp, lesson_grid())
    cross = seed_crossings(f, d)
    levels = hand_levels([t for _, t in cross])
    k = end_degree_estimate(f, d)
    open_turns = clockwise_turns(d, closed=False)
    return {"assessment": a, "freq_hz": f, "d": d,
            "exact_zero": complex(z), "exact_rhp_zeros": exact_rhp_zeros(dev),
            "crossings": cross, "levels": levels, "seed_rule_stable": seed_rule_stable(levels),
            "open_turns": open_turns, "degree": k,
            "closed_turns": open_turns + closing_turns(d, round(k))}


def idta_view(sigma: float = -0.5, step_hz: float = 1.0) -> Figure:
    """Callback: DT curves, the by-hand IDTA beside apsam's, for rightmost zero ``sigma``."""
    c = idta_case(sigma, step_hz)
    a = c["assessment"]
    fig = Figure(figsize=(10, 4.0))
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.14, top=0.84, wspace=0.25)
    ax1, ax2 = fig.subplots(1, 2)
    plot_dt_curves(a, ax=ax1, fmin_hz=20.0, fmax_hz=80.0)
    plot_idta(a, ax=ax2)
    lv = c["levels"]
    if lv:
        ax2.plot(np.arange(1, len(lv) + 1), lv, "x--", color="tab:purple", ms=8,
                 label="by hand (seed's rule)")
    ax2.legend(loc="best", fontsize=8)
    fig.suptitle(f"exact zero {c['exact_zero'].real:+.2f} 1/s ({c['exact_rhp_zeros']} RHP); "
                 f"seed rule: {'stable' if c['seed_rule_stable'] else 'unstable'}; "
                 f"open curve {c['open_turns']:+.2f} turns + arc and tails = "
                 f"{c['closed_turns']:+.2f}", fontsize=10)
    return fig


# --------------------------------------------------------------------------------------------
# Lesson 4: the critical pole and the sweep interval
# --------------------------------------------------------------------------------------------
ESTIMATORS = ("linear", "cubic", "lagrange", "yfit")


def with_noise(response: FrequencyResponse, level: float, seed: int = 0) -> FrequencyResponse:
    """``Y (1 + e)`` per entry, ``Re e`` and ``Im e`` independent normal of standard deviation
    ``level`` (dimensionless); the convention of ``assess(noise_rel=...)``."""
    rng = np.random.default_rng(seed)
    shape = response.matrix.shape
    e = level * (rng.standard_normal(shape) + 1j * rng.standard_normal(shape))
    return response.replace(matrix=response.matrix * (1.0 + e))


def estimator_table(sigma: float = 0.26, steps: Sequence[float] = (2.0, 1.0, 0.5),
                    estimators: Sequence[str] = ESTIMATORS, noise: float = 0.0,
                    seed: int = 0) -> list[dict]:
    """Critical-pole estimates of every estimator at every sweep interval (Hz).

    Each row: ``step_hz``, ``estimator``, ``zero`` (complex rad/s or None), ``exact`` (the
    exact zero of the MSD branch nearer the estimate), the errors ``err_real`` (1/s) and
    ``err_imag`` (rad/s) against it.
    """
    dev, z = lesson_device(sigma)
    # a dq mode shows as two MSD zeros, z and its mirror sigma + j(2 w1 - w): an estimate
    # is judged against the nearer one
    pair = (complex(z), complex(z.real, 4.0 * np.pi * F1_HZ - z.imag))
    rows = []
    for step in steps:
        resp = synthetic.admittance_response(dev, plan_hz(step), F1_HZ)
        if noise > 0:
            resp = with_noise(resp, noise, seed)
        for name in estimators:
            cp = estimate_critical_pole(resp, lesson_grid(), estimator=name, noise_rel=noise)
            zero = None if cp is None else cp.zero
            ref = pair[0] if zero is None else min(pair, key=lambda p: abs(p.imag - zero.imag))
            rows.append({"step_hz": float(step), "estimator": name, "zero": zero,
                         "exact": ref,
                         "err_real": None if zero is None else abs(zero.real - ref.real),
                         "err_imag": None if zero is None else abs(zero.imag - ref.imag)})
    return rows


def critical_pole_view(step_hz: float = 1.0, noise: float = 0.0, sigma: float = 0.26) -> Figure:
    """Callback: where each estimator puts the critical zero at one sweep interval, and the
    real-part errors of all estimators at 2, 1 and 0.5 Hz."""
    rows = estimator_table(sigma, steps=sorted({2.0, 1.0, 0.5, float(step_hz)}, reverse=True),
                           noise=noise)
    exact = lesson_device(sigma)[1]
    fig = Figure(figsize=(10, 4.0))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14, top=0.86, wspace=0.3)
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot([exact.real] * 2, [exact.imag, 4.0 * np.pi * F1_HZ - exact.imag], "o", mfc="none",
             mec="k", ms=12, label="exact zero and its MSD mirror")
    markers = dict(zip(ESTIMATORS, "svD^", strict=True))
    for r in rows:
        if r["step_hz"] == float(step_hz) and r["zero"] is not None:
            ax1.plot([r["zero"].real], [r["zero"].imag], markers.get(r["estimator"], "."),
                     label=r["estimator"])
    ax1.axvline(0, color="0.3", lw=0.6)
    ax1.set_xlabel("\u03c3 (1/s)")
    ax1.set_ylabel("\u03c9 (rad/s)")
    ax1.set_title(f"estimates at {step_hz:g} Hz, noise {noise:g}", fontsize=9)
    ax1.legend(fontsize=8)
    ax1.grid(True, lw=0.3)
    for name in ESTIMATORS:
        pts = [(r["step_hz"], r["err_real"]) for r in rows
               if r["estimator"] == name and r["err_real"] is not None]
        if pts:
            x, y = zip(*pts, strict=True)
            ax2.semilogy(x, np.maximum(y, 1e-8), markers[name] + "-", label=name)
    ax2.set_xlabel("sweep interval (Hz)")
    ax2.set_ylabel("|error of \u03c3| (1/s)")
    ax2.invert_xaxis()
    ax2.set_title("error of the real part against the exact zero", fontsize=9)
    ax2.legend(fontsize=8)
    ax2.grid(True, lw=0.3, which="both")
    return fig


# The same study on the simulated DFIG (needs the simulator)
SIM = "paper-sim"


def sim_plan_hz(step_hz: float = 0.5) -> list[float]:
    """The seed's bands (10 Hz out to +-1000 Hz, 5 Hz out to +-200 Hz) with ``step_hz`` in
    [0, 100) Hz, f1 left out (Hz)."""
    f = np.concatenate([np.arange(-1000.0, -200.0, 10.0), np.arange(-200.0, 0.0, 5.0),
                        np.arange(0.0, 100.0, step_hz), np.arange(100.0, 200.0, 5.0),
                        np.arange(200.0, 1000.5, 10.0)])
    return [float(x) for x in f if abs(x - F1_HZ) > 1e-9]


@functools.lru_cache(maxsize=8)
def sim_sweep(krp: float, step_hz: float = 0.5) -> FrequencyResponse:
    """Virtual sweep of ``paper-sim`` with the RSC current-loop gain ``krp`` (pu), ``step_hz``
    in [0, 100) Hz (cached: a slider may come back to a value)."""
    import emt

    sc = emt.load_scenario(SIM, overrides=[f"rsc.kp={krp!r}"])
    return models.run_sweep(sc, sim_plan_hz(step_hz), workers=1)


def subsample(y: FrequencyResponse, step_hz: float, band_hz=(0.0, 100.0)) -> FrequencyResponse:
    """Keep the samples outside ``band_hz`` and, inside it, those on a ``step_hz`` grid:
    a coarser sweep from a finer one (its frequencies are a subset)."""
    f = y.freq_hz
    inside = (f >= band_hz[0]) & (f < band_hz[1])
    on_grid = np.abs(f / step_hz - np.round(f / step_hz)) < 1e-9
    return y.select(~inside | on_grid)


def sim_eigen_zero(krp: float, near: complex) -> complex:
    """The linearised ``paper-sim``'s rightmost oscillatory mode as an MSD zero on the branch
    nearest ``near`` (rad/s): the reference for the sweep-based estimates."""
    import emt

    sc = emt.load_scenario(SIM, overrides=[f"rsc.kp={krp!r}"])
    ev = complex(emt.closed_loop_eigen(sc).critical_oscillatory().eigenvalue)
    return msd_zero_of(ev, near)


def dfig_estimator_table(krp: float = 0.1, steps: Sequence[float] = (2.0, 1.0, 0.5),
                         estimators: Sequence[str] = ESTIMATORS) -> list[dict]:
    """:func:`estimator_table` on the swept ``paper-sim`` DFIG, against its eigenvalue."""
    import emt

    y = sim_sweep(float(krp), min(0.5, min(steps)))
    grid = models.grid_impedance(emt.load_scenario(SIM, overrides=[f"rsc.kp={krp!r}"]))
    rows = []
    for step in steps:
        ys = subsample(y, step)
        for name in estimators:
            cp = estimate_critical_pole(ys, grid, estimator=name)
            zero = None if cp is None else cp.zero
            ref = None if zero is None else sim_eigen_zero(krp, zero)
            rows.append({"step_hz": float(step), "estimator": name, "zero": zero,
                         "exact": ref,
                         "err_real": None if zero is None else abs(zero.real - ref.real),
                         "err_imag": None if zero is None else abs(zero.imag - ref.imag)})
    return rows


def dfig_critical_pole_view(krp: float = 0.1, step_hz: float = 1.0) -> Figure:
    """Callback: the estimators on the swept DFIG at ``krp``: the estimates at ``step_hz``
    beside the eigenvalue, and every estimator's error at 2, 1 and 0.5 Hz."""
    rows = dfig_estimator_table(krp)
    fig = Figure(figsize=(10, 4.0))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14, top=0.86, wspace=0.3)
    ax1, ax2 = fig.subplots(1, 2)
    markers = dict(zip(ESTIMATORS, "svD^", strict=True))
    shown = [r for r in rows if r["step_hz"] == float(step_hz) and r["zero"] is not None]
    refs = {complex(r["exact"]) for r in shown}
    ax1.plot([z.real for z in refs], [z.imag for z in refs], "o", mfc="none", mec="k", ms=12,
             label="eigenvalue (linearised model)")
    for r in shown:
        ax1.plot([r["zero"].real], [r["zero"].imag], markers[r["estimator"]],
                 label=r["estimator"])
    ax1.axvline(0, color="0.3", lw=0.6)
    ax1.set_xlabel("\u03c3 (1/s)")
    ax1.set_ylabel("\u03c9 (rad/s)")
    ax1.set_title(f"paper-sim, Krp = {krp:g}: estimates at {step_hz:g} Hz", fontsize=9)
    ax1.legend(fontsize=8)
    ax1.grid(True, lw=0.3)
    for name in ESTIMATORS:
        pts = [(r["step_hz"], r["err_real"]) for r in rows
               if r["estimator"] == name and r["err_real"] is not None]
        if pts:
            x, yv = zip(*pts, strict=True)
            ax2.semilogy(x, np.maximum(yv, 1e-6), markers[name] + "-", label=name)
    ax2.set_xlabel("sweep interval (Hz)")
    ax2.set_ylabel("|error of \u03c3| (1/s)")
    ax2.invert_xaxis()
    ax2.set_title("error of the real part against the eigenvalue", fontsize=9)
    ax2.legend(fontsize=8)
    ax2.grid(True, lw=0.3, which="both")
    return fig


# --------------------------------------------------------------------------------------------
# Lesson 5: series compensation of paper-hil (needs the simulator)
# --------------------------------------------------------------------------------------------
HIL = "paper-hil"


def hil_scenario(cs_uf: float):
    """The ``paper-hil`` scenario with series capacitance ``cs_uf`` (uF, 35 kV side)."""
    import emt

    return emt.load_scenario(HIL, overrides=[f"grid.cs={cs_uf * 1e-6!r}"])


def hil_grid(cs_uf: float) -> SeriesRLC:
    """The grid of ``paper-hil`` at ``cs_uf`` (uF) as the assessment sees it (SI, 0.69 kV)."""

    return models.grid_impedance(hil_scenario(cs_uf))


def hil_sweep(plan="seed", workers: int = 1) -> FrequencyResponse:
    """The virtual frequency sweep of the ``paper-hil`` DFIG (against an ideal source: the
    result does not depend on the series capacitor)."""

    return models.run_sweep(hil_scenario(1000.0), plan, workers=workers)


def msd_zero_of(eigenvalue: complex, near: complex, f1_hz: float = F1_HZ) -> complex:
    """The MSD zero ``sigma + j(w1 +- |w_d|)`` of a dq eigenvalue ``sigma +- j w_d`` on the
    branch nearest ``near`` (rad/s)."""
    w1 = 2 * np.pi * f1_hz
    pair = [complex(eigenvalue.real, w1 + abs(eigenvalue.imag)),
            complex(eigenvalue.real, w1 - abs(eigenvalue.imag))]
    return min(pair, key=lambda z: abs(z.imag - complex(near).imag))


def hil_eigenvalue(cs_uf: float) -> complex:
    """The rightmost oscillatory eigenvalue of the linearised ``paper-hil`` (dq frame, 1/s and
    rad/s): the truth the sweep-based verdict is judged against."""
    import emt

    return complex(emt.closed_loop_eigen(hil_scenario(cs_uf)).critical_oscillatory().eigenvalue)


def compensation_case(y: FrequencyResponse, cs_uf: float) -> dict:
    """Assess the swept ``paper-hil`` DFIG on the line with ``cs_uf`` (uF)."""
    a = assess(y, hil_grid(cs_uf))
    cp = a.critical_pole
    return {"cs_uf": float(cs_uf), "assessment": a, "stable": a.stable,
            "rhp_zeros": a.rhp_zeros, "resolved": a.resolved,
            "critical_pole": None if cp is None else cp.zero}


def compensation_table(y: FrequencyResponse, cs_list: Sequence[float]) -> list[dict]:
    """:func:`compensation_case` for each capacitance, plus the eigenvalue reference."""
    rows = []
    for cs in cs_list:
        row = compensation_case(y, cs)
        ev = hil_eigenvalue(cs)
        row["eigen_zero"] = (msd_zero_of(ev, row["critical_pole"])
                             if row["critical_pole"] is not None else None)
        row["eigen_stable"] = ev.real < 0
        rows.append(row)
    return rows


def compensation_view(y: FrequencyResponse, cs_uf: float = 800.0) -> Figure:
    """Callback: DT curves (0-15 Hz) and IDTA of the swept DFIG at ``cs_uf`` (uF)."""
    c = compensation_case(y, cs_uf)
    a = c["assessment"]
    fig = Figure(figsize=(10, 4.0))
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.14, top=0.84, wspace=0.25)
    ax1, ax2 = fig.subplots(1, 2)
    plot_dt_curves(a, ax=ax1, fmin_hz=0.0, fmax_hz=15.0)
    plot_idta(a, ax=ax2)
    ax2.legend(loc="best", fontsize=8)
    cp = c["critical_pole"]
    cp_txt = "none" if cp is None else f"{cp.real:+.3f} {cp.imag:+.2f}j 1/s"
    fig.suptitle(f"Cs = {cs_uf:g} uF: critical pole {cp_txt}", fontsize=10)
    return fig


def boundary(fun: Callable[[float], float], lo: float, hi: float, tol: float) -> float:
    """Bisection for the sign change of ``fun`` in ``[lo, hi]`` (e.g. uF) to ``tol``.

    Raises ValueError when ``fun(lo)`` and ``fun(hi)`` have the same sign.
    """
    f_lo, f_hi = fun(lo), fun(hi)
    if np.sign(f_lo) == np.sign(f_hi):
        raise ValueError(f"no sign change between {lo:g} and {hi:g}")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        f_mid = fun(mid)
        if np.sign(f_mid) == np.sign(f_lo):
            lo, f_lo = mid, f_mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def hil_critical_pole(y: FrequencyResponse, cs_uf: float) -> complex | None:
    """The critical pole (rad/s) of the swept DFIG on the line with ``cs_uf`` (uF), from the
    assessment's default critical-pole estimator alone (no verdict: cheaper in a loop)."""
    cp = estimate_critical_pole(y, hil_grid(cs_uf))
    return None if cp is None else cp.zero


def hil_boundary_from_sweep(y: FrequencyResponse, lo_uf: float = 800.0, hi_uf: float = 1000.0,
                            tol_uf: float = 2.0) -> float:
    """The capacitance (uF) where the sweep's critical pole crosses the axis (bisection)."""
    def sigma(cs):
        cp = hil_critical_pole(y, cs)
        if cp is None:
            raise ValueError(f"no critical pole at Cs = {cs:g} uF")
        return cp.real

    return boundary(sigma, lo_uf, hi_uf, tol_uf)


def hil_boundary_from_eigen(lo_uf: float = 800.0, hi_uf: float = 1000.0,
                            tol_uf: float = 2.0) -> float:
    """The same boundary (uF) from the linearised model's eigenvalues (the reference)."""
    return boundary(lambda cs: hil_eigenvalue(cs).real, lo_uf, hi_uf, tol_uf)
