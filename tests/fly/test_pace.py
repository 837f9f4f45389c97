"""The fleet pace law (gcs.fly.pace): plain functions and the Pace state, and which vehicles'
lags it follows (gcs.fly.conformance_loop.paces); no flight.

The closed-loop tests fly one late vehicle against the pace: it follows the paced clock and
makes up its lag on it over 3 s (as mission mode's speed correction does), no faster than what
it can fly (``cap``, plan seconds per flight second).
"""

import numpy as np
import pytest

from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.errors import InputError
from gcs.fly.conformance import conformance, pad_window_s
from gcs.fly.conformance_loop import paces
from gcs.fly.options import FlyOptions
from gcs.fly.pace import (
    MAX_CATCH_UP_RATE,
    Pace,
    PaceLaw,
    advance,
    own_rate,
    pace_law,
    target_rate,
    wanted_slow_down_s,
)

LAW = PaceLaw(dead_band_s=0.5, gain_per_s=1.0, min_rate=0.5, max_rate_change_per_s=0.1,
              max_rate=1.2)


def fly_late_vehicle(law, cap, t_end_s, dt=0.05):
    """(pace, per tick: t, slow-down, vehicle's lateness against the unpaced clock, lag on
    the paced clock, rate)."""
    p = Pace(law)
    s, t, rows = 0.0, 0.0, []
    while t < t_end_s:
        tau = p.at(t)
        lag = tau - s
        p.steer(t, lag)
        rows.append((t, p.slow_down_s, t - s, lag, p.rate))
        s += min(cap(t), p.rate * (1.0 + max(lag, 0.0) / 3.0)) * dt
        t += dt
    return p, np.array(rows)


def test_wanted_slow_down_is_the_lateness_beyond_the_dead_band_never_below_zero():
    # slowed 2 s, the latest vehicle 1.5 s late on that clock: 3.5 s late in all, 3.0 wanted
    assert wanted_slow_down_s(2.0, 1.5, LAW) == pytest.approx(3.0)
    np.testing.assert_allclose(wanted_slow_down_s(np.array([0.0, 0.0, 2.0, 2.0]),
                                                  np.array([0.3, 0.5, 0.0, -3.0]), LAW),
                               [0.0, 0.0, 1.5, 0.0])


def test_target_rate_brakes_into_the_wanted_slow_down():
    assert target_rate(1.0, 1.0, LAW) == 1.0
    # far from it: as fast as the bounded change can still stop at it, sqrt(2 a e)
    assert target_rate(0.0, 0.8, LAW) == pytest.approx(1.0 - np.sqrt(2 * 0.1 * 0.8))
    # close to it: linear
    assert target_rate(0.0, 0.1, LAW) == pytest.approx(0.9)
    # giving back: above 1, bounded
    assert target_rate(3.0, 2.95, LAW) == pytest.approx(1.05)
    assert target_rate(3.0, 2.5, LAW) == pytest.approx(1.2)  # sqrt(2 a 0.5) = 0.32, capped
    np.testing.assert_allclose(target_rate(np.zeros(2), np.array([50.0, -50.0]), LAW),
                               [0.5, 1.2])


def test_advance_integrates_the_ramp_exactly():
    # from 1 toward 0.5 at 0.1/s: 5 s of ramp (plan time 3.75 s), then 5 s at 0.5 (2.5 s)
    tau, r = advance(0.0, 1.0, 0.5, 10.0, 0.1)
    assert r == pytest.approx(0.5)
    assert tau == pytest.approx(3.75 + 2.5)
    tau_s, r_s = 0.0, 1.0
    for _ in range(1000):
        tau_s, r_s = advance(tau_s, r_s, 0.5, 0.01, 0.1)
    assert tau_s == pytest.approx(tau) and r_s == pytest.approx(r)


def test_plan_time_never_runs_backwards_nor_ahead_and_rate_change_is_bounded():
    p = Pace(LAW)
    rng = np.random.default_rng(1)
    t, last_tau, last_rate = 0.0, 0.0, 1.0
    rates = []
    for _ in range(800):
        t += 0.25
        p.steer(t, float(rng.uniform(-3, 4)))
        tau = p.at(t)
        assert last_tau <= tau <= t
        assert 0.5 - 1e-12 <= p.rate <= 1.2 + 1e-12
        assert abs(p.rate - last_rate) <= 0.1 * 0.25 + 1e-12
        last_tau, last_rate = tau, p.rate
        rates.append(p.rate)
    assert min(rates) < 0.9 and max(rates) > 1.05  # both ways exercised
    assert p.at(t - 5.0) == last_tau  # an earlier time does not undo plan time


def test_a_lag_the_vehicle_cannot_make_up_is_absorbed_with_the_smallest_slow_down():
    # 4 s lost in the first 10 s (it flies 0.6 of the plan's pace), then it flies the plan's
    # own pace and no faster: the fleet waits 4 s less the dead band, never more than the
    # vehicle is really late
    law = PaceLaw(dead_band_s=0.5, min_rate=0.5, max_rate_change_per_s=0.1, max_rate=1.2)
    p, rows = fly_late_vehicle(law, lambda t: 0.6 if t < 10.0 else 1.0, 60.0)
    _, slow, late, lag, rate = rows.T
    # (it also lost some while the slowed clock slowed it, before the rate was back at 1)
    assert 4.0 <= late[-1] < 4.5
    assert p.slow_down_s == pytest.approx(late[-1] - 0.5, abs=0.1)
    assert np.all(slow <= late + 1e-9)
    assert p.max_slow_down_s <= late[-1]
    assert lag[-1] == pytest.approx(0.5, abs=0.1) and rate[-1] == pytest.approx(1.0, abs=1e-3)
    # a rate that followed the lag alone (slowing to 0.5 at a lag of 1 s) kept the late
    # vehicle's commands slowed too and held the fleet back for as long as it lagged
    assert p.report()["slow_down_s"] == pytest.approx(p.slow_down_s, abs=1e-3)


def test_a_vehicle_that_catches_up_gets_the_fleet_back_on_the_clock():
    # the same 4 s lost, then it can fly 1.15 of the plan's pace: the slow-down is given
    # back (rate above 1, within max_rate) until the plan clock is the flight clock again
    law = PaceLaw(dead_band_s=0.5, min_rate=0.5, max_rate_change_per_s=0.1, max_rate=1.2)
    p, rows = fly_late_vehicle(law, lambda t: 0.6 if t < 10.0 else 1.15, 90.0)
    _, slow, late, _, _ = rows.T
    assert late[-1] < 0.6 and p.slow_down_s < 0.05
    assert 1.05 < p.max_rate_seen <= 1.2 + 1e-9
    assert np.all(slow <= late + 1e-9) and np.all(slow >= -1e-9)
    # without catch-up (max_rate 1) the same vehicle catches up with the slowed clock only
    p1, _ = fly_late_vehicle(PaceLaw(dead_band_s=0.5, min_rate=0.5,
                                     max_rate_change_per_s=0.1), lambda t: 0.6 if t < 10.0
                             else 1.15, 90.0)
    assert p1.slow_down_s > 3.0 and p1.max_rate_seen == 1.0


def test_off_is_the_flight_clock():
    p = Pace(None)
    p.steer(3.0, 10.0)
    assert p.at(7.5) == 7.5 and p.rate == 1.0
    assert p.report()["slow_down_s"] == 0.0 and p.report()["mode"] == "off"


def test_no_lag_reading_keeps_the_slow_down():
    p, _ = fly_late_vehicle(LAW, lambda t: 0.6 if t < 10.0 else 1.0, 30.0)
    d = p.slow_down_s
    for k in range(1, 200):
        p.steer(30.0 + 0.1 * k, None)
    assert p.slow_down_s == pytest.approx(d, abs=0.02)


def test_law_from_a_plan_respects_its_profile():
    law = pace_law(1.0, max_speed_m_s=8.0, accel_h_m_s2=3.0, profile_speed_h_m_s=9.0)
    assert law.dead_band_s == pytest.approx(0.5)
    # the rate's change adds at most 1/4 of the profile's acceleration at the plan's speed
    assert law.max_rate_change_per_s * 8.0 == pytest.approx(0.25 * 3.0)
    # no giving back unless asked for ...
    assert law.max_rate == 1.0
    # ... and then no faster than the profile's speed over the plan's fastest leg
    assert pace_law(1.0, max_speed_m_s=8.0, accel_h_m_s2=3.0, max_rate=1.5,
                    profile_speed_h_m_s=9.0).max_rate == pytest.approx(9.0 / 8.0)
    assert pace_law(1.0, max_speed_m_s=5.0, accel_h_m_s2=3.0, max_rate=1.1,
                    profile_speed_h_m_s=12.0).max_rate == pytest.approx(1.1)
    assert pace_law(1.0, max_speed_m_s=5.0, accel_h_m_s2=3.0, max_rate=2.0,
                    profile_speed_h_m_s=12.0).max_rate == MAX_CATCH_UP_RATE
    assert pace_law(1.0, max_speed_m_s=12.0, accel_h_m_s2=3.0, max_rate=1.2,
                    profile_speed_h_m_s=10.0).max_rate == 1.0
    assert pace_law(1.0, max_speed_m_s=5.0, accel_h_m_s2=3.0, max_rate=1.2).max_rate == 1.0
    with pytest.raises(ValueError):
        PaceLaw(min_rate=0.0)
    with pytest.raises(ValueError):
        PaceLaw(max_rate=0.9)


def test_the_vehicle_the_fleet_waits_for_flies_its_own_pace():
    # the latest: within the dead band (not waited for) the fleet's rate, from 1.25 bands on
    # its plan's own, linear between
    lags = np.array([-1.0, 0.5, 0.5625, 0.625, 3.0])
    np.testing.assert_allclose(own_rate(0.6, lags, lags, LAW), [0.6, 0.6, 0.8, 1.0, 1.0])
    assert own_rate(1.1, 3.0, 3.0, LAW) == pytest.approx(1.1)  # giving back: the fleet's rate
    # a vehicle late too but not the latest slows with the fleet (else it runs ahead of the
    # vehicle everyone waits for and the relative timing is lost)
    np.testing.assert_allclose(own_rate(0.6, np.array([2.0, 2.875, 3.0]), 3.0, LAW),
                               [0.6, 0.8, 1.0])
    p = Pace(LAW)
    assert p.own_rate(0, 3.0) == 1.0  # no lag read yet: the fleet's rate
    t = 0.0
    for _ in range(100):  # the fleet slows for vehicle 0, 3 s late; vehicle 1 is 2 s late
        t += 0.25
        p.steer(t, 3.0)
        mine, other = p.own_rate(0, 3.0), p.own_rate(1, 2.0)
    assert p.rate < 0.6 and mine == 1.0 and other == pytest.approx(p.rate)
    assert Pace(None).own_rate(0, 3.0) == 1.0


def test_own_rate_changes_as_boundedly_as_the_fleets():
    # a timing error that jumps at every tick (a waypoint's matching) moves the own rate by
    # no more than the fleet's rate may change
    p = Pace(LAW)
    t, last = 0.0, 1.0
    for i in range(200):
        t += 0.25
        p.steer(t, 3.0)
        r = p.own_rate(0, 3.0 if i % 2 else 0.2)
        assert abs(r - last) <= LAW.max_rate_change_per_s * 0.25 + 1e-12
        last = r


def test_a_vehicle_trailing_by_a_steady_delay_is_waited_for_once():
    # its commands follow a clock c (the fleet's rate, or its own); it flies 1.5 s behind
    # them (a steady lag of its autopilot). Slowed with the fleet, it trails the slowed clock
    # by as much and the fleet slows for as long as it flies; flying its own pace while the
    # fleet waits for it, the fleet waits once, about 1.5 s less the dead band (gcs fly's
    # default law: no giving back)
    law = PaceLaw(dead_band_s=0.5, min_rate=0.5, max_rate_change_per_s=0.1)

    def fly(own):
        p, t, dt, c = Pace(law), 0.0, 0.05, 0.0
        while t < 60.0:
            lag = p.at(t) - (c - 1.5)
            p.steer(t, lag)
            c += (p.own_rate(0, lag) if own else p.rate) * dt
            t += dt
        return p

    assert fly(own=False).slow_down_s > 20.0
    waited = fly(own=True)
    assert 1.5 - 0.5 <= waited.slow_down_s <= 1.5


def test_a_vehicle_over_its_landing_spot_adds_no_lag_to_the_pace():
    # plan: climb 0-3 s, 50 m east at 5 m/s (3-13 s), over its landing spot from 13 s on,
    # descending to 17 s. 2 s late on the leg it is waited for; 2 s "late" over its spot
    # (descending at its autopilot's rate, slower than the plan's) it is not.
    plan = Trajectory([0.0, 3.0, 13.0, 17.0],
                      np.array([(0, 0, 0), (0, 0, 6), (50, 0, 6), (50, 0, 0)], float),
                      GeodeticOrigin(47.0, 8.0, 500.0), "a")
    landing = pad_window_s(plan)[1]
    assert landing == pytest.approx(13.0)

    def lag(at_t_s, plan_t_s, **kw):
        c = conformance(plan, plan.position_at(at_t_s), plan_t_s)
        counts = paces(plan_t_s, c.planned_t_s, first_air_s=0.0, last_s=landing,
                       **{"fell_back": False, **kw})
        return counts, c.timing_error_s

    counts, err = lag(8.0, 10.0)
    assert counts and err == pytest.approx(2.0, abs=0.05)
    counts, err = lag(15.0, 17.0)  # 3 m up over its spot, the plan already down
    assert not counts and err == pytest.approx(2.0, abs=0.05)
    assert not lag(8.0, 10.0, fell_back=True)[0]
    # nor before its plan departs
    assert not paces(-1.0, -1.0, first_air_s=0.0, last_s=landing, fell_back=False)


def test_own_rate_starts_again_from_the_fleets_after_a_gap():
    # vehicle 0 slows with the fleet (not the latest) for 7.5 s, then is not asked for 2.5 s
    # (held, or no speed item), then is the latest, 3 s late: its first answer is the fleet's
    # rate, then it moves as boundedly as the fleet's (the change allowed over the whole gap
    # let it jump from the fleet's 0.5 to 0.78 in one call; after a 5 s gap, to its own 1.0)
    p = Pace(LAW)
    t, last = 0.0, 1.0
    for i in range(60):
        t += 0.25
        p.steer(t, 3.0)
        if i < 30 or i >= 40:
            r = p.own_rate(0, 0.2 if i < 30 else 3.0)
            if i == 40:
                assert p.rate < 0.6 and r == pytest.approx(p.rate)
            else:
                assert abs(r - last) <= LAW.max_rate_change_per_s * 0.25 + 1e-12
            last = r
    assert last > p.rate + 0.2  # and it does fly its own pace again


@pytest.mark.parametrize("opts, name", [
    ({"pace_min_rate": 0.0}, "pace_min_rate"), ({"pace_min_rate": 1.5}, "pace_min_rate"),
    ({"pace_min_rate": float("nan")}, "pace_min_rate"),
    ({"pace_max_rate": 0.9}, "pace_max_rate"), ({"pace_max_rate": float("nan")}, "pace_max_rate"),
])
def test_fly_options_name_a_pace_rate_out_of_range(opts, name):
    with pytest.raises(InputError, match=name):
        FlyOptions(**opts)
    FlyOptions(pace_min_rate=1.0, pace_max_rate=1.2)  # the edges are fine
