"""Lessons 1-3 of the teaching notebooks (:mod:`apsam.app.lessons.notebook`): the argument
principle, the MSD and frequency coupling, and the IDTA by hand, on a synthetic device
(:mod:`apsam.synthetic.devices`) whose exact closed-loop zeros are known.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from apsam.app.lessons.labels import spread_labels
from apsam.assess import assess
from apsam.determinant import determinant
from apsam.grid import SeriesRLC
from apsam.plots.assessment import plot_dt_curves, plot_idta
from apsam.synthetic import devices as synthetic

#: Fundamental of every synthetic lesson, Hz.
F1_HZ = 50.0
#: Series R-L grid of the synthetic lessons (ohm, H), as in ``examples/tutorial_figures.py``.
R_OHM, L_H = 0.05, 2e-3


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
    closed-loop zeros :func:`apsam.synthetic.devices.closed_loop_zeros_msd` gives exactly.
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


def dt_idta_figure(a, fmin_hz: float, fmax_hz: float) -> tuple[Figure, object]:
    """The lessons' two-panel view of an assessment ``a``: its DT curves over ``fmin_hz`` to
    ``fmax_hz`` (Hz; labels spread) beside its IDTA diagram; returns the figure and the IDTA
    axes (the callers add their own lines, legend and title there)."""
    fig = Figure(figsize=(10, 4.0))
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.14, top=0.84, wspace=0.25)
    ax1, ax2 = fig.subplots(1, 2)
    plot_dt_curves(a, ax=ax1, fmin_hz=fmin_hz, fmax_hz=fmax_hz)
    spread_labels(ax1)
    plot_idta(a, ax=ax2)
    return fig, ax2


def coupling_view(k: float = 1.0) -> Figure:
    """Callback: DT curves near f1 and the IDTA diagram with the coupling scaled by ``k``."""
    c = coupling_case(k)
    a = c["assessment"]
    fig, ax2 = dt_idta_figure(a, 35.0, 65.0)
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
    :mod:`apsam.winding.crossings` (no refinement near the origin), so the two can be compared.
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
    fig, ax2 = dt_idta_figure(a, 20.0, 80.0)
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


__all__ = ["COUPLING_SEED", "COUPLING_SIGMA", "F1_HZ", "L_H", "R_OHM", "argument_principle_case",
           "argument_principle_view", "clockwise_turns", "closing_turns", "coupling_case",
           "coupling_device", "coupling_scaled", "coupling_view", "end_degree_estimate",
           "exact_rhp_zeros", "hand_levels", "idta_case", "idta_view", "largest_phase_step",
           "lesson_device", "lesson_grid", "nyquist_contour", "plan_hz", "rational",
           "seed_crossings", "seed_rule_stable"]
