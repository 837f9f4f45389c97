"""The monitor with the plans' intent on scripted flights: quiet when conforming, early on threats.

Each test flies hand-made plans by writing telemetry (position, velocity) for every vehicle at
10 Hz on a fake clock into a :class:`~gcs.fly.monitor.Monitor` that has the real
:class:`~gcs.fly.intent.PlanIntent`, logging only. A conforming flight of plans that keep the
cylinder (adjacent pads, side by side, taking off to takeoff height before the plan's clock
starts) must raise no warning or critical alert; a vehicle leaving its plan towards another, a
stale vehicle, a late vehicle and a pair flying plans that really meet must be flagged before
separation is lost.
"""

from __future__ import annotations

import numpy as np
import pytest

from gcs.core.limits import Margins
from gcs.core.trajectory import GeodeticOrigin, Trajectory, enu_to_geodetic
from gcs.fly.conformance import ConformanceBound, fit_plan, pad_window_s
from gcs.fly.intent import PlanIntent
from gcs.fly.monitor import Monitor
from gcs.fly.separation import Level, Thresholds
from gcs.link import Telemetry, VehicleState

ORIGIN = GeodeticOrigin(47.0, 8.0, 500.0)
LOG_ONLY = {Level.ADVISORY: "log", Level.WARNING: "log", Level.CRITICAL: "log"}
TH = Thresholds()  # H 5 m, V 2 m, critical 4 s, warning 10 s


class Link:
    def __init__(self, name, clock):
        self.name, self.clock = name, clock
        self.telemetry = Telemetry(VehicleState(link_alive=True, armed=True, in_air=True))

    def put(self, enu, vel_enu):
        lat, lon, alt = enu_to_geodetic(np.asarray(enu, float), ORIGIN)
        s = self.telemetry.state
        s.lat_deg, s.lon_deg, s.alt_amsl_m = float(lat), float(lon), float(alt)
        s.vel_ned_m_s = (float(vel_enu[1]), float(vel_enu[0]), -float(vel_enu[2]))
        s.last_position = self.clock["t"]


def _plan(name, pad, dest, *, depart_s=0.0, alt_m=6.0, speed_m_s=5.0):
    """On the pad until ``depart_s``, climb 2 m/s, level flight to ``dest``, descend, land."""
    pad, dest = np.asarray(pad, float), np.asarray(dest, float)
    t_up = depart_s + alt_m / 2.0
    t_there = t_up + float(np.linalg.norm(dest - pad)) / speed_m_s
    pts = [(*pad, 0.0), (*pad, 0.0), (*pad, alt_m), (*dest, alt_m), (*dest, 0.0)]
    return Trajectory([0.0, depart_s + 1e-3, t_up, t_there, t_there + alt_m / 1.5],
                      np.array(pts), ORIGIN, name)


def _velocity(plan, t):
    return (plan.position_at(t + 0.05) - plan.position_at(t - 0.05)) / 0.1


def fly(plans, where, *, t_end_s=None, silent=None, bound=None, keep=True):
    """Fly ``where(k, t) -> (pos, vel)`` for every vehicle at 10 Hz; returns (monitor, clock).

    ``silent(k, t)`` -> True: no telemetry from vehicle ``k`` at ``t``. ``keep`` False: the
    intent has no clock, so it carries the offset of the moment over pads and landing spots.
    """
    clock = {"t": 0.0}
    links = [Link(p.name, clock) for p in plans]
    m = Monitor(links, ORIGIN, TH, lambda stamp: clock["t"] - stamp, lambda: clock["t"],
                policy=dict(LOG_ONLY))
    m.intent = PlanIntent(plans, plan_time_s=lambda k: clock["t"], held=lambda k: False,
                          thresholds=TH, bound=bound,
                          clock_s=(lambda: clock["t"]) if keep else None)
    t_end = t_end_s if t_end_s is not None else max(p.end_s for p in plans)
    for t in np.arange(0.0, t_end, 0.1):
        clock["t"] = float(t)
        for k, link in enumerate(links):
            if silent is None or not silent(k, t):
                link.put(*where(k, t))
        m.tick()
    return m, clock


def on_plan(plans, *, takeoff_alt_m=5.0, wobble_m=0.6, seed=0):
    """Each vehicle on its plan with a slow horizontal wobble (gusts) of up to ``wobble_m``;
    over its pad it is already at takeoff height while its plan climbs (as the flight does)."""
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, (len(plans), 2))

    def where(k, t):
        p = plans[k].position_at(t).copy()
        v = _velocity(plans[k], t)
        w = 2 * np.pi / 7.0
        p[:2] += wobble_m * np.sin(w * t + phase[k])
        v[:2] += wobble_m * w * np.cos(w * t + phase[k])
        if t < pad_window_s(plans[k])[0]:
            p[2] = max(p[2], takeoff_alt_m)
            v[2] = 0.0 if p[2] == takeoff_alt_m else v[2]
        return p, v

    return where


def alerts(m, min_level="warning"):
    order = ["none", "advisory", "warning", "critical"]
    return [e for e in m.log if e["kind"] == "alert"
            and order.index(e["level"]) >= order.index(min_level)]


def first_alert_s(m, level):
    got = [e["t_s"] for e in alerts(m, level)]
    return got[0] if got else None


def loss_s(plans, where):
    """First time (10 Hz) the vehicles as flown are inside the cylinder."""
    for t in np.arange(0.0, max(p.end_s for p in plans), 0.1):
        a, b = where(0, t)[0], where(1, t)[0]
        if np.hypot(*(a - b)[:2]) < TH.separation.h_m and abs(a[2] - b[2]) < TH.separation.v_m:
            return float(t)
    return None


def side_by_side():
    # Adjacent pads 8 m apart (1.6 H), take off together, fly side by side, land side by side.
    return [_plan("a", (0, 0), (60, 0)), _plan("b", (0, 8), (60, 8))]


def test_conforming_side_by_side_flight_from_adjacent_pads_raises_no_warning():
    plans = side_by_side()
    m, _ = fly(plans, on_plan(plans))
    assert alerts(m) == []
    # ... whereas the straight-line proximity rules alone would have warned (pads 8 m apart
    # are inside H + the warning margin)
    m0, _ = fly(plans, on_plan(plans), t_end_s=3.0)
    m0.intent = None
    m0.tick()
    assert m0.flown.pairs[(0, 1)].level >= Level.WARNING


def test_vehicle_leaving_its_plan_towards_another_is_critical_in_time():
    # Side by side 20 m apart; at t = 8 s vehicle b turns towards a at 3 m/s.
    plans = [_plan("a", (0, 0), (80, 0)), _plan("b", (0, 20), (80, 20))]
    steady = on_plan(plans, wobble_m=0.3)

    def where(k, t):
        p, v = steady(k, t)
        if k == 1 and t > 8.0:
            p = p.copy()
            p[1] -= 3.0 * (t - 8.0)
            v = v.copy()
            v[1] -= 3.0
        return p, v

    lost = loss_s(plans, where)
    assert lost is not None and 12.5 < lost < 13.5
    m, _ = fly(plans, where, t_end_s=lost)
    crit = first_alert_s(m, "critical")
    # warned within a few ticks of leaving (it is then 5 s from the cylinder), critical 4 s
    # from it by straight lines (gusts wobble that by a few tenths)
    assert first_alert_s(m, "warning") <= 8.5
    assert crit is not None and crit <= 9.5 and lost - crit >= TH.critical_ttlos_s - 0.5
    assert alerts(m, "warning")[0]["pair"] == ["a", "b"]


def test_stale_vehicle_is_flagged_even_on_a_verified_plan():
    plans = side_by_side()
    m, _ = fly(plans, on_plan(plans), t_end_s=14.0, silent=lambda k, t: k == 1 and t > 10.0)
    got = alerts(m)
    assert got and got[0]["stale"] and 12.0 <= got[0]["t_s"] <= 12.3  # stale after 2 s


def test_late_vehicle_beyond_the_tolerance_is_judged_on_what_it_does():
    # Crossing plans 3 s apart at the crossing (a at 11 s, b at 14 s); a flies 3 s late (it
    # left its pad late and never caught up), so it meets b there.
    a = _plan("a", (-40, 0), (40, 0))
    b = _plan("b", (0, -40), (0, 40), depart_s=3.0)
    plans = [a, b]
    late = Trajectory(a.t_s + 3.0, a.enu_m, ORIGIN, "a")
    steady = on_plan([late, b], wobble_m=0.3)
    lost = loss_s(plans, steady)
    assert lost is not None and 12.0 < lost < 14.0
    m, _ = fly(plans, steady, t_end_s=lost)
    fit = fit_plan(a, *steady(0, 8.0), 8.0, ConformanceBound())
    assert not fit.conforms and "s late" in fit.reason and abs(fit.timing_error_s - 3.0) < 0.2
    crit = first_alert_s(m, "critical")
    assert crit is not None and lost - crit >= TH.critical_ttlos_s - 0.2


def test_conforming_pair_whose_plans_really_meet_is_warned_and_critical_early():
    # A deliberately unverified plan: both cross the same point at the same time.
    plans = [_plan("a", (-40, 0), (40, 0)), _plan("b", (0, -40), (0, 40))]
    where = on_plan(plans, wobble_m=0.3)
    lost = loss_s(plans, where)
    assert lost is not None
    m, _ = fly(plans, where, t_end_s=lost)
    assert m.intent.conforms(0) and m.intent.conforms(1)  # on their plans all along
    warn, crit = first_alert_s(m, "warning"), first_alert_s(m, "critical")
    assert warn is not None and lost - warn >= TH.warning_ttlos_s - 0.2
    assert crit is not None and lost - crit >= TH.critical_ttlos_s - 0.2


def test_bound_from_the_plan_trusts_a_wandering_gps_within_the_margin_and_nothing_beyond():
    # b's GPS reads 1.8 m towards a for the whole flight (a wandering error, 0.5 m per axis
    # reported as 0.71 m horizontal RMS) on top of 0.6 m of gusts; truly b is on its plan,
    # 8 m from a. The plan was made with 2 m / 1 m margins and 1 s of timing tolerance.
    plans = side_by_side()
    steady = on_plan(plans)

    def where(k, t):
        p, v = steady(k, t)
        if k == 1:
            p = p - np.array([0.0, 1.8, 0.0])
        return p, v

    acc = np.array([0.71, 0.71])
    from_plan = ConformanceBound.from_plan(Margins(2.0, 1.0), 1.0, accuracy_h_m=acc,
                                           accuracy_v_m=0.5)
    assert np.allclose(from_plan.cross_track_h_m, 2.0 + 3 * 0.71)
    assert from_plan.cross_track_v_m == 2.5 and from_plan.timing_s == 1.0
    m, _ = fly(plans, where, bound=lambda: from_plan)
    assert alerts(m) == []
    # a fixed 2 m bound takes the GPS error for leaving the plan, and warns
    m_fixed, _ = fly(plans, where, bound=ConformanceBound(cross_track_h_m=2.0))
    assert alerts(m_fixed) and "off its plan horizontally" in str(alerts(m_fixed)[0]["off_plan"])
    # further off than the margin and the position error explain is not trusted
    a = plans[0]
    t = 10.0
    off = a.position_at(t) + np.array([0.0, -(2.0 + 3 * 0.71 + 0.3), 0.0])
    one = ConformanceBound.from_plan(Margins(2.0, 1.0), 1.0, accuracy_h_m=0.71)
    fit = fit_plan(a, off, _velocity(a, t), t, one)
    assert not fit.conforms and "off its plan horizontally" in fit.reason
    # ... and without a reported accuracy the bound is the plan's margin alone
    plain = ConformanceBound.from_plan(Margins(2.0, 1.0), 1.0)
    near = a.position_at(t) + np.array([0.0, -2.3, 0.0])
    assert not fit_plan(a, near, _velocity(a, t), t, plain).conforms
    assert fit_plan(a, near, _velocity(a, t), t, one).conforms


def test_a_vehicle_late_beyond_the_bound_but_within_the_margins_of_its_plan_then_conforms():
    # the planner kept the pair apart for any position within the margins (2 m) of the plan at
    # any time within the tolerance (1 s). On a 5 m/s leg 1.3 s late is 1.5 m behind where
    # the plan was 1 s ago: within it; 1.6 s late is 3 m behind: not, "1.6 s late". Leaving
    # a hold (the plan accelerating from rest) 1.5 s late is a few decimetres: within it.
    a = _plan("a", (0, 0), (80, 0))
    t = 10.0
    plain = ConformanceBound.from_plan(Margins(2.0, 1.0), 1.0)
    for late_s, conforms in ((0.5, True), (1.3, True), (1.6, False), (3.0, False)):
        fit = fit_plan(a, a.position_at(t - late_s), _velocity(a, t - late_s), t, plain)
        assert fit.conforms is conforms, late_s
        assert fit.timing_error_s == pytest.approx(late_s, abs=0.05)
        assert abs(fit.along_t_s - t) <= 1.0 + 1e-9
        if not conforms:
            assert fit.reason == f"{late_s:.1f} s late"
    # with 0.71 m of reported accuracy the offset may be 3 sigma more: 1.6 s late conforms
    acc = ConformanceBound.from_plan(Margins(2.0, 1.0), 1.0, accuracy_h_m=0.71)
    assert fit_plan(a, a.position_at(t - 1.6), _velocity(a, t - 1.6), t, acc).conforms
    assert not fit_plan(a, a.position_at(t - 2.0), _velocity(a, t - 2.0), t, acc).conforms
    # leaving the pad hold: a hovers at (0, 0, 6) until 3 s; 1.5 s late, it has not moved
    hover = Trajectory([0.0, 3.0, 4.0, 5.0, 20.0],
                       np.array([(0, 0, 6), (0, 0, 6), (0.5, 0, 6), (2.5, 0, 6), (77.5, 0, 6)],
                                float), ORIGIN, "h")
    fit = fit_plan(hover, (0.05, 0.0, 6.0), (0.0, 0.0, 0.0), 4.5, plain)
    assert fit.timing_error_s > 1.0 and fit.conforms
    assert not fit_plan(hover, (0.05, 0.0, 6.0), (0.0, 0.0, 0.0), 6.5, plain).conforms


def test_conforming_vehicle_far_behind_a_slow_leg_is_predicted_where_it_really_is():
    # a's plan: 1 m/s for 10 s, then 8 m/s east. a flies it 3 s late: 3 m behind on the slow
    # leg, within the margins of where its plan was one tolerance ago, so it conforms. b
    # crosses a's path at x = 40 when a really gets there (16.4 s), not when its plan does.
    a = Trajectory([0.0, 10.0, 20.0], np.array([(0, 0, 6), (10, 0, 6), (90, 0, 6)], float),
                   ORIGIN, "a")
    late = 3.0
    over_s = 10.0 + 30.0 / 8.0 + late
    b = Trajectory([0.0, 30.0], np.array([(40, -8 * over_s, 6), (40, 8 * (30 - over_s), 6)],
                                         float), ORIGIN, "b")
    plans = [a, b]

    def where(k, t):
        if k == 0:
            t = max(t - late, 0.0)
        return plans[k].position_at(t), _velocity(plans[k], t)

    lost = loss_s(plans, where)
    assert lost is not None and 16.0 < lost < 17.0
    fit = fit_plan(a, *where(0, 6.0), 6.0, ConformanceBound())
    assert fit.conforms and fit.timing_error_s == pytest.approx(late, abs=0.05)
    assert fit.along_t_s == pytest.approx(6.0 - 1.5)  # judged one tolerance late ...
    assert fit.found_t_s == pytest.approx(3.0, abs=0.05)  # ... predicted from where it is
    assert np.allclose(fit.found_offset_enu_m, 0.0, atol=0.05)
    m, _ = fly(plans, where, t_end_s=lost)
    # warned as its plan's speed-up comes within the look-ahead from where a really is
    # (predicted from one tolerance late, a's speed-up was 1.5 s early: first alert 3.3 s
    # ahead of the loss, a critical)
    warn = first_alert_s(m, "warning")
    assert warn is not None and lost - warn >= TH.warning_ttlos_s - 0.5


def landing_beside_a_standing_vehicle(from_enu=(0, 45.98)):
    """a lands at (0, 0) and stands there from t = 15 s; b flies (from the north) to its
    landing spot 5.98 m north of a (H + 0.98 m: the ground margin such pads leave), over it at
    t = 17 s, and descends 6 m by t = 21 s."""
    return [_plan("a", (-40, 0), (0, 0)), _plan("b", from_enu, (0, 5.98), depart_s=6.0)]


def test_landing_beside_a_standing_vehicle_after_an_overshoot_raises_no_warning():
    # b overshoots its spot by 1.1 m towards a as it arrives (rising over 1 s, then its
    # position loop takes it back) and lands on its spot: separation kept all along.
    plans = landing_beside_a_standing_vehicle()
    steady = on_plan(plans, wobble_m=0.3)

    def over(t):  # (offset towards a, m; its rate, m/s)
        if t < 17.0:
            return 0.0, 0.0
        if t < 18.0:
            return 1.1 * (t - 17.0), 1.1
        return 1.1 * np.exp(-(t - 18.0) / 0.7), -1.1 / 0.7 * np.exp(-(t - 18.0) / 0.7)

    def where(k, t):
        p, v = steady(k, t)
        if k == 1:
            s, ds = over(t)
            p, v = p - np.array([0.0, s, 0.0]), v - np.array([0.0, ds, 0.0])
        return p, v

    assert loss_s(plans, where) is None
    m, _ = fly(plans, where)
    assert m.intent.conforms(1) and alerts(m) == []
    # carrying the overshoot of the moment all the way down had b land inside a's cylinder
    m_now, _ = fly(plans, where, keep=False)
    got = alerts(m_now)
    assert got and got[0]["pair"] == ["a", "b"] and got[0]["judged_on"] == "plans"


def test_landing_vehicle_that_keeps_drifting_towards_a_standing_one_is_warned_early():
    # b flies west to its spot, its whole leg 1.6 m south, towards a (within its 2 m bound:
    # it conforms), and keeps that offset down to the ground: it lands 4.38 m from a.
    plans = landing_beside_a_standing_vehicle(from_enu=(40, 5.98))
    steady = on_plan(plans, wobble_m=0.3)

    def where(k, t):
        p, v = steady(k, t)
        if k == 1 and t > 10.0:
            p = p - np.array([0.0, 1.6, 0.0])
        return p, v

    lost = loss_s(plans, where)
    assert lost is not None and 19.0 < lost < 21.0
    m, _ = fly(plans, where, t_end_s=lost)
    assert m.intent.conforms(1)
    warn, crit = first_alert_s(m, "warning"), first_alert_s(m, "critical")
    # as early as the offset of the moment would have it: when the plan's descent comes
    # within the warning look-ahead, and critical 4 s before the loss
    m_now, _ = fly(plans, where, t_end_s=lost, keep=False)
    assert warn is not None and lost - warn >= TH.warning_ttlos_s - 0.5
    assert abs(warn - first_alert_s(m_now, "warning")) <= 0.3
    assert crit is not None and lost - crit >= TH.critical_ttlos_s - 0.5


def test_landing_vehicle_drifting_ever_further_towards_a_standing_one_is_warned_early():
    # b, on its plan until 16 s, then drifts south towards a at 0.4 m/s (its offset growing
    # the whole time, within its 2 m bound: it conforms) while over its landing spot.
    plans = landing_beside_a_standing_vehicle(from_enu=(40, 5.98))
    steady = on_plan(plans, wobble_m=0.0)

    def where(k, t):
        p, v = steady(k, t)
        if k == 1 and t > 16.0:
            p = p - np.array([0.0, min(0.4 * (t - 16.0), 1.9), 0.0])
            v = v - np.array([0.0, 0.4 if t < 16.0 + 1.9 / 0.4 else 0.0, 0.0])
        return p, v

    lost = loss_s(plans, where)
    assert lost is not None and 19.0 < lost < 20.5
    m, _ = fly(plans, where, t_end_s=lost)
    assert m.intent.conforms(1)
    # as early as carrying the offset of the moment: the 3 s average of a growing offset
    # trails it by ~1.2 m, which pulled b back towards its spot (warned 0.8 s later, 0.4 s
    # before the loss)
    m_now, _ = fly(plans, where, t_end_s=lost, keep=False)
    now = first_alert_s(m_now, "warning")
    warn = first_alert_s(m, "warning")
    assert now is not None and lost - now >= 1.0
    assert warn is not None and warn <= now + 0.2
