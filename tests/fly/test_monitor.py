"""The monitor's decisions on hand-made telemetry: logging, hold/resume, give-way, intent."""

import math
import time

import numpy as np

from gcs.core.trajectory import GeodeticOrigin, enu_to_geodetic
from gcs.fly.monitor import Monitor, parse_actions
from gcs.fly.separation import Level, Thresholds
from gcs.link import Telemetry, VehicleState

ORIGIN = GeodeticOrigin(47.0, 8.0, 500.0)


class FakeLink:
    def __init__(self, name):
        self.name = name
        self.telemetry = Telemetry(VehicleState(link_alive=True, armed=True, in_air=True))

    def put(self, enu, vel_enu):
        lat, lon, alt = enu_to_geodetic(np.array(enu, float), ORIGIN)
        s = self.telemetry.state
        s.lat_deg, s.lon_deg, s.alt_amsl_m = float(lat), float(lon), float(alt)
        s.vel_ned_m_s = (vel_enu[1], vel_enu[0], -vel_enu[2])
        s.last_position = time.monotonic()


class Recorder:
    """The monitor's actions, recorded."""

    def __init__(self):
        self.calls = []

    def hold(self, v):
        self.calls.append(("hold", v))

    def resume(self, v):
        self.calls.append(("resume", v))

    def escape(self, v, offset_enu_m):
        self.calls.append(("escape", v, tuple(round(float(x), 1) for x in offset_enu_m)))

    def rtl(self, v):
        self.calls.append(("rtl", v))

    def land(self, v):
        self.calls.append(("land", v))


class Intent:
    def __init__(self, ttlos_s=math.inf, conforms=False):
        self._ttlos, self._conforms = ttlos_s, conforms
        self.updates = 0

    def update(self, pos, vel):
        self.updates += 1

    def conforms(self, k):
        return self._conforms

    def resume_ttlos_s(self, v, other):
        return math.inf

    def reason(self, k):
        return "" if self._conforms else "off its plan"

    def paths(self, taus):
        return np.stack([self.path(k, taus) for k in range(2)])

    def path(self, k, taus):
        # Both "plans" meet at the origin at t = ttlos (vehicle k from +-x at 10 m/s).
        side = -1.0 if k == 0 else 1.0
        x = side * np.clip(10.0 * (min(self._ttlos, 1e3) - taus) + 2.0, 0.0, None)
        return np.stack([x, np.zeros_like(x), np.full_like(x, 10.0)], axis=1)

    def ttlos_s(self, i, j):
        return self._ttlos


def _monitor(n=2, intent=None, **kw):
    links = [FakeLink(f"v{k}") for k in range(n)]
    clock = {"t": 0.0}
    actions = Recorder()
    m = Monitor(links, ORIGIN, Thresholds(), lambda stamp: time.monotonic() - stamp,
                lambda: clock["t"], actions=actions, intent=intent, resume_clear_s=1.0, **kw)
    return links, m, clock, actions.calls


def test_head_on_holds_give_way_then_resumes_when_clear():
    (a, b), m, clock, calls = _monitor()
    # b (later in plan order) comes at a from 40 m east at 10 m/s; a hovers off b's line
    a.put((0, 3, 10), (0, 0, 0))
    b.put((40, 0, 10), (-10, 0, 0))
    m.tick()
    assert m.flown.pairs[(0, 1)].level == Level.CRITICAL
    assert calls == [("hold", 1)]
    # b has stopped 20 m away: not closing any more -> resumes after the clear time
    b.put((20, 0, 10), (0, 0, 0))
    clock["t"] = 1.0
    m.tick()
    clock["t"] = 2.5
    m.tick()
    assert calls == [("hold", 1), ("resume", 1)]
    kinds = [(e["kind"], e.get("action", e.get("level"))) for e in m.log]
    assert ("alert", "critical") in kinds and ("action", "hold") in kinds
    assert ("action", "resume") in kinds
    entry = next(e for e in m.log if e["kind"] == "alert" and e["level"] == "critical")
    assert entry["pair"] == ["v0", "v1"] and entry["distance_m"] > 39


def test_give_way_that_would_stop_in_the_path_lets_the_other_hold():
    (a, b), m, _clock, calls = _monitor()
    # a (priority) flies east along y=0 at 6 m/s; b creeps north 3 m short of a's line:
    # stopping b there leaves it in a's way (3 m < H), stopping a does not
    a.put((-20, 0, 10), (6, 0, 0))
    b.put((0, -3, 10), (0, 1, 0))
    m.tick()
    assert calls == [("hold", 0)]
    assert "give-way would stop in its path" in next(
        e["reason"] for e in m.log if e["kind"] == "action")


def test_stale_vehicle_raises_alert_and_is_logged_as_stale():
    (a, b), m, _clock, calls = _monitor()
    a.put((0, 0, 10), (0, 0, 0))
    b.put((300, 0, 10), (0, 0, 0))
    m.tick()
    assert m.flown.pairs[(0, 1)].level == Level.NONE
    b.telemetry.state.link_alive = False
    m.tick()
    e = m.log[-1]
    assert e["level"] == "warning" and e["stale"]
    assert calls == []  # warning: log only by default


def test_conforming_pair_critical_by_straight_lines_takes_no_action_until_lost():
    (a, b), m, _clock, calls = _monitor(intent=Intent(conforms=True))
    a.put((0, 3, 10), (0, 0, 0))
    b.put((40, 0, 10), (-10, 0, 0))
    m.tick()
    assert calls == [] and m.flown.pairs[(0, 1)].level == Level.NONE
    # a real loss of separation is never waved through: both hold at once
    b.put((2, 0, 10), (-8, 0, 0))
    m.tick()
    assert calls == [("hold", 1), ("hold", 0)]


def test_flown_minimum_separation_statistics():
    (a, b), m, _clock, _calls = _monitor()
    for x in (30.0, 12.0, 20.0):
        a.put((0, 0, 10), (0, 0, 0))
        b.put((x, 0, 13), (0, 0, 0))
        m.tick()
    (p,) = m.flown.report()
    assert p["min_distance_h_m"] == np.float64(12.0).round(3)
    assert math.isclose(p["min_normalised_separation"], max(12 / 5, 3 / 2), rel_tol=1e-3)


def test_parse_actions():
    assert parse_actions("critical=rtl")[Level.CRITICAL] == "rtl"
    assert parse_actions(None)[Level.CRITICAL] == "hold"
    for bad in ("critical=explode", "severe=hold"):
        try:
            parse_actions(bad)
        except ValueError as e:
            assert bad.split("=")[0 if "severe" in bad else 1] in str(e)
        else:
            raise AssertionError(bad)


def test_both_holding_inside_the_cylinder_escape_vertically_then_resume():
    (a, b), m, clock, calls = _monitor()
    a.put((0, 0, 10), (0, 0, 0))
    b.put((3, 0, 10.5), (0, 0, 0))
    m.tick()
    assert calls == [("hold", 1), ("hold", 0)]
    clock["t"] = 1.5
    m.tick()
    # the give-way vehicle (b, 0.5 m above a) climbs to V + 1.5 m above a
    assert calls[-1] == ("escape", 1, (0.0, 0.0, 3.0))
    assert sum(c[0] == "escape" for c in calls) == 1
    b.put((3, 0, 13.5), (0, 0, 0))  # up there: outside the cylinder, not closing
    for t in (2.0, 3.5):
        clock["t"] = t
        m.tick()
    assert ("resume", 0) in calls and ("resume", 1) in calls


def test_plans_meeting_soon_escalate_a_warning_to_a_hold():
    (a, b), m, _clock, calls = _monitor(intent=Intent(ttlos_s=3.0))
    # 12 m apart, not closing: only a warning by distance, but their plans meet in 3 s
    a.put((0, 0, 10), (0, 0, 0))
    b.put((8, 0, 10), (0, 0, 0))
    m.tick()
    assert m.flown.pairs[(0, 1)].level == Level.WARNING
    assert calls == [("hold", 1)]
    assert any(e["kind"] == "intent" and "plans meet in 3.0 s" in e["note"] for e in m.log)


def test_plans_meeting_late_do_not_escalate():
    (a, b), m, _clock, calls = _monitor(intent=Intent(ttlos_s=15.0))
    a.put((0, 0, 10), (0, 0, 0))
    b.put((8, 0, 10), (0, 0, 0))
    m.tick()
    assert calls == []


def test_conforming_pair_is_judged_by_its_plans_not_straight_lines():
    # Head-on by straight lines (critical), but both vehicles are on their plans and the
    # plans never meet: no warning, no critical, no action.
    (a, b), m, _clock, calls = _monitor(intent=Intent(ttlos_s=math.inf, conforms=True))
    a.put((0, 3, 10), (0, 0, 0))
    b.put((30, 0, 10), (-10, 0, 0))
    m.tick()
    assert m.flown.pairs[(0, 1)].level == Level.NONE and calls == []
    assert not [e for e in m.log if e["kind"] == "alert"]
    # ... but inside the cylinder is critical whatever the plans say
    b.put((2, 1, 10), (-10, 0, 0))
    m.tick()
    assert m.flown.pairs[(0, 1)].level == Level.CRITICAL and calls


def test_conforming_pair_whose_plans_meet_is_critical():
    (a, b), m, _clock, calls = _monitor(intent=Intent(ttlos_s=2.0, conforms=True))
    a.put((0, 0, 10), (0, 0, 0))
    b.put((18, 0, 10), (0, 0, 0))  # apart and still by straight lines: advisory at most
    m.tick()
    assert m.flown.pairs[(0, 1)].level == Level.CRITICAL and calls == [("hold", 1)]


def test_head_on_that_stays_critical_escapes_vertically_then_laterally_and_ends():
    # Both vehicles stopped nose to nose 6 m apart, both flagged critical by their plans: no
    # amount of waiting clears it. The monitor must escalate deterministically and never hold
    # for ever.
    (a, b), m, clock, calls = _monitor(intent=Intent(ttlos_s=1.0, conforms=True))
    m.hold_max_s = 5.0
    a.put((0, 0, 10), (0, 0, 0))
    b.put((6, 0, 10), (0, 0, 0))
    t = 0.0
    while t < 40.0:
        clock["t"] = t
        m.tick()
        t += 0.5
    kinds = [c[0] for c in calls]
    assert kinds[0] == "hold" and calls[0][1] == 1  # the give-way vehicle first
    escapes = [c for c in calls if c[0] == "escape"]
    assert len(escapes) >= 2
    assert escapes[0][2][:2] == (0.0, 0.0) and escapes[0][2][2] > 0  # vertical first
    assert escapes[1][2][2] == 0.0 and math.hypot(*escapes[1][2][:2]) > 5.0  # then lateral
    assert "resume" in kinds  # bounded: the hold ends
    reasons = [e["reason"] for e in m.log if e["kind"] == "action" and e["action"] == "resume"]
    assert any("hold limit" in r for r in reasons)


class ResumeIntent(Intent):
    """Conforming plans that never meet; ``meets[v]``: seconds until v, resuming now, meets
    the other."""

    def __init__(self, meets):
        super().__init__(conforms=True)
        self.meets = meets

    def resume_ttlos_s(self, v, other):
        return self.meets[v]


def test_held_vehicle_stays_until_resuming_would_not_meet_the_other():
    intent = ResumeIntent({0: math.inf, 1: 3.0})
    (a, b), m, clock, calls = _monitor(intent=intent)
    a.put((0, 0, 10), (0, 0, 0))
    b.put((2, 0, 10), (0, 0, 0))  # inside the cylinder: both hold
    m.tick()
    assert calls == [("hold", 1), ("hold", 0)]
    b.put((8, 0, 10), (0, 0, 0))  # apart again, not closing
    for t in np.arange(0.5, 4.0, 0.5):
        clock["t"] = t
        m.tick()
    # a may go on; b would run into a if it resumed its plan now, so it stays
    assert ("resume", 0) in calls and ("resume", 1) not in calls
    intent.meets[1] = math.inf
    for t in np.arange(4.0, 6.0, 0.5):
        clock["t"] = t
        m.tick()
    assert calls[-1] == ("resume", 1)
    assert not [c for c in calls if c[0] == "escape"]


def test_held_pair_where_neither_may_resume_gets_an_escape_of_the_give_way_vehicle():
    intent = ResumeIntent({0: 2.0, 1: 2.0})
    (a, b), m, clock, calls = _monitor(intent=intent)
    a.put((0, 0, 10), (0, 0, 0))
    b.put((2, 0, 10), (0, 0, 0))
    m.tick()
    b.put((8, 0, 10), (0, 0, 0))
    for t in np.arange(0.5, 3.0, 0.5):
        clock["t"] = t
        m.tick()
    escapes = [c for c in calls if c[0] == "escape"]
    assert escapes and escapes[0][1] == 1 and escapes[0][2][2] > 0  # give-way, vertical
    assert any("neither can resume" in e["reason"] for e in m.log if e["kind"] == "action")
    # once the way is free both go on, and the hold is bounded anyway
    intent.meets.update({0: math.inf, 1: math.inf})
    for t in np.arange(3.0, 6.0, 0.5):
        clock["t"] = t
        m.tick()
    assert ("resume", 0) in calls and ("resume", 1) in calls
