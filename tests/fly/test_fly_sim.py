"""Flying plans together in virtual time on in-process simulated vehicles.

Each test runs a whole flight — fleet, monitor, conformance, setpoints or missions — under
:func:`gcs.core.clock.run_virtual` on :class:`tests.fly.inprocess.SimLink` vehicles, so it takes
a fraction of a second of wall time and is the same every run.
"""

import asyncio

import numpy as np
import pytest

from gcs.core.clock import run_virtual
from gcs.core.limits import Margins, Separation
from gcs.core.trajectory import GeodeticOrigin, Trajectory
from gcs.errors import CommandRejected
from gcs.fly.airborne import FlightAborted
from gcs.fly.fleet import LinkFleet
from gcs.fly.fly import fly_plan
from gcs.fly.options import FlyOptions
from gcs.fly.report import report_dict
from gcs.fly.separation import Level
from gcs.link import FaultyAction, FaultyOffboard
from tests.fly.inprocess import homes_of, sim_links
from tests.fly.plans import plan_bundle

HOME = (47.3977, 8.5456, 488.0)
ORIGIN = GeodeticOrigin(*HOME)
H, V = 5.0, 2.0
LOG_ONLY = {Level.ADVISORY: "log", Level.WARNING: "log", Level.CRITICAL: "log"}


def _crossing(alt_b=5.0):
    """a flies west->east, b south->north; both reach the crossing point at t = 12 s."""
    t = np.array([0.0, 2.0, 12.0, 22.0])
    a = Trajectory(t, [(-20, 0, 0), (-20, 0, 5), (0, 0, 5), (20, 0, 5)], ORIGIN, "a")
    b = Trajectory(t, [(0, -20, 0), (0, -20, alt_b), (0, 0, alt_b), (0, 20, alt_b)], ORIGIN, "b")
    return [a, b]


def _bundle(tracks):
    return plan_bundle(tracks, separation=Separation(H, V))


def _fly(bundle, options=None, *, autopilot="px4", during=None, wrap=None, homes=None,
         **link_kw):
    async def main():
        links = sim_links(homes or homes_of(bundle), autopilot, **link_kw)
        used = [wrap(k, x) for k, x in enumerate(links)] if wrap else links
        async with LinkFleet(used) as fleet:
            coro = fly_plan(fleet, bundle, options or FlyOptions(),
                            truth=lambda: np.array([x.true_enu(ORIGIN) for x in links]))
            if during is None:
                return await coro
            async with asyncio.TaskGroup() as tg:
                task = tg.create_task(coro)
                tg.create_task(during(links, fleet, task))
            return task.result()

    return run_virtual(main)


def _truth_pair(result):
    (p,) = result.truth_pairs
    return p


def _errors(rec):
    return np.array([e[1] for e in rec.timing_error_s])


@pytest.mark.parametrize("follow", ["trajectory", "mission"])
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_verified_plan_flown_on_time_without_alerts(follow, autopilot):
    result = _fly(_bundle(_crossing(alt_b=8.0)), FlyOptions(follow=follow), autopilot=autopilot)
    assert result.completed and result.exit_code == 0
    assert _truth_pair(result)["min_normalised_separation"] >= 1.0
    assert all(v.finished and v.follow == follow for v in result.vehicles)
    for v in result.vehicles:
        errs = _errors(v)
        assert errs.size > 50
        assert np.median(np.abs(errs)) < 1.5
    # a plan that keeps the pair 3 m apart vertically raises nothing
    assert not [e for e in result.log
                if e["kind"] == "alert" and e["level"] in ("warning", "critical")]
    assert not [e for e in result.log if e["kind"] == "action"]


def test_plan_clock_follows_a_fast_vehicle_clock():
    # The vehicles run 5x faster than the loop (a SITL at --speedup 5): the plan clock follows
    # their time_boot_ms, so the flight takes the plan's vehicle seconds, not loop seconds.
    result = _fly(_bundle(_crossing(alt_b=8.0)), speedup=5.0)
    assert result.completed
    assert 22.0 < result.duration_s < 45.0
    for v in result.vehicles:
        assert np.median(np.abs(_errors(v))) < 1.5


@pytest.mark.parametrize("follow", ["trajectory", "mission"])
def test_conflicting_pair_hold_keeps_truth_separation(follow):
    result = _fly(_bundle(_crossing()), FlyOptions(follow=follow))
    alerts = [e for e in result.log if (e["kind"] == "alert" and e["level"] == "critical")
              or e["kind"] == "intent"]
    holds = [e for e in result.log if e["kind"] == "action" and e["action"] == "hold"]
    resumes = [e for e in result.log if e["kind"] == "action" and e["action"] == "resume"]
    assert alerts and holds and resumes
    assert holds[0]["vehicle"] == "b"  # the give-way vehicle is the later one in plan order
    assert holds[0]["t_s"] < 12.0  # before the planned meeting
    assert _truth_pair(result)["min_normalised_separation"] >= 1.0
    assert result.completed and result.exit_code == 0


def test_conflicting_pair_without_action_loses_separation_and_exits_1():
    # The control for the test above: with "log" only, the same pair does collide.
    result = _fly(_bundle(_crossing()), FlyOptions(actions=LOG_ONLY))
    assert _truth_pair(result)["min_distance_m"] < H
    assert not [e for e in result.log if e["kind"] == "action"]
    assert result.completed and not result.separation_kept and result.exit_code == 1


def _parallel():
    t = np.array([0.0, 2.0, 16.0])
    a = Trajectory(t, [(0, 0, 0), (0, 0, 5), (30, 0, 5)], ORIGIN, "a")
    b = Trajectory(t, [(0, 60, 0), (0, 60, 5), (30, 60, 5)], ORIGIN, "b")
    return [a, b]


@pytest.mark.parametrize("follow", ["trajectory", "mission"])
def test_link_loss_mid_flight_is_shown_and_vehicle_finishes(follow):
    async def drop(links, fleet, task):
        await fleet.wait_for(lambda: all(x.ap.armed and x.telemetry.state.rel_alt_m > 4
                                         for x in links),
                             what="flying", timeout_s=60)
        await fleet.sleep(5.0)
        links[1].silence(5.0)

    result = _fly(_bundle(_parallel()), FlyOptions(follow=follow), during=drop)
    texts = [e["event"] for e in result.events if e["vehicle"] == "b"]
    assert any(t.startswith("link lost") for t in texts)
    assert sum(t.startswith("link up") for t in texts) >= 2  # first contact and the return
    stale = [e for e in result.log if e["kind"] == "alert" and e["stale"]]
    assert stale and stale[0]["level"] in ("warning", "critical")  # unknown is never safe
    assert result.completed and result.vehicles[1].finished and result.vehicles[0].finished
    if follow == "trajectory":
        # the lost vehicle fell back to its mission; the other one kept following setpoints
        assert result.vehicles[1].follow == "mission"
        assert result.vehicles[1].fell_back_at_s is not None
        assert result.vehicles[0].follow == "trajectory"


def test_takeoff_refused_in_the_air_lands_the_others_and_names_the_vehicle():
    class Refuses(FaultyAction):
        async def takeoff(self, alt_m):
            await asyncio.sleep(3.0)  # the other one is off the ground by now
            raise CommandRejected("b", "takeoff refused", "DENIED")

    def wrap(k, link):
        if k == 1:
            link.action = Refuses(link.action)
        return link

    with pytest.raises(FlightAborted) as ei:
        _fly(_bundle(_parallel()), wrap=wrap)
    assert ei.value.vehicle == "b" and "takeoff refused" in str(ei.value)
    assert "\n" not in str(ei.value)


def test_arm_retried_until_the_vehicle_is_ready():
    # Vehicles not armable for 20 s: the flight waits (with a deadline) instead of failing.
    result = _fly(_bundle(_parallel()), ready_after_s=20.0)
    assert result.completed


def test_not_ready_before_the_deadline_is_one_line_naming_the_vehicles():
    from gcs.errors import VehicleTimeout

    with pytest.raises(VehicleTimeout) as ei:
        _fly(_bundle(_parallel()), FlyOptions(ready_timeout_s=5.0), ready_after_s=60.0)
    assert ei.value.vehicle == "a, b" and "not armable" in str(ei.value)


def test_cancel_during_flight_leaves_nothing_running():
    started = []

    async def cancel(links, fleet, task):
        await fleet.wait_for(lambda: all(x.telemetry.state.rel_alt_m > 4 for x in links),
                             what="flying", timeout_s=60)
        started.append(True)
        await fleet.sleep(2.0)
        task.cancel()

    with pytest.raises(asyncio.CancelledError):
        _fly(_bundle(_crossing()), during=cancel)
    assert started


def _head_on():
    t = np.array([0.0, 2.0, 17.0])
    a = Trajectory(t, [(-30, 0, 0), (-30, 0, 5), (30, 0, 5)], ORIGIN, "a")
    b = Trajectory(t, [(30, 1, 0), (30, 1, 5), (-30, 1, 5)], ORIGIN, "b")
    return [a, b]


@pytest.mark.parametrize("follow", ["trajectory", "mission"])
def test_head_on_conflict_is_resolved_without_livelock(follow):
    # Not deconflicted: the two plans meet nose to nose. Holds alone cannot clear a head-on
    # (whoever resumes flies into the other): the monitor escalates to an escape and the
    # flight ends with both vehicles down and the cylinder never entered.
    result = _fly(_bundle(_head_on()), FlyOptions(follow=follow))
    actions = [e for e in result.log if e["kind"] == "action"]
    assert any(e["action"] == "escape" for e in actions)
    assert len(actions) < 20  # no cascade of holds
    assert _truth_pair(result)["min_normalised_separation"] >= 1.0
    assert result.completed and all(v.finished for v in result.vehicles)


@pytest.mark.parametrize("follow", ["trajectory", "mission"])
def test_goto_start_brings_vehicles_from_where_they_landed(follow):
    from gcs.core.trajectory import enu_to_geodetic

    # After a recording the vehicles stand 60 m from their plans' starts, on each other's
    # routes there: --goto-start takes them over on separate layers, then the plan is flown.
    stands = [np.array([40.0, 40.0, 0.0]), np.array([40.0, 30.0, 0.0])]
    homes = [tuple(float(v) for v in enu_to_geodetic(p, ORIGIN)) for p in stands]
    closest = []

    async def watch(links, fleet, task):
        while not task.done():
            p = np.array([x.true_enu(ORIGIN) for x in links])
            if all(x.ap.vehicle.in_air for x in links):
                d = p[1] - p[0]
                closest.append(max(np.hypot(d[0], d[1]) / H, abs(d[2]) / V))
            await fleet.sleep(0.1)

    result = _fly(_bundle(_crossing(alt_b=8.0)), FlyOptions(follow=follow, goto_start=True),
                  homes=homes, during=watch)
    assert result.completed and result.exit_code == 0
    assert min(closest) >= 1.0  # transit included
    for v in result.vehicles:
        assert np.median(np.abs(_errors(v))) < 1.5


def test_far_from_start_without_goto_start_is_refused():
    from gcs.core.trajectory import enu_to_geodetic
    from gcs.errors import VehicleError

    homes = [tuple(float(v) for v in enu_to_geodetic(np.array([60.0, 60.0 + 10 * k, 0]),
                                                     ORIGIN)) for k in range(2)]
    with pytest.raises(VehicleError, match="--goto-start"):
        _fly(_bundle(_crossing()), homes=homes)


def _pass_over_waiting_pad():
    """a flies over b's pad at t = 12 s while b's plan still waits on the ground (it departs at
    t = 16 s): the plan is separated vertically only because b is on the ground then."""
    a = Trajectory(np.array([0.0, 2.0, 12.0, 22.0]),
                   [(-20, 0, 0), (-20, 0, 5), (0, 0, 5), (20, 0, 5)], ORIGIN, "a")
    b = Trajectory(np.array([0.0, 16.0, 18.0, 28.0]),
                   [(0, 2, 0), (0, 2, 0), (0, 2, 5), (0, 22, 5)], ORIGIN, "b")
    return [a, b]


@pytest.mark.parametrize("follow", ["trajectory", "mission"])
@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_planned_ground_wait_is_flown_on_the_ground(autopilot, follow):
    seen = {}

    async def during(links, fleet, task):
        while not task.done():
            if 11.5 <= fleet.now_s() <= 12.5 and "b" not in seen:
                seen["b"] = links[1].true_enu(ORIGIN)[2]
            await asyncio.sleep(0.1)

    result = _fly(_bundle(_pass_over_waiting_pad()), FlyOptions(follow=follow,
                                                              actions=LOG_ONLY),
                  autopilot=autopilot, during=during)
    assert result.completed
    assert seen["b"] < 0.5  # still on its pad while a passes over it (a mission too)
    assert _truth_pair(result)["min_normalised_separation"] >= 1.0
    assert all(v.finished for v in result.vehicles)
    # once up it flies its plan on time (a mission's hold over the pad released on time; this
    # bare track's 20 m leg is shorter than ArduCopter's rest-to-rest S-curve flies it, which a
    # plan made by gcs plan would have timed)
    err_b = _errors(result.vehicles[1])
    bound = 1.5 if (autopilot, follow) == ("ardupilot", "mission") else 1.0
    assert np.median(np.abs(err_b)) < bound, np.median(np.abs(err_b))


def _slow(k_slow, speed_m_s):
    """wrap= for _fly: vehicle ``k_slow`` flies no faster than ``speed_m_s`` (PX4 limits)."""
    def wrap(k, link):
        if k == k_slow:
            for name in ("MPC_XY_VEL_MAX", "MPC_VEL_MANUAL"):
                assert link.ap.vehicle.set_param(name, speed_m_s)
        return link
    return wrap


def _relative_timing_s(result):
    """|timing error of b - of a| at the ticks where both were measured, s."""
    a, b = ({round(t, 2): e for t, e, _ in r.timing_error_s} for r in result.vehicles)
    both = sorted(set(a) & set(b))
    return np.array([abs(b[t] - a[t]) for t in both if t > 3.0])


@pytest.mark.parametrize("follow", ["trajectory", "mission"])
def test_pace_keeps_relative_timing_of_a_slow_vehicle(follow):
    # b's plan asks for 2 m/s, b flies at most 1.4 m/s: it falls behind by 0.3 s per second
    bundle = _bundle(_crossing(alt_b=8.0))
    on = _fly(bundle, FlyOptions(follow=follow, actions=LOG_ONLY), wrap=_slow(1, 1.4))
    off = _fly(bundle, FlyOptions(follow=follow, actions=LOG_ONLY, pace="off"),
               wrap=_slow(1, 1.4))
    rel_on, rel_off = _relative_timing_s(on), _relative_timing_s(off)
    assert on.completed and off.completed
    # the plan's timing tolerance is 1 s (no report.json: the planner's default)
    assert rel_off.max() > 2.0
    assert rel_on.max() <= 1.0
    assert on.pace["slow_down_s"] > 2.0 and 0.5 <= on.pace["min_rate"] < 0.9
    assert on.pace["paced_s"]
    assert off.pace["slow_down_s"] == 0.0
    assert report_dict(on)["pace"]["min_rate"] == on.pace["min_rate"]


def test_pace_does_not_engage_on_a_plan_flown_on_time():
    result = _fly(_bundle(_crossing(alt_b=8.0)), FlyOptions(actions=LOG_ONLY))
    assert result.pace["paced_s"] == [] and result.pace["slow_down_s"] == 0.0


def test_late_vehicle_lands_where_its_plan_ends():
    # b ends its plan ~6 s late (pace off): its setpoint waits at the plan's last point, so it
    # lands there, not where it was when its plan's clock ended (~8 m short)
    bundle = _bundle(_crossing(alt_b=8.0))
    result = _fly(bundle, FlyOptions(actions=LOG_ONLY, pace="off"), wrap=_slow(1, 1.4))
    assert result.completed
    for pv in bundle.vehicles:
        _, e, n, u = result.truth_tracks[pv.name][-1]
        end = pv.track.enu_m[-1]
        assert u < 0.5 and np.hypot(e - end[0], n - end[1]) <= 2.0, pv.name
    notes = [x["note"] for x in result.log if x["kind"] == "note" and x["vehicle"] == "b"]
    assert any("short of its plan's end" in x for x in notes)


def _slow_takeoff(delay_s):
    """wrap= for _fly: every vehicle stays on the ground ``delay_s`` after TAKEOFF (as PX4's
    spool-up and takeoff ramp do)."""
    def wrap(k, link):
        takeoff = link.action.takeoff

        async def slow(alt_m):
            await asyncio.sleep(delay_s)
            await takeoff(alt_m)

        link.action.takeoff = slow
        return link
    return wrap


def _spool_up_takeoff(cold_s, warm_s):
    """wrap= for _fly: a TAKEOFF less than a second after arming stays on the ground
    ``cold_s`` (spool-up and the takeoff ramp, as PX4 SIH at the common start), one armed
    longer before it ``warm_s``."""
    def wrap(k, link):
        arm, takeoff = link.action.arm, link.action.takeoff
        armed_at = {}

        async def arm_now(*a, **kw):
            await arm(*a, **kw)
            armed_at["t"] = asyncio.get_running_loop().time()

        async def slow(alt_m):
            since = asyncio.get_running_loop().time() - armed_at.get("t", -1e9)
            await asyncio.sleep(cold_s if since < 1.0 else warm_s)
            await takeoff(alt_m)

        link.action.arm, link.action.takeoff = arm_now, slow
        return link
    return wrap


def _lift_off_s(*, cold_s, warm_s):
    """When the late departure of _pass_over_waiting_pad (plan departs t = 16 s) is 1 m up,
    and the flight's result."""
    up_at = {}

    async def during(links, fleet, task):
        while not task.done():
            if links[1].true_enu(ORIGIN)[2] >= 1.0 and "b" not in up_at:
                up_at["b"] = fleet.now_s()
            await asyncio.sleep(0.05)

    result = _fly(_bundle(_pass_over_waiting_pad()),
                  FlyOptions(follow="trajectory", actions=LOG_ONLY),
                  wrap=_spool_up_takeoff(cold_s, warm_s), during=during)
    return up_at["b"], result


def test_late_departure_takes_off_early_by_its_takeoff_latency():
    # 2.5 s armed ahead, about PX4's armed-ahead default (2.6 s): b is 1 m up when its plan
    # departs at t = 16 s and flies its plan on time
    up_s, result = _lift_off_s(cold_s=2.5, warm_s=2.5)
    assert result.completed and _truth_pair(result)["min_normalised_separation"] >= 1.0
    assert 15.0 <= up_s <= 17.0
    assert np.median(np.abs(_errors(result.vehicles[1]))) < 0.5


def test_late_departure_does_not_borrow_the_common_start_spool_up():
    # At the common start the takeoff comes right after arming (6 s to lift off, as PX4 SIH
    # took 3.8-6.8 s); b, armed ahead, needs 2 s. Led by the common-start figure it would hover
    # over its pad ~4 s before its plan leaves it (t = 16 s), where the plan has it standing.
    up_s, result = _lift_off_s(cold_s=6.0, warm_s=2.0)
    assert result.completed
    (measured,) = [float(x["note"].split()[3]) for x in result.log
                   if x["kind"] == "note" and x["note"].startswith("off the ground")]
    assert measured < 3.5
    assert 15.0 <= up_s <= 17.0


@pytest.mark.parametrize("armed, at_start, want", [
    ((), (), 2.6),            # nothing measured: the autopilot's armed-ahead figure
    ((), (5.6, 3.8), 2.6),    # the common start's spool-up is not borrowed ...
    ((), (1.5,), 1.5),        # ... but caps the lead: being late on the pad is safe
    ((1.2, 4.0, 1.4), (6.0,), 1.4),  # measured armed ahead: their median
    ((4.0,), (3.0,), 3.0),
])
def test_takeoff_lead_prefers_latencies_measured_armed_ahead(armed, at_start, want):
    from gcs.fly.departure import takeoff_lead_s

    assert takeoff_lead_s(armed, at_start, 2.6) == pytest.approx(want)


@pytest.mark.parametrize("late", [False, True])
def test_vehicle_whose_setpoints_fail_flies_its_mission_while_the_other_follows(late):
    # Seen on ArduCopter SITL with no stream-rate parameters: no local frame, so no setpoints.
    # That vehicle alone goes to its mission (one line, no traceback); the flight completes.
    from gcs.errors import VehicleError

    class NoFrame(FaultyOffboard):
        async def start(self, *a, **kw):
            raise VehicleError("b", "no local position: cannot follow setpoints")

    def wrap(k, link):
        if k == 1:
            link.offboard = NoFrame(link.offboard)
        return link

    tracks = _pass_over_waiting_pad() if late else _parallel()
    result = _fly(_bundle(tracks), FlyOptions(follow="trajectory", actions=LOG_ONLY),
                  wrap=wrap)
    assert result.completed
    assert [v.follow for v in result.vehicles] == ["trajectory", "mission"]
    assert all(v.finished for v in result.vehicles)
    assert _truth_pair(result)["min_normalised_separation"] >= 1.0


def _departs_soon_after_the_start():
    """Both plans wait on the ground: a departs at t = 1.5 s, b at t = 9 s, 40 m apart."""
    a = Trajectory(np.array([0.0, 1.5, 3.5, 13.5]),
                   [(-20, 0, 0), (-20, 0, 0), (-20, 0, 5), (0, 0, 5)], ORIGIN, "a")
    b = Trajectory(np.array([0.0, 9.0, 11.0, 21.0]),
                   [(20, 0, 0), (20, 0, 0), (20, 0, 5), (40, 0, 5)], ORIGIN, "b")
    return [a, b]


@pytest.mark.parametrize("hold_start", [True, False])
def test_common_start_waits_for_a_departure_due_before_its_takeoff_lead(hold_start, monkeypatch):
    # a's takeoff must be commanded its lead (PX4's 2.6 s armed-ahead default: nobody took off
    # at the common start) before t = 1.5 s: the common start waits for it, so it departs
    # about on time; and b's takeoff then leads by a's measured latency
    from gcs.fly.departure import LateDepartures

    if not hold_start:
        async def no_hold(self, late):
            return None
        monkeypatch.setattr(LateDepartures, "pre_start", no_hold)
    said = []
    bundle = _bundle(_departs_soon_after_the_start())

    async def main():
        links = sim_links(homes_of(bundle), "px4")
        used = [_slow_takeoff(3.0)(k, x) for k, x in enumerate(links)]
        async with LinkFleet(used) as fleet:
            return await fly_plan(fleet, bundle, FlyOptions(follow="trajectory",
                                                            actions=LOG_ONLY, pace="off"),
                                  progress=said.append)

    result = run_virtual(main)
    assert result.completed
    a, _b = result.vehicles
    on_air = [e for t, e, _x in a.timing_error_s if 3.5 <= t <= 6.0]  # its climb, first leg
    notes = [x["note"] for x in result.log if x["kind"] == "note"]
    if hold_start:
        assert any(x.startswith("holding the common start") for x in said)
        assert max(np.abs(on_air)) < 1.0
        (lat_a,) = [float(x.split()[3]) for x in notes if x.startswith("off the ground")][:1]
        assert 3.0 <= lat_a <= 6.0
        (b_dep,) = [x for x in said if x.startswith("b: departs")]
        assert f"takeoff {lat_a:.1f} s early" in b_dep
    else:
        assert max(np.abs(on_air)) > 1.5, on_air


def _homes_at(*enu):
    from gcs.core.trajectory import enu_to_geodetic

    return [tuple(float(v) for v in enu_to_geodetic(np.array(p, float), ORIGIN)) for p in enu]


def test_two_vehicles_on_one_pad_are_refused_before_arming_naming_both():
    from gcs.errors import GroundClash

    # both simulators started on a's pad (what happened on PX4 SIH with one default home)
    links_seen = []

    def wrap(k, x):
        links_seen.append(x)
        return x

    with pytest.raises(GroundClash, match=r"^a and b stand 0\.\d m apart on the ground.*5 m"):
        _fly(_bundle(_crossing()), homes=_homes_at((-20, 0, 0), (-20, 0.3, 0)), wrap=wrap)
    assert not any(x.telemetry.state.armed for x in links_seen)


def test_vehicles_swapped_on_their_pads_are_refused_naming_both():
    from gcs.errors import GroundClash

    a = Trajectory(np.array([0.0, 2.0, 12.0]), [(0, 0, 0), (0, 0, 5), (30, 0, 5)], ORIGIN, "a")
    b = Trajectory(np.array([0.0, 2.0, 12.0]), [(8, 0, 0), (8, 0, 5), (8, 30, 5)], ORIGIN, "b")
    with pytest.raises(GroundClash, match=r"^a stands 0\.0 m from b's pad .* 8\.0 m from its own"):
        _fly(_bundle([a, b]), homes=_homes_at((8, 0, 0), (0, 0, 0)))


def test_allow_ground_clash_flies_two_vehicles_closer_than_h():
    # pads 4 m apart (H = 5 m), plans that part at once: flown when the user says so
    a = Trajectory(np.array([0.0, 2.0, 12.0]), [(0, 0, 0), (0, 0, 5), (-30, 0, 5)], ORIGIN, "a")
    b = Trajectory(np.array([0.0, 2.0, 12.0]), [(4, 0, 0), (4, 0, 7), (34, 0, 7)], ORIGIN, "b")
    from gcs.errors import GroundClash

    with pytest.raises(GroundClash, match=r"4\.0 m apart"):
        _fly(_bundle([a, b]))
    r = _fly(_bundle([a, b]), FlyOptions(allow_ground_clash=True, actions=LOG_ONLY))
    assert r.completed


def test_flight_report_says_how_long_readiness_arming_and_takeoff_took_per_vehicle():
    # b's pre-arm checks settle 6 s later than a's: the report shows where the time went
    def wrap(k, x):
        if k == 1:
            x.ap.ready_after_s = 9.0
        return x

    r = _fly(_bundle(_crossing()), FlyOptions(actions=LOG_ONLY), wrap=wrap)
    rep = report_dict(r)
    a, b = (v["startup_s"] for v in rep["vehicles"])
    assert set(a) == {"ready_s", "arm_s", "takeoff_cmd_s", "liftoff_s", "climb_s"}
    assert b["ready_s"] - a["ready_s"] > 4.0
    assert rep["startup_s"]["ready_s"] >= b["ready_s"]
    assert rep["startup_s"]["arm_to_all_airborne_s"] >= max(
        v["arm_s"] + v["takeoff_cmd_s"] + v["liftoff_s"] + v["climb_s"] for v in (a, b)) - 0.05
    assert all(v >= 0 for v in (*a.values(), *b.values()))


def test_takeoff_refused_while_holding_the_common_start_is_one_error_naming_the_vehicle():
    # a's takeoff falls before t = 0 (LateDepartures.pre_start's task group): its refusal
    # aborts the flight as one error, not an exception group, and the others are landed
    class Refuses(FaultyAction):
        async def takeoff(self, alt_m):
            raise CommandRejected("a", "takeoff refused", "DENIED")

    bundle = _bundle(_departs_soon_after_the_start())

    async def main():
        links = sim_links(homes_of(bundle), "px4")
        used = [_slow_takeoff(3.0)(k, x) for k, x in enumerate(links)]
        used[0].action = Refuses(used[0].action)
        async with LinkFleet(used) as fleet:
            await fly_plan(fleet, bundle, FlyOptions(follow="trajectory", pace="off"))

    with pytest.raises(FlightAborted) as ei:
        run_virtual(main)
    assert ei.value.vehicle == "a" and "takeoff refused" in str(ei.value)
    assert "\n" not in str(ei.value)


def test_the_error_of_a_group_is_its_first_gcs_error_and_a_fault_stays_a_fault():
    from gcs.fly.airborne import the_error

    first = CommandRejected("a", "takeoff refused", "DENIED")
    nested = ExceptionGroup("g", [ExceptionGroup("h", [first]), CommandRejected("b", "x")])
    assert the_error(nested) is first and the_error(first) is first
    fault = ExceptionGroup("g", [first, KeyError("bug")])
    with pytest.raises(ExceptionGroup) as ei:
        the_error(fault)
    assert ei.value is fault


def test_a_plan_without_margins_or_timing_tolerance_is_flown_as_it_says():
    """Nothing to spare: the conformance bound is the vehicles' reported accuracy alone and
    the timing bound 0 s (the plan's own values, not a default put in their place)."""
    bundle = plan_bundle(_crossing(alt_b=8.0), separation=Separation(H, V),
                         margins=Margins(0.0, 0.0), timing_tolerance_s=0.0)
    result = _fly(bundle, FlyOptions(actions=LOG_ONLY))
    assert result.completed and all(v.finished for v in result.vehicles)
    assert _truth_pair(result)["min_normalised_separation"] >= 1.0
