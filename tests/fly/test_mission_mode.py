"""Mission mode keeps the plan's clock: speed commands per leg and late holds ended on time.

Flights in virtual time on in-process simulated vehicles (:mod:`tests.fly.inprocess`). The plan
here is a bare track (no retimed mission), so the mission gcs encodes from it asks each leg for
length / duration: a vehicle that speeds up and slows down at its limits falls behind on every
leg, which is what the timing correction has to make good.
"""

import tempfile
from pathlib import Path

import numpy as np
import pytest

from gcs.app.plan import plan_files
from gcs.core.clock import run_virtual
from gcs.core.trajectory import Trajectory
from gcs.export.load import load_plan_dir
from gcs.fly.fleet import LinkFleet
from gcs.fly.options import FlyOptions
from tests.fly.inprocess import homes_of, sim_links
from tests.fly.test_fly_sim import LOG_ONLY, ORIGIN, _bundle
from tests.fly.test_fly_sim import _fly as _fly_sim

PAPER = Path(__file__).resolve().parents[2] / "missions" / "paper-crossing"


def _plan():
    """Up, 30 m east in 10 s, a 6 s hover, 30 m north in 10 s, down."""
    t = np.array([0.0, 3.0, 13.0, 19.0, 29.0, 36.0])
    p = [(0, 0, 0), (0, 0, 6), (30, 0, 6), (30, 0, 6), (30, 30, 6), (30, 30, 0)]
    return Trajectory(t, p, ORIGIN, "a")


def _fly(autopilot, correct):
    plan = _plan()
    return plan, _fly_sim(_bundle([plan]), FlyOptions(follow="mission", actions=LOG_ONLY,
                                                      correct_timing=correct),
                          autopilot=autopilot, gps_noise_m=0.0)


def _late_s(rec, t0_s, t1_s):
    """Largest timing error (s) while the plan is between t0_s and t1_s."""
    err = np.array([(t, e) for t, e, _x in rec.timing_error_s])
    on = (err[:, 0] >= t0_s) & (err[:, 0] <= t1_s)
    return float(np.abs(err[on, 1]).max())


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_speed_commands_and_hold_release_keep_the_mission_on_time(autopilot):
    _, free = _fly(autopilot, correct=False)
    _, kept = _fly(autopilot, correct=True)
    assert free.completed and kept.completed
    (f,), (k,) = free.vehicles, kept.vehicles
    assert not f.speed_commands and not f.hold_releases
    # uncorrected, the vehicle falls behind on each leg (the bare track has no time to speed
    # up or slow down) and stays so; corrected, it makes up each leg before its end
    for t0, t1 in ((9.0, 11.0), (26.0, 28.0)):
        assert _late_s(f, t0, t1) > 0.8
        assert _late_s(k, t0, t1) < 0.7 * _late_s(f, t0, t1)
    assert _late_s(f, 26.0, 28.0) > 1.5
    # (ArduCopter changes a leg's speed only in its cruise, at WPNAV_JERK 1 m/s³)
    assert _late_s(k, 26.0, 28.0) < (1.2 if autopilot == "px4" else 2.0)
    assert k.speed_commands  # each one answered ACCEPTED (else it is not recorded)
    assert all(0.5 <= s <= 6.0 for _t, s in k.speed_commands)


def test_a_hold_begun_late_ends_at_its_planned_departure():
    # ArduCopter reaches a stop only at rest, so it starts the 6 s hover's hold late: gcs
    # ends the hold at the planned departure (plan t 19 s) by setting the next item current
    _, kept = _fly("ardupilot", correct=True)
    (k,) = kept.vehicles
    # the hover's waypoint (home, takeoff, wait over the pad, speed, 30 m E); the wait over the
    # pad may be released too (reached at rest after the climb's stopping point)
    ((_t_s, _seq, late_s),) = [r for r in k.hold_releases if r[1] == 4]
    assert {s for _t, s, _l in k.hold_releases} <= {2, 4}
    assert 0.0 < late_s < 1.0
    # the next waypoint was set current, not the speed item before it (PX4 runs a DO_ item at
    # once: a request for it is never seen answered), and its speed sent as a command
    assert any(t >= _t_s for t, _s in k.speed_commands)
    # it left on time: on the next leg it is less than 2.5 s late
    assert _late_s(k, 20.0, 22.0) < 2.5


def test_timing_is_sampled_until_the_vehicle_has_finished():
    # without correction the vehicle lands after the plan's end: its lateness is still measured
    plan, free = _fly("px4", correct=False)
    (f,) = free.vehicles
    last_t = max(t for t, _e, _x in f.timing_error_s)
    assert last_t > plan.end_s


def _fly_missing_a_waypoint(skip: bool, monkeypatch):
    """East 30 m then north 30 m through a pass-through corner the vehicle never counts as
    reached (its stored acceptance radius shrunk to 1 mm after the verified upload, as real PX4
    missed a waypoint by altitude): the flight ends only if gcs skips it."""
    from dataclasses import replace

    from gcs.autopilot import MAV_CMD, MAV_MISSION_TYPE
    from gcs.fly import conformance_loop, preflight
    from gcs.fly.fly import Flight

    t = np.array([0.0, 3.0, 13.0, 23.0, 30.0])
    p = [(0, 0, 0), (0, 0, 6), (30, 0, 6), (30, 30, 6), (30, 30, 0)]
    bundle = _bundle([Trajectory(t, p, ORIGIN, "a")])
    corner: list[int] = []

    ready = preflight.ready

    async def ready_then_shrink(links, records, **kw):
        out = await ready(links, records, **kw)
        ex = links[0].ap.executor
        items = ex.store.missions[MAV_MISSION_TYPE.MISSION]
        home = next(it for it in items if it.command == MAV_CMD.NAV_TAKEOFF)
        wps = [it for it in items if it.command == MAV_CMD.NAV_WAYPOINT  # 30 m E of home
               and abs(it.x - home.x) < 10 and abs(it.y - home.y) > 10]
        seq = wps[-1].seq
        corner.append(seq)
        items[seq] = replace(items[seq], param2=0.001)
        return out

    async def main():
        # a side wind: the corner is passed near, never within 1 mm
        links = sim_links(homes_of(bundle), "px4", gps_noise_m=0.0, wind_enu_m_s=(0.0, 2.0, 0.0),
                          gust_std_m_s=0.5, seed=1)
        async with LinkFleet(links) as fleet:
            f = Flight(fleet, bundle, FlyOptions(follow="mission", actions=LOG_ONLY,
                                                 finish_margin_s=20.0))
            return await f.run()

    monkeypatch.setattr(preflight, "ready", ready_then_shrink)
    if not skip:
        monkeypatch.setattr(conformance_loop.MissionTimer, "_missed",
                            lambda self, leg, t_s: False)
    return corner, run_virtual(main)


def test_a_waypoint_flown_past_unreached_is_skipped(monkeypatch):
    (seq,), r = _fly_missing_a_waypoint(skip=True, monkeypatch=monkeypatch)
    (v,) = r.vehicles
    assert r.completed
    ((_t, skipped, late),) = v.hold_releases
    assert (skipped, late) == (seq, None)
    assert any("flown past" in x.get("note", "") for x in r.log)
    # and without the skip the same flight never finishes
    _, stuck = _fly_missing_a_waypoint(skip=False, monkeypatch=monkeypatch)
    assert not stuck.completed and not stuck.vehicles[0].hold_releases


def _fly_hold_under_pace(restart: bool, monkeypatch):
    """a hovers 8 s mid-flight while b, 30 m away, flies at half its plan's speed (and speeds
    up slowly: the vehicle the pace waits for flies its own pace, and a speed command would
    otherwise take it back to its plan's): the pace slows the plan clock during a's hold
    (ArduPilot)."""
    from gcs.autopilot import ArduPilot

    a = Trajectory(np.array([0.0, 3.0, 11.0, 19.0, 27.0, 31.0]),
                   [(0, 0, 0), (0, 0, 6), (20, 0, 6), (20, 0, 6), (40, 0, 6), (40, 0, 0)],
                   ORIGIN, "a")
    b = Trajectory(np.array([0.0, 3.0, 23.0, 27.0]),
                   [(0, 30, 0), (0, 30, 6), (60, 30, 6), (60, 30, 0)], ORIGIN, "b")

    def slow_b(k, link):
        if k == 1:
            assert link.ap.vehicle.set_param("WPNAV_SPEED", 150.0)  # cm/s: b flies 1.5 of 3 m/s
            assert link.ap.vehicle.set_param("WPNAV_ACCEL", 25.0)  # cm/s²
        else:
            # a brisk speed-up from the hover (ArduCopter's default 1 m/s³ takes seconds,
            # which would hide how early a leaves)
            assert link.ap.vehicle.set_param("WPNAV_JERK", 5.0)
        return link

    monkeypatch.setattr(ArduPilot, "restarts_current_item", restart)
    return _fly_sim(_bundle([a, b]), FlyOptions(follow="mission", actions=LOG_ONLY),
                    autopilot="ardupilot", gps_noise_m=0.0, wrap=slow_b)


def test_a_hold_the_paced_clock_outlasts_is_started_again_and_ends_on_it(monkeypatch):
    kept = _fly_hold_under_pace(restart=True, monkeypatch=monkeypatch)
    free = _fly_hold_under_pace(restart=False, monkeypatch=monkeypatch)
    assert kept.pace["slow_down_s"] > 2.0 and free.pace["slow_down_s"] > 2.0
    ka, fa = kept.vehicles[0], free.vehicles[0]
    notes = [x["note"] for x in kept.log if x["kind"] == "note" and x["vehicle"] == "a"]
    assert any("started again" in x for x in notes)
    # started again, the hold is ended by gcs at its paced departure (a little after: ticks)
    ((_t, _seq, late),) = [r for r in ka.hold_releases if r[1] != 2]  # not the pad wait
    assert 0.0 <= late < 0.6
    # left to the autopilot's count, a leaves while its paced plan still holds: it runs early
    early_kept = min(e for t, e, _x in ka.timing_error_s if 18.0 <= t <= 30.0)
    early_free = min(e for t, e, _x in fa.timing_error_s if 18.0 <= t <= 30.0)
    assert early_free < -0.6 and early_kept > early_free + 0.7


def test_ardupilot_mission_leaves_its_pad_when_its_mission_does():
    # The paper plan's climb-outs slant off the pads: uav2's leaves the ground at 1.7 s while
    # its mission's first leg starts over the pad at 0 s, uav1's at 10.2 s, its pad hold ending
    # at 8 s. Timed by the plans' lift-off, ArduCopter (a stop reached at rest) climbed 5 m
    # first and left its pad seconds late (SITL: 4.4 s; here 2.9 s and a 3.4 s late release).
    with tempfile.TemporaryDirectory() as d:
        plan_files([PAPER / "uav1.csv", PAPER / "uav2.csv"], Path(d) / "plan",
                   priority=["uav2", "uav1"], max_speed_h_m_s=12.0, vehicle_profile="ardupilot")
        bundle = load_plan_dir(Path(d) / "plan")
    r = _fly_sim(bundle, FlyOptions(follow="mission", actions=LOG_ONLY), autopilot="ardupilot",
                 gps_noise_m=0.0)
    assert r.completed
    uav1, uav2 = r.vehicles
    # uav2 took off with the common start and its pad waypoint was ended at once
    assert [(seq, late) for _t, seq, late in uav2.hold_releases][:1] == [(2, pytest.approx(
        0.2, abs=0.2))]
    assert _late_s(uav2, 4.0, 12.0) < 1.2
    # uav1 left its pad hold about at its end (its climb off the ground waits for the plan's,
    # which the hold's end leads by 2.2 s: the release comes on the climb)
    ((_t, _seq, late),) = [x for x in uav1.hold_releases if x[1] == 2]
    assert 0.0 <= late < 1.5
    assert r.pace["slow_down_s"] < 5.0
