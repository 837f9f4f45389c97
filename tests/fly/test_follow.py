"""The trajectory follower: the setpoints it sends (start join, feed-forward, lead) and how
closely simulated vehicles fly a planned climb and cruise with them, in virtual time."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from gcs.autopilot import autopilot_for
from gcs.core.profile import BUILTIN
from gcs.core.trajectory import Trajectory, geodetic_to_enu
from gcs.deconflict.retime import retime
from gcs.fly.context import FleetState, FlightMissions, FlightPlans
from gcs.fly.follow import ACCEL_FF_MAX_H_M_S2, TrajectoryFollower, join_width_m
from gcs.fly.options import FlyOptions
from gcs.fly.pace import Pace
from tests.fly.plans import MARGINS, SEPARATION, TIMING_TOLERANCE_S, plan_bundle
from tests.fly.test_fly_sim import LOG_ONLY, ORIGIN, _bundle, _fly

TAKEOFF_M = 5.0


def _climb_and_cruise(autopilot: str, layer_m: float = 9.5) -> Trajectory:
    """Up from the pad to ``layer_m``, 60 m east, down: as the vehicle profile flies it (the
    densely sampled, jerk-limited flight a plan is made of)."""
    t = np.array([0.0, 4.0, 22.0, 26.0])
    p = np.array([(0.0, 0.0, 0.0), (0.0, 0.0, layer_m), (60.0, 0.0, layer_m), (60.0, 0.0, 0.0)])
    return retime(Trajectory(t, p, ORIGIN, "a"), BUILTIN[autopilot]).flown


def _follower(plan: Trajectory, *, autopilot: str = "ardupilot", latency_s: float = 0.0,
              held: bool = False, setpoint_hz: float = 20.0) -> TrajectoryFollower:
    link = SimpleNamespace(offboard=SimpleNamespace(supported=True),
                           autopilot=autopilot_for(autopilot),
                           telemetry=SimpleNamespace(state=SimpleNamespace(latency_s=latency_s)))
    ctx = SimpleNamespace(
        plans=FlightPlans(["a"], ORIGIN, [plan], [BUILTIN[autopilot]], SEPARATION, MARGINS,
                          TIMING_TOLERANCE_S), links=[link],
        opt=FlyOptions(takeoff_alt_m=TAKEOFF_M, setpoint_hz=setpoint_hz),
        state=FleetState(following=[True]),
        clock=SimpleNamespace(held=lambda k: held, plan_time_s=lambda k: 3.0, pace=Pace()),
        fleet=SimpleNamespace(time_scale=1.0))
    missions = FlightMissions([], [], [], [float(plan.enu_m[:, 2].max())])
    return TrajectoryFollower(ctx, missions)  # type: ignore[arg-type]


def _vertical_accel_m_s2(plan: Trajectory) -> float:
    v = np.diff(plan.enu_m[:, 2]) / np.diff(plan.t_s)
    return float(np.max(np.abs(np.diff(v)) / (0.5 * (plan.t_s[2:] - plan.t_s[:-2]))))


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_start_join_leaves_takeoff_height_smoothly_and_meets_the_climb(autopilot):
    plan = _climb_and_cruise(autopilot)
    f = _follower(plan, autopilot=autopilot)
    # the mission would take off to the 9.5 m layer; the follower only to --takeoff-alt-m
    assert f.start_alt_m(0) == TAKEOFF_M
    dt = 0.01
    t = np.arange(0.0, 12.0, dt)
    z = f.reference_enu_m(0, t)[:, 2]
    plan_z = plan.position_at(t)[:, 2]
    assert z[0] == pytest.approx(TAKEOFF_M)
    assert np.all(z >= TAKEOFF_M - 1e-9)  # never below takeoff height over the pad
    sp = [f.setpoint(0, float(s)) for s in t]
    v_up = -np.array([x[1][2] for x in sp])
    a_up = -np.array([x[2][2] for x in sp])
    assert v_up[0] == pytest.approx(0.0, abs=1e-9)
    assert np.max(np.abs(np.diff(v_up))) < 0.05  # velocity continuous: no step into the climb
    w = join_width_m(plan, TAKEOFF_M)
    assert w >= 1.0
    # the join asks for no more vertical acceleration than the vehicle's profile allows
    # (1 m/s² on ArduCopter; the plan itself uses its headroom's share of it; the centred
    # differences over the plan's chords read up to ~2 % more where the plan is at the limit)
    assert np.max(np.abs(a_up)) <= 1.03 * BUILTIN[autopilot].accel_v_m_s2
    assert _vertical_accel_m_s2(plan) <= BUILTIN[autopilot].accel_v_m_s2 * (1 + 1e-9)
    # it meets the plan and then is the plan; while joining it is within w / 4 of it
    joined = plan_z >= TAKEOFF_M + w
    assert joined.any()
    assert np.allclose(z[joined], plan_z[joined])
    climbing = (plan_z >= TAKEOFF_M - 0.01) & ~joined
    assert np.max(np.abs(z - plan_z)[climbing]) <= w / 4 + 0.02


def test_plan_cruising_at_takeoff_height_is_flown_at_it():
    # A plan whose first leg is at exactly takeoff height: the join has no room, the setpoint
    # is the plan (a join there would hold the vehicle above its plan all along).
    t = np.array([0.0, 2.0, 17.0, 19.0])
    plan = Trajectory(t, [(0, 0, 0), (0, 0, TAKEOFF_M), (60, 0, TAKEOFF_M), (60, 0, 0)], ORIGIN)
    f = _follower(plan)
    assert join_width_m(plan, TAKEOFF_M) == 0.0
    ts = np.linspace(0.0, 17.0, 200)
    z = f.reference_enu_m(0, ts)[:, 2]
    assert np.allclose(z, np.maximum(plan.position_at(ts)[:, 2], TAKEOFF_M))


def test_setpoints_carry_the_plans_velocity_and_acceleration():
    # The feed-forward is the plan's own motion: the velocities integrate to the positions
    # sent, the accelerations to the velocities, and the speed-up into the cruise peaks where
    # the plan's does (within the profile's WPNAV_ACCEL 2.5 m/s²).
    plan = _climb_and_cruise("ardupilot")
    f = _follower(plan)
    dt = 0.02
    t = np.arange(plan.start_s, plan.end_s + 1.0, dt)
    sp = [f.setpoint(0, float(s)) for s in t]
    pos = np.array([geodetic_to_enu(*x[0], ORIGIN) for x in sp])
    vel = np.array([(x[1][1], x[1][0], -x[1][2]) for x in sp])  # NED -> ENU
    acc = np.array([(x[2][1], x[2][0], -x[2][2]) for x in sp])
    assert np.allclose(pos, f.reference_enu_m(0, t), atol=1e-6)

    def integral(y):
        return np.concatenate([[np.zeros(3)], np.cumsum(0.5 * (y[1:] + y[:-1]) * dt, axis=0)])

    assert np.max(np.abs(pos[0] + integral(vel) - pos)) < 0.15
    assert np.max(np.abs(vel[0] + integral(acc) - vel)) < 0.1
    v_e = np.diff(plan.enu_m[:, 0]) / np.diff(plan.t_s)
    a_e = np.diff(v_e) / (0.5 * (plan.t_s[2:] - plan.t_s[:-2]))
    assert np.max(acc[:, 0]) == pytest.approx(np.max(a_e), rel=0.2)
    assert np.max(acc[:, 0]) <= BUILTIN["ardupilot"].accel_h_m_s2
    assert np.max(np.hypot(vel[:, 0], vel[:, 1])) == pytest.approx(
        float(np.max(np.hypot(*np.diff(plan.enu_m[:, :2], axis=0).T) / np.diff(plan.t_s))),
        rel=0.05)
    # past the end: held there, at rest
    assert np.allclose(vel[-1], 0.0) and np.allclose(acc[-1], 0.0)


def test_a_sharp_corner_gets_bounded_acceleration_and_a_held_vehicle_none():
    t = np.array([0.0, 2.0, 12.0, 22.0])
    plan = Trajectory(t, [(0, 0, 0), (0, 0, 5), (40, 0, 5), (40, 40, 5)], ORIGIN)
    f = _follower(plan)
    acc = np.array([f.setpoint(0, s)[2] for s in np.linspace(11.5, 12.5, 21)])
    assert np.max(np.hypot(acc[:, 0], acc[:, 1])) <= ACCEL_FF_MAX_H_M_S2 + 1e-9
    assert np.max(np.hypot(acc[:, 0], acc[:, 1])) > 1.0  # the turn is in the feed-forward
    held = _follower(plan, held=True)
    _, vel, acc1 = held.setpoint(0, 8.0)
    assert np.allclose(vel, 0.0) and np.allclose(acc1, 0.0)


@pytest.mark.parametrize(("autopilot", "holds"), [("px4", True), ("ardupilot", False)])
def test_setpoints_lead_the_plan_clock_by_the_link_latency(autopilot, holds):
    plan = _climb_and_cruise(autopilot)
    f = _follower(plan, autopilot=autopilot, latency_s=0.03, setpoint_hz=20.0)
    # round trip of the clock reading and the setpoint; PX4 holds a setpoint as sent, so it
    # also gets half a send period
    assert f.lead_s(0) == pytest.approx(0.06 + (0.025 if holds else 0.0))
    geo, _, _ = f.setpoint_now(0)
    e = geodetic_to_enu(*geo, ORIGIN)
    assert np.allclose(e, f.reference_enu_m(0, 3.0 + f.lead_s(0)), atol=1e-6)
    held = _follower(plan, autopilot=autopilot, latency_s=0.03, held=True)
    geo, _, _ = held.setpoint_now(0)  # held: its plan time stands still, no lead
    assert np.allclose(geodetic_to_enu(*geo, ORIGIN), held.reference_enu_m(0, 3.0), atol=1e-6)


def _timed_bundle(tracks, autopilot: str):
    """A bundle as ``gcs plan`` leaves it: each plan timed with the vehicle profile."""
    return plan_bundle(tracks, profiles=[BUILTIN[autopilot]] * len(tracks))


def _airborne_error_m(result, plan: Trajectory, *, from_m: float = 4.0) -> np.ndarray:
    """Truth 4D error against the plan at the plan's clock while the plan is above
    ``from_m`` (the benchmark's airborne window)."""
    (track,) = result.truth_tracks.values()
    tr = np.array(track)
    t, p = tr[:, 0], tr[:, 1:]
    want = plan.position_at(t)
    up = np.flatnonzero(plan.enu_m[:, 2] >= from_m)
    inside = (t >= plan.t_s[up[0]]) & (t <= plan.t_s[up[-1]])
    return np.linalg.norm(p[inside] - want[inside], axis=1)


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_planned_climb_to_a_layer_and_cruise_are_flown_within_a_metre(autopilot):
    # The plan climbs from the pad to a 9.5 m layer (its mission takes off to 9.5 m); in wind
    # and gusts the follower keeps the vehicle within about a metre of its plan at the plan's
    # time, the climb included (it used to wait at 9.5 m while the plan climbed: 4 m off).
    plan = _climb_and_cruise(autopilot)
    other = Trajectory(plan.t_s, plan.enu_m + np.array([0.0, 40.0, 0.0]), ORIGIN, "b")
    result = _fly(_timed_bundle([plan.replace(name="a"), other], autopilot),
                  FlyOptions(actions=LOG_ONLY), autopilot=autopilot,
                  wind_enu_m_s=(3.0, 0.0, 0.0), gust_std_m_s=0.5)
    assert result.completed
    for name, pl in (("a", plan), ("b", other)):
        tracks = {name: result.truth_tracks[name]}
        err = _airborne_error_m(SimpleNamespace(truth_tracks=tracks), pl)
        assert err.size > 100
        assert np.percentile(err, 95) < 1.0, (name, np.percentile(err, 95))
        # the most is where the plan climbs past 4 m: the join from takeoff height (within
        # the profile's vertical acceleration) is still above it there
        assert err.max() < 2.0, (name, err.max())


def test_a_vehicle_behind_its_plan_lands_at_the_plans_end_not_short_of_it():
    # The plan asks for 6 m/s; the vehicle flies 3 m/s (its speed limits lowered), so when the
    # plan's time is up it is still ~30 m short: it flies on to the end point, then lands there.
    t = np.array([0.0, 3.0, 13.0, 16.0])
    a = Trajectory(t, [(0, 0, 0), (0, 0, 6), (60, 0, 6), (60, 0, 0)], ORIGIN, "a")
    b = Trajectory(t, [(0, 40, 0), (0, 40, 6), (0, 40, 6), (0, 40, 0)], ORIGIN, "b")

    def slow(k, link):
        for name in ("MPC_XY_VEL_MAX", "MPC_VEL_MANUAL"):
            assert link.ap.vehicle.set_param(name, 3.0)
        return link

    result = _fly(_bundle([a, b]), FlyOptions(actions=LOG_ONLY), wrap=slow)
    assert result.completed
    end = np.array(result.truth_tracks["a"][-1][1:])
    assert np.hypot(end[0] - 60.0, end[1]) < 2.0, end
    assert end[2] < 0.5  # landed
    notes = [e for e in result.log if e["kind"] == "note" and e["vehicle"] == "a"]
    assert any("short of its plan's end" in e["note"] for e in notes)
