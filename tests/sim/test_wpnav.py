"""The simulated ArduCopter flies its missions by the law the planner's model flies.

A mission of short legs, gentle and sharp corners and a hold, flown by the simulator's
ArduPilot flavour, against :func:`gcs.core.motion.fly` of the same legs: the waypoints are
reached when the model says (pass-through ones at the middle of their corner's overlap) and
the vehicle is where the model puts it. The PX4 flavour keeps its own law (not checked here).
"""

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs.autopilot import ARDUPILOT, Mode
from gcs.core.motion import fly
from gcs.core.profile import ARDUPILOT as ARDUPILOT_PROFILE
from gcs.sim.autopilot import ACCEPTED
from gcs.sim.autopilot import SimAutopilot as Autopilot
from gcs.sim.events import EventKind
from gcs.sim.executor import ItemPhase
from gcs.sim.legs import ArduCopterLegFlight
from gcs.sim.mission import MissionItem

from .test_model import DT, HOME, item

ALT_M = 10.0
#: (east, north) of the waypoints after the takeoff point, hold s, commanded ground speed m/s
LEGS = [((22.0, 0.0), 0.0, 8.0), ((44.0, 3.0), 0.0, 8.0), ((66.0, 10.0), 0.0, 6.0),
        ((66.0, 40.0), 2.0, 8.0), ((40.0, 40.0), 0.0, 3.0), ((20.0, 40.0), 0.0, 8.0)]


def _mission() -> list[MissionItem]:
    cmds = mavlink
    items = [item(0, cmds.MAV_CMD_NAV_WAYPOINT), item(1, cmds.MAV_CMD_NAV_TAKEOFF, z=ALT_M)]
    for (e, n), hold, speed in LEGS:
        items.append(item(len(items), cmds.MAV_CMD_DO_CHANGE_SPEED, p1=1, p2=speed))
        items.append(item(len(items), cmds.MAV_CMD_NAV_WAYPOINT, p1=hold, east=e, north=n,
                          z=ALT_M))
    items.append(item(len(items), cmds.MAV_CMD_NAV_LAND, east=20.0, north=40.0))
    return items


def _fly(items: list[MissionItem], seconds: float = 90.0):
    """Fly ``items`` on the simulated ArduCopter: REACHED (time, position) per seq, the track
    (t, e, n, u) and the autopilot."""
    ap = Autopilot(ARDUPILOT, 1, HOME, np.random.default_rng(0), ready_after_s=0.0)
    ap.set_mission(0, items)
    ap.arm()
    assert ap.set_mode(Mode.GUIDED) == ACCEPTED
    assert ap.start_mission() == ACCEPTED
    reached, track = {}, []
    for _ in range(round(seconds / DT)):
        ap.step(DT)
        for ev in ap.vehicle.pop_events():
            if ev.kind is EventKind.REACHED:
                reached[ev.seq] = (ap.vehicle.t_s, ap.vehicle.body.pos_enu_m.copy())
        track.append((ap.vehicle.t_s, *ap.vehicle.body.pos_enu_m))
        if ap.executor.store.finished:
            break
    return reached, np.array(track), ap


def _assert_on_the_model(track: np.ndarray, model, t0: float) -> None:
    """The vehicle within half a metre of the model at the model's times."""
    inside = (track[:, 0] >= t0) & (track[:, 0] <= model.t_s[-1])
    ref = np.stack([np.interp(track[inside, 0], model.t_s, model.enu_m[:, i]) for i in range(3)],
                   axis=1)
    assert np.linalg.norm(track[inside, 1:] - ref, axis=1).max() < 0.5


def test_simulated_arducopter_flies_the_models_law():
    items = _mission()
    reached, track, ap = _fly(items)
    t0, start = reached[2]  # the first leg starts where the takeoff ended, as the speed item
    pts = np.array([start] + [[e, n, ALT_M] for (e, n), _, _ in LEGS])
    speeds = [s / max(float(np.hypot(*(b - a)[:2]) / np.linalg.norm(b - a)), 1e-9)
              for a, b, s in zip(pts[:-1], pts[1:], [s for *_, s in LEGS], strict=True)]
    holds = [0.0] + [h for _, h, _ in LEGS]
    model = fly(pts, speeds, holds, ARDUPILOT_PROFILE, start_s=t0, takeoff=False)
    wp_seqs = [i.seq for i in items if i.command == mavlink.MAV_CMD_NAV_WAYPOINT][1:]
    got = np.array([reached[s][0] for s in wp_seqs])
    # a held waypoint's REACHED comes at the end of its hold
    want = np.where(np.array(holds[1:]) > 0, model.depart_s[1:], model.arrive_s[1:])
    np.testing.assert_allclose(got, want, atol=0.35)
    # corners passed, not stopped at: the gentle ones near the legs' own peaks
    assert model.node_speed_m_s[1] > 4.0 and model.node_speed_m_s[2] > 4.0
    _assert_on_the_model(track, model, t0)
    assert ap.executor.store.finished and not ap.vehicle.in_air


def test_vertical_legs_are_cornered_as_the_model_corners_them():
    # east, a climb in place, east, a descent in place, north, land: ArduCopter's corner
    # check overlaps the legs onto and off the vertical ones (no stop), and so does the model
    cmds = mavlink
    wps = [(30.0, 0.0, ALT_M), (30.0, 0.0, ALT_M + 10.0), (60.0, 0.0, ALT_M + 10.0),
           (60.0, 0.0, ALT_M + 4.0), (60.0, 25.0, ALT_M + 4.0)]
    items = [item(0, cmds.MAV_CMD_NAV_WAYPOINT), item(1, cmds.MAV_CMD_NAV_TAKEOFF, z=ALT_M)]
    for e, n, z in wps:
        items.append(item(len(items), cmds.MAV_CMD_NAV_WAYPOINT, east=e, north=n, z=z))
    items.append(item(len(items), cmds.MAV_CMD_NAV_LAND, east=60.0, north=25.0))
    reached, track, ap = _fly(items)
    t0, start = reached[1]
    pts = np.array([start, *wps])
    # no speed item: WPNAV_SPEED (vertical legs: their limit)
    speed = ap.vehicle.settings.cruise_h_m_s
    model = fly(pts, [speed] * len(wps), [0.0] * len(pts), ARDUPILOT_PROFILE, start_s=t0,
                takeoff=False)
    got = np.array([reached[k][0] for k in range(2, 2 + len(wps))])
    np.testing.assert_allclose(got, model.arrive_s[1:], atol=0.35)
    assert np.all(model.node_speed_m_s[1:-1] > 0.5)
    _assert_on_the_model(track, model, t0)
    assert ap.executor.store.finished and not ap.vehicle.in_air


@pytest.mark.parametrize("speed", [3.0, 10.0])
def test_a_short_leg_never_goes_faster_than_its_rest_to_rest_peak(speed):
    ap = Autopilot(ARDUPILOT, 1, HOME, np.random.default_rng(0), ready_after_s=0.0)
    cmds = mavlink
    items = [item(0, cmds.MAV_CMD_NAV_WAYPOINT), item(1, cmds.MAV_CMD_NAV_TAKEOFF, z=ALT_M)]
    for k in range(1, 5):
        items.append(item(len(items), cmds.MAV_CMD_DO_CHANGE_SPEED, p1=1, p2=speed))
        items.append(item(len(items), cmds.MAV_CMD_NAV_WAYPOINT, east=22.0 * k, z=ALT_M))
    items.append(item(len(items), cmds.MAV_CMD_NAV_LAND, east=88.0))
    ap.set_mission(0, items)
    ap.arm()
    ap.set_mode(Mode.GUIDED)
    ap.start_mission()
    top = 0.0
    for _ in range(round(60.0 / DT)):
        ap.step(DT)
        top = max(top, float(np.hypot(*ap.vehicle.body.vel_enu_m_s[:2])))
    peak = float(fly([[0, 0, ALT_M], [22, 0, ALT_M]], [speed], [0, 0], ARDUPILOT_PROFILE,
                     takeoff=False).peak_m_s[0])
    assert peak == pytest.approx(min(speed, 4.72), abs=0.01)
    assert top == pytest.approx(peak, abs=0.15)
    assert ap.executor.store.finished


def _straight(first_m_s: float) -> list[MissionItem]:
    """Three 80 m legs east, the first one's speed item at ``first_m_s``, the others' at 8."""
    cmds = mavlink
    items = [item(0, cmds.MAV_CMD_NAV_WAYPOINT), item(1, cmds.MAV_CMD_NAV_TAKEOFF, z=ALT_M)]
    for k, speed in enumerate((first_m_s, 8.0, 8.0)):
        items.append(item(len(items), cmds.MAV_CMD_DO_CHANGE_SPEED, p1=1, p2=speed))
        items.append(item(len(items), cmds.MAV_CMD_NAV_WAYPOINT, east=80.0 * (k + 1), z=ALT_M))
    items.append(item(len(items), cmds.MAV_CMD_NAV_LAND, east=240.0))
    return items


def test_a_waypoints_own_speed_item_holds_after_a_speed_command_on_the_leg_before():
    # a speed command in the first leg's cruise replans the preloaded second leg; passing the
    # first waypoint, the second leg's own DO_CHANGE_SPEED (8 m/s) is what it flies
    ap = Autopilot(ARDUPILOT, 1, HOME, np.random.default_rng(0), ready_after_s=0.0)
    ap.set_mission(0, _straight(8.0))
    ap.arm()
    ap.set_mode(Mode.GUIDED)
    ap.start_mission()
    reached: dict[int, float] = {}
    top = 0.0
    sent = False
    for _ in range(round(90.0 / DT)):
        ap.step(DT)
        for ev in ap.vehicle.pop_events():
            if ev.kind is EventKind.REACHED:
                reached[ev.seq] = ap.vehicle.t_s
        if not sent and ap.vehicle.body.pos_enu_m[0] > 40.0:
            assert ap.change_speed(6.5) == ACCEPTED
            sent = True
        if 3 in reached and 5 not in reached:
            top = max(top, float(np.hypot(*ap.vehicle.body.vel_enu_m_s[:2])))
        if ap.executor.store.finished:
            break
    assert top == pytest.approx(8.0, abs=0.15)
    # as when the first leg's own item had asked 6.5 m/s (it ends the same way)
    ref, _, _ = _fly(_straight(6.5))
    assert reached[5] - reached[3] == pytest.approx(ref[5][0] - ref[3][0], abs=0.1)
    assert reached[7] - reached[3] == pytest.approx(ref[7][0] - ref[3][0], abs=0.1)


def test_the_waypoint_navigation_stays_active_through_a_hold():
    # ArduCopter's waypoint navigation runs on while a waypoint's delay is waited out: the
    # position controller keeps tracking its target and the next leg starts from the held
    # waypoint, not from a stopping point worked out afresh
    ap = Autopilot(ARDUPILOT, 1, HOME, np.random.default_rng(0), ready_after_s=0.0)
    items = _mission()
    ap.set_mission(0, items)
    ap.arm()
    ap.set_mode(Mode.GUIDED)
    ap.start_mission()
    held = next(i.seq for i in items if i.command == mavlink.MAV_CMD_NAV_WAYPOINT and i.param1 > 0)
    ex = ap.executor
    assert isinstance(ex.flight, ArduCopterLegFlight)
    nav = ex.flight.nav
    steps = 0
    while ex.store.current <= held:
        ap.step(DT)
        if ex.store.current == held and ex.phase is ItemPhase.HOLD:
            steps += 1
            assert nav.active and ap._tracks_target
        assert ap.vehicle.t_s < 90.0
    assert steps * DT > 1.5  # the 2 s hold was flown
    wp = mavlink.MAV_CMD_NAV_WAYPOINT
    while ex.store.current < len(items) and items[ex.store.current].command != wp:
        ap.step(DT)
    ap.step(DT)
    assert nav.this is not None and nav.prev is not None  # (a fresh start has no leg before)
    np.testing.assert_array_equal(nav.this.origin, nav.prev.dest)
    e, n = LEGS[3][0]
    np.testing.assert_allclose(nav.this.origin, [e, n, ALT_M], atol=0.02)
