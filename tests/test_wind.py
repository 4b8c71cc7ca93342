"""Tests of emt.devices.dfig.wind: Heier's Cp curve, MPPT speed and the power split.

References are independent of the code under test: the curve's published optimum (Heier
1998 / the MATLAB "Wind Turbine" block documentation: Cp_max = 0.48 at lambda = 8.1 for
beta = 0), the cube law of an MPPT turbine, and the aerodynamic power 0.5 rho A v^3 Cp of a
turbine whose radius is sized for the rated point.
"""

import itertools
import math

import numpy as np
import pytest

import emt
from emt.devices.dfig.wind import Turbine, mppt_operating_point, optimum_tsr, power_coefficient
from emt.errors import InputError


def test_heier_optimum_matches_published_values():
    lam, cp = optimum_tsr(0.0)
    # published to two/three digits: 0.48 and 8.1
    assert cp == pytest.approx(0.48, abs=5e-3)
    assert lam == pytest.approx(8.1, abs=0.05)


def test_pitch_lowers_the_best_power_coefficient():
    # Heier's curve is not below the beta = 0 curve at every lambda (at low lambda a small
    # pitch can help), but its maximum falls with pitch: that is what pitch control uses
    best = [optimum_tsr(beta)[1] for beta in (0.0, 2.0, 5.0, 10.0)]
    assert all(b1 < b0 for b0, b1 in itertools.pairwise(best))


def test_cp_never_negative():
    assert np.all(power_coefficient(np.linspace(0.5, 30.0, 200), 0.0) >= 0.0)


def test_tracking_region_follows_the_cube_law():
    t = Turbine()
    p12 = mppt_operating_point(t.v_rated_m_s, t)
    assert p12.p_mech_pu == pytest.approx(1.0, rel=1e-12)
    assert p12.speed_pu == pytest.approx(t.speed_rated_pu, rel=1e-12)
    lam_opt, _ = optimum_tsr(0.0)
    for v in (7.0, 9.0, 11.0):  # speed above the minimum here: optimum lambda
        op = mppt_operating_point(v, t)
        assert op.tsr == pytest.approx(lam_opt, rel=1e-9)
        assert op.p_mech_pu == pytest.approx((v / t.v_rated_m_s) ** 3, rel=1e-9)
        assert op.speed_pu == pytest.approx(t.speed_rated_pu * v / t.v_rated_m_s, rel=1e-12)


def test_aerodynamic_power_of_a_sized_rotor():
    """P = 0.5 rho pi R^2 v^3 Cp(omega_t R / v) with R sized for the rated point."""
    t = Turbine()
    rho, p_rated = 1.225, 1.5e6  # any values: they cancel in the per-unit power
    lam_opt, cp_max = optimum_tsr(0.0)
    radius = math.sqrt(p_rated / (0.5 * rho * math.pi * t.v_rated_m_s**3 * cp_max))
    omega_t_rated = lam_opt * t.v_rated_m_s / radius  # rad/s at rated speed
    for v in (4.0, 5.0, 6.0, 10.0):
        op = mppt_operating_point(v, t)
        omega_t = omega_t_rated * op.speed_pu / t.speed_rated_pu  # fixed gearbox
        cp = power_coefficient(omega_t * radius / v, 0.0)
        p = 0.5 * rho * math.pi * radius**2 * v**3 * cp
        assert op.p_mech_pu == pytest.approx(p / p_rated, rel=1e-9)


def test_power_balance_and_clipping():
    t = Turbine()
    low = mppt_operating_point(4.0, t)
    assert low.speed_pu == t.speed_min_pu  # 1.2 * 4/12 = 0.4 < 0.5: clipped
    assert low.cp < optimum_tsr(0.0)[1]
    for v in (4.0, 6.0, 8.0, 12.0):
        op = mppt_operating_point(v, t)
        # lossless split: stator power times speed is the mechanical power
        assert op.p_stator_pu * op.speed_pu == pytest.approx(op.p_mech_pu, rel=1e-12)


@pytest.mark.parametrize("v", [2.0, 13.0, float("nan")])
def test_out_of_range_wind_is_an_input_error(v):
    with pytest.raises(InputError, match="wind speed"):
        mppt_operating_point(v)


def test_bad_turbine_is_an_input_error():
    with pytest.raises(InputError):
        Turbine(speed_min_pu=1.5)


def test_overrides_set_the_scenario_operating_point():
    op = mppt_operating_point(6.0)
    sc = emt.load_scenario("paper-sim", overrides=op.overrides())
    assert sc.params.operating.p_pu == op.p_stator_pu
    assert sc.params.operating.speed_pu == op.speed_pu
