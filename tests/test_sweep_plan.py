"""Frequency plans and injection design of the sweep (exact arithmetic, no simulation)."""

from fractions import Fraction

import numpy as np
import pytest

from emt.errors import InputError
from sweep.injection import (
    InjectionDesign,
    _pack_ints,
    _pack_sets,
    design_sweep,
    pack_offsets,
    spectra_at,
)
from sweep.plan import explicit_plan, frac_gcd, parse_freqs, seed_plan, uniform_plan


def test_parse_freqs_exact_decimals():
    assert parse_freqs("5,55.5,-300") == [Fraction(5), Fraction(111, 2), Fraction(-300)]
    # 0.1 steps stay exact: 0.1 * 10 is exactly 1, with no float drift at the last point
    f = parse_freqs("0:1:0.1")
    assert len(f) == 11 and f[-1] == 1 and f[3] == Fraction(3, 10)
    assert parse_freqs("-2:2:2,7") == [-2, 0, 2, 7]


@pytest.mark.parametrize("spec", ["", "a", "1:2", "1:2:0", "2:1:1", "1,,2"])
def test_parse_freqs_rejects(spec):
    with pytest.raises(InputError):
        parse_freqs(spec)


def test_seed_plan_spacings_and_f1_excluded():
    p = seed_plan(50)
    f = np.array([float(x) for x in p.freqs])
    assert f[0] == -1000 and f[-1] == 1000
    assert 50 not in f and p.excluded[0][0] == "50"
    d = np.diff(f)
    inner = (f[:-1] >= 0) & (f[1:] <= 100)
    assert set(d[inner]) == {1.0, 2.0}  # 2 Hz only across the left-out f1
    assert set(d[(f[:-1] >= -200) & (f[1:] <= 0)]) == {5.0}
    assert set(d[f[1:] > 200]) == {10.0}
    assert p.window_s == 1


def test_window_from_plan_resolution():
    assert uniform_plan("0.5", "-10", "10").window_s == 2
    assert explicit_plan("0.25,3").window_s == 4
    assert uniform_plan("10", "-100", "100").window_s == Fraction(1, 10)
    assert frac_gcd([Fraction(3, 2), Fraction(5, 4), 50]) == Fraction(1, 4)


def test_uniform_plan_rejects_bad_input():
    with pytest.raises(InputError):
        uniform_plan("0", "-10", "10")
    with pytest.raises(InputError):
        uniform_plan("1", "10", "-10")
    with pytest.raises(InputError):
        explicit_plan("50")  # only f1: nothing to measure


def _second_order_hits(offsets):
    s = set(offsets)
    return [(a, b) for a in offsets for b in offsets
            if (a + b) in s or (a != b and abs(a - b) in s)]


def test_pack_offsets_avoids_second_order_products():
    offs = [Fraction(k) for k in range(1, 60)]
    groups = pack_offsets(offs, 12)
    assert sorted(d for g in groups for d in g) == offs
    for g in groups:
        assert len(g) <= 12
        assert _second_order_hits(g) == []


@pytest.mark.parametrize("tricks", [
    dict(mirror=False, multitone=False, adaptive_step=False),
    dict(mirror=True, multitone=False, adaptive_step=False),
    dict(mirror=True, multitone=True, adaptive_step=False),
    dict(mirror=True, multitone=True, adaptive_step=True),
    dict(mirror=False, multitone=True, adaptive_step=True),
])
def test_design_is_consistent(tricks):
    plan = seed_plan(50)
    sd = design_sweep(plan, InjectionDesign(**tricks), dt_s=20e-6, dt_max_s=100e-6)
    f1 = plan.f1_hz
    for k, (fp, (_, ra, rb, mirrored)) in enumerate(zip(plan.freqs, sd.sources,
                                                       strict=True)):
        rep = sd.source_hz(k)
        assert rep > f1 and (fp == rep) != mirrored and (fp == rep or fp == 2 * f1 - rep)
        a, b = sd.runs[ra], sd.runs[rb]
        assert rep in a.tones_hz and 2 * f1 - rep in b.tones_hz
        assert rep not in b.tones_hz and 2 * f1 - rep not in a.tones_hz
        for r in (a, b):
            # every kept bin is an exact whole number of cycles in the window, and the
            # window a whole number of steps
            assert all((f * r.window_s).denominator == 1 for f in r.bins_hz)
            assert abs(float(r.window_s) / r.sample_s - r.n_window) < 1e-9
            assert abs(r.settle_s / r.sample_s - round(r.settle_s / r.sample_s)) < 1e-9
            # recorded fast enough: Nyquist above every bin and its second-order products
            f_top = max(abs(float(f)) for f in r.bins_hz)
            assert 0.5 / r.sample_s >= 2 * f_top + 50
            assert len(set(r.bins_hz)) == len(r.bins_hz)
            if tricks["adaptive_step"]:
                fmax = max(abs(float(f)) for f in r.bins_hz)
                assert r.dt_s <= min(100e-6, 1 / (40 * fmax)) * (1 + 1e-12)
    n_plain = 2 * len(plan)
    if not any(tricks.values()):
        assert len(sd.runs) == n_plain
    if tricks["mirror"] and not tricks["multitone"]:
        assert len(sd.runs) < 0.6 * n_plain


def test_spectra_at_exact_bins_no_leakage():
    window, dt = Fraction(1, 2), 1e-3
    t = np.arange(0, 800) * dt
    x = (2 - 1j) * np.exp(2j * np.pi * 6 * t) + 0.5j * np.exp(-2j * np.pi * 44 * t)
    got = spectra_at(t, x, [Fraction(6), Fraction(-44), Fraction(2)], 0.3, window, dt)
    np.testing.assert_allclose(got, [2 - 1j, 0.5j, 0], atol=1e-12)
    with pytest.raises(ValueError):
        spectra_at(t, x, [Fraction(1, 3)], 0.3, window, dt)


def _first_fit_reference(offsets, max_tones):
    """The planner's rule written out directly (the pre-integer implementation): offsets in
    increasing order, each into the first group where it collides with nothing, with the
    full second-order test of every member pair in exact fractions."""
    groups = []
    for d in sorted(offsets):
        for g in groups:
            clash = d in g or 2 * d in g or any((d - a) in g or (a + d) in g for a in g)
            if len(g) < max_tones and not clash:
                g.add(d)
                break
        else:
            groups.append({d})
    return [sorted(g) for g in groups]


@pytest.mark.parametrize("seed", range(6))
def test_integer_packing_equals_fraction_first_fit(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 300))
    ints = sorted(int(v) for v in rng.integers(1, 400, n))  # repeats included
    grid = Fraction(1, 4) if seed % 2 else Fraction(5)
    offs = [grid * k for k in ints]
    max_tones = int(rng.integers(1, 40))
    ref = _first_fit_reference(offs, max_tones)
    assert pack_offsets(offs, max_tones) == ref
    assert _pack_sets(ints, max_tones) == [[k / grid for k in g] for g in ref]
    assert _pack_ints([3 * k for k in ints], max_tones) == [
        [3 * k / grid for k in g] for g in ref]


#: Runs and simulated seconds of the default design (settle 1.5 s, 96 tones, steps up to
#: 50 us) as the pre-integer planner made them, measured with it before it was replaced
#: (issue 18): the integer planner must not need more.
PREVIOUS_PLANNER = {"seed": (16, 31.4), "1": (22, 55.0), "0.5": (44, 132.0019)}


@pytest.mark.parametrize("name", sorted(PREVIOUS_PLANNER))
def test_planner_no_more_runs_than_before(name):
    plan = seed_plan(50) if name == "seed" else uniform_plan(name, "-1000", "1000")
    sd = design_sweep(plan, InjectionDesign(settle_s=1.5), dt_s=20e-6, dt_max_s=50e-6)
    runs, sim = PREVIOUS_PLANNER[name]
    assert len(sd.runs) <= runs
    assert sum(r.t_end_s for r in sd.runs) <= sim + 1e-3
    # every plan frequency is measured, and no run holds a second-order collision
    assert len(sd.sources) == len(plan)
    f1k = plan.grid[2]
    for r in sd.runs[::2]:
        d = [k - f1k for k in r.tone_k]
        assert _second_order_hits(d) == []
