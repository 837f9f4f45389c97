"""The simulator's own control laws: its S-curve legs, PX4's envelope, the leg-flight registry.

Checked against their definitions (integrated numerically here), not against the planner's
motion model (which :mod:`tests.sim.test_wpnav` and :mod:`tests.core.test_motion` compare the
simulator with).
"""

import math

import numpy as np
import pytest

from gcs.autopilot import ARDUPILOT, PX4, Px4
from gcs.core.trajectory import GeodeticOrigin
from gcs.sim.legs import (
    ArduCopterLegFlight,
    LegFlight,
    Px4LegFlight,
    leg_flight_for,
    px4_brake_speed_m_s,
    reach_m_s,
)
from gcs.sim.scurve_leg import INPUT_TC_S, SCurveLeg
from gcs.sim.vehicle import VehicleBody

A, J, RAMP = 2.5, 1.0, 2.0 * INPUT_TC_S  # ArduCopter's WPNAV_ACCEL, WPNAV_JERK, ramp


def _sampled(leg: SCurveLeg, dt: float = 1e-3):
    t = np.arange(0.0, leg.duration_s + dt, dt)
    p, v, a = np.array([leg.at(x) for x in t]).T
    return t, p, v, a


@pytest.mark.parametrize("length_m, speed_m_s", [(22.0, 10.0), (100.0, 8.0), (5.0, 3.0),
                                                 (0.4, 8.0), (60.0, 0.5)])
def test_a_leg_goes_from_rest_to_rest_within_its_limits(length_m, speed_m_s):
    leg = SCurveLeg.rest_to_rest(length_m, speed_m_s, A, J, RAMP)
    t, p, v, a = _sampled(leg)
    assert p[-1] == pytest.approx(length_m) and v[-1] == 0.0
    assert np.all(np.diff(p) >= -1e-12)  # never backwards
    assert v.max() <= min(speed_m_s, leg.peak_m_s) + 1e-9 and np.abs(a).max() <= A + 1e-9
    # the motion is continuous: speed is the slope of position, acceleration that of speed
    np.testing.assert_allclose(np.gradient(p, t)[1:-1], v[1:-1], atol=2e-3)
    np.testing.assert_allclose(np.gradient(v, t)[1:-1], a[1:-1], atol=5e-3)
    # the jerk never passes WPNAV_JERK
    assert np.abs(np.diff(a) / np.diff(t)).max() <= J + 1e-6


def test_a_short_leg_tops_out_where_its_speed_up_fills_half_of_it():
    # 22 m at WPNAV_ACCEL 2.5 m/s², WPNAV_JERK 1 m/s³ (the paper crossing's legs): ArduCopter
    # SITL topped out under 5 m/s whatever the commanded speed
    leg = SCurveLeg.rest_to_rest(22.0, 10.0, A, J, RAMP)
    assert 4.6 < leg.peak_m_s < 4.8
    p_half, v_half, _ = leg.at(0.5 * leg.duration_s)
    assert p_half == pytest.approx(11.0) and v_half == pytest.approx(leg.peak_m_s)
    assert leg.cruise_from_s == pytest.approx(leg.slow_down_from_s)  # no cruise


def test_a_change_in_the_cruise_reaches_the_new_speed_and_still_stops_at_the_end():
    leg = SCurveLeg.rest_to_rest(200.0, 5.0, A, J, RAMP)
    t0 = leg.cruise_from_s + 1.0
    new = leg.reshaped(t0, 8.0, A, J, RAMP)
    assert new is not None
    assert new.at(0.0)[:2] == pytest.approx(leg.at(t0)[:2])
    _, p, v, _ = _sampled(new)
    assert v.max() == pytest.approx(8.0) and p[-1] == pytest.approx(200.0) and v[-1] == 0.0
    # too little left of the leg: no change
    late = leg.slow_down_from_s - 0.5
    assert leg.reshaped(late, 8.0, A, J, RAMP) is None


def _change_m(v0: float, dv: float, a: float, j: float) -> float:
    """Distance of a jerk-limited change from v0 by dv, stepped through its jerk schedule
    (+j up to the acceleration, held, -j back to none; a short change never reaches a)."""
    ramp = min(a / j, math.sqrt(dv / j))
    hold = max(dv / (j * ramp) - ramp, 0.0)
    v, acc, x = v0, 0.0, 0.0
    for jerk, duration in ((j, ramp), (0.0, hold), (-j, ramp)):
        h = duration / 1000
        for _ in range(1000):  # constant jerk: each step exact
            x += v * h + acc * h * h / 2 + jerk * h ** 3 / 6
            v += acc * h + jerk * h * h / 2
            acc += jerk * h
    assert v == pytest.approx(v0 + dv)
    return x


@pytest.mark.parametrize("v0, length_m", [(0.0, 40.0), (2.0, 3.0), (1.0, 0.5), (5.0, 100.0)])
def test_reach_is_the_speed_a_jerk_limited_change_gets_to_in_the_length(v0, length_m):
    top = reach_m_s(v0, length_m, A, J)
    assert _change_m(v0, top - v0, A, J) == pytest.approx(length_m, rel=1e-9)


@pytest.mark.parametrize("end_m_s, d_m", [(0.0, 10.0), (3.0, 5.0), (1.0, 40.0)])
def test_px4_brakes_on_its_envelope(end_m_s, d_m):
    a, j = 3.0, 4.0
    v = px4_brake_speed_m_s(end_m_s, d_m, a, j)
    # computeMaxSpeedFromDistance: v^2 + (4 a^2 / j) v = 2 a d + v_end^2
    assert v * v + 4 * a * a / j * v == pytest.approx(2 * a * d_m + end_m_s ** 2)
    assert end_m_s <= v < math.sqrt(2 * a * d_m + end_m_s ** 2)  # slower than without jerk
    assert px4_brake_speed_m_s(end_m_s, 0.0, a, j) == end_m_s  # never below the end speed


def test_each_autopilot_flies_its_legs_its_own_way():
    home = GeodeticOrigin(47.0, 8.0, 400.0)
    rng = np.random.default_rng(0)

    class Px4Fork(Px4):
        pass

    kinds = [type(leg_flight_for(VehicleBody(fw, 1, home, rng)))
             for fw in (PX4, ARDUPILOT, Px4Fork())]
    assert kinds == [Px4LegFlight, ArduCopterLegFlight, Px4LegFlight]
    assert issubclass(Px4LegFlight, LegFlight) and issubclass(ArduCopterLegFlight, LegFlight)
