"""The fleet pace law (gcs.fly.pace): plain functions and the Pace state, no flight."""

import numpy as np
import pytest

from gcs.fly.pace import Pace, PaceLaw, advance, pace_law, target_rate

LAW = PaceLaw(dead_band_s=0.5, gain_per_s=1.0, min_rate=0.5, max_rate_change_per_s=0.1)


def test_target_rate_is_one_inside_the_dead_band_and_bounded_beyond():
    lags = np.array([-3.0, 0.0, 0.5, 0.75, 1.0, 5.0])
    np.testing.assert_allclose(target_rate(lags, LAW), [1.0, 1.0, 1.0, 0.75, 0.5, 0.5])
    assert target_rate(0.75, LAW) == pytest.approx(0.75)


def test_advance_integrates_the_ramp_exactly():
    # from 1 toward 0.5 at 0.1/s: 5 s of ramp (plan time 3.75 s), then 5 s at 0.5 (2.5 s)
    tau, r = advance(0.0, 1.0, 0.5, 10.0, 0.1)
    assert r == pytest.approx(0.5)
    assert tau == pytest.approx(3.75 + 2.5)
    # the same in many small steps
    tau_s, r_s = 0.0, 1.0
    for _ in range(1000):
        tau_s, r_s = advance(tau_s, r_s, 0.5, 0.01, 0.1)
    assert tau_s == pytest.approx(tau) and r_s == pytest.approx(r)


def test_plan_time_never_runs_backwards_and_rate_change_is_bounded():
    p = Pace(LAW)
    rng = np.random.default_rng(1)
    t, last_tau, last_rate = 0.0, 0.0, 1.0
    for _ in range(400):
        t += 0.25
        p.steer(t, float(rng.uniform(-1, 4)))
        tau = p.at(t)
        assert tau >= last_tau
        assert 0.5 - 1e-12 <= p.rate <= 1.0
        assert abs(p.rate - last_rate) <= 0.1 * 0.25 + 1e-12
        last_tau, last_rate = tau, p.rate
    assert p.at(t - 5.0) == last_tau  # an earlier time does not undo plan time


def test_lag_slows_the_plan_then_it_comes_back_to_full_rate():
    p = Pace(LAW)
    # the late vehicle stays 2 s behind for 20 s, then is back on the plan
    t = 0.0
    while t < 20.0:
        t += 0.25
        p.steer(t, 2.0)
    assert p.rate == pytest.approx(0.5)
    slowed = t - p.at(t)
    assert slowed > 5.0
    while t < 40.0:
        t += 0.25
        p.steer(t, 0.0)
    assert p.rate == pytest.approx(1.0)
    rep = p.report()
    assert rep["min_rate"] == pytest.approx(0.5)
    assert rep["slow_down_s"] == pytest.approx(t - p.at(t), abs=1e-3)
    assert rep["slow_down_s"] > slowed
    (start, end), = rep["paced_s"]
    assert 0.0 <= start < 1.0 and 20.0 < end < 27.0


def test_a_vehicle_catching_up_ends_the_pacing():
    # closed loop: the late vehicle flies at full rate, the plan slows: its lag shrinks
    p = Pace(LAW)
    late_by_s, t, dt = 3.0, 0.0, 0.25
    while t < 60.0:
        t += dt
        tau_before = p.at(t - dt)
        p.steer(t, late_by_s)
        late_by_s -= dt - (p.at(t) - tau_before)  # it flies plan time at 1 s per s
    assert late_by_s <= LAW.dead_band_s + 0.05
    assert p.rate == pytest.approx(1.0)


def test_off_is_the_flight_clock():
    p = Pace(None)
    p.steer(3.0, 10.0)
    assert p.at(7.5) == 7.5 and p.rate == 1.0
    assert p.report()["slow_down_s"] == 0.0 and p.report()["mode"] == "off"


def test_law_from_a_plan_respects_its_profile():
    law = pace_law(1.0, max_speed_m_s=12.0, accel_h_m_s2=3.0)
    assert law.dead_band_s == pytest.approx(0.5)
    assert target_rate(1.0, law) == pytest.approx(0.5)
    # the rate's change adds at most 1/4 of the profile's acceleration at the plan's speed
    assert law.max_rate_change_per_s * 12.0 == pytest.approx(0.25 * 3.0)
    with pytest.raises(ValueError):
        PaceLaw(min_rate=0.0)
