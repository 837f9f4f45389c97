"""ArduCopter's mission law in the motion model, against a step-by-step reference of that law.

The reference here is written independently of :mod:`gcs.core.scurve`: each leg's rest-to-rest
profile is integrated numerically from raised-cosine jerk ramps (ArduCopter's own shape, which
the model replaces by constant jerk of the same mean), its peak found by bisection on the
leg's length, and the mission is stepped at ArduCopter's 400 Hz: the next leg starts at the
first step at which the current one slows down, has no more time left than the next one's
speed-up, and the middle of the overlap is inside the radius, slower than both legs' limits
and within the corner accelerations; the waypoint is reached at the middle of the overlap.
"""

import math
import warnings

import numpy as np
import pytest

from gcs.core import scurve
from gcs.core.motion import fly
from gcs.core.profile import ARDUPILOT

DT = 0.0025  # ArduCopter's main loop


class _Leg:
    """A rest-to-rest leg, integrated numerically from its jerk (raised-cosine ramps)."""

    def __init__(self, length, vmax, a, j, tj):
        self.length = length

        def accel_part(v):  # jerk series of a speed-up 0 -> v
            if v >= a * (a / j + tj):
                ap, t4 = a, v / a - (a / j + tj)
            else:  # ap (ap / j + tj) = v
                ap, t4 = 0.5 * j * (math.sqrt(tj * tj + 4 * v / j) - tj), 0.0
            t2 = ap / j - tj
            assert t2 >= -1e-9, "profile needs a narrower ramp (not exercised here)"
            h = 1e-4
            def ramp(up):
                u = np.arange(0, tj, h)
                c = 0.5 * j * (1 - np.cos(math.pi * u / tj))
                return c if up else c[::-1]
            one = np.concatenate([ramp(True), np.full(round(max(t2, 0) / h), j), ramp(False)])
            jerk = np.concatenate([one, np.zeros(round(t4 / h)), -one])
            acc = np.cumsum(jerk) * h
            vel = np.cumsum(acc) * h
            pos = np.cumsum(vel) * h
            return h, acc, vel, pos

        def dist(v):
            return accel_part(v)[3][-1]

        lo, hi = 0.0, vmax
        if 2 * dist(vmax) > length:
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if 2 * dist(mid) <= length else (lo, mid)
            peak = lo
        else:
            peak = vmax
        h, acc, vel, pos = accel_part(peak)
        self.peak = peak
        self.t_acc = len(vel) * h
        d_a = pos[-1]
        cruise = (length - 2 * d_a) / peak
        self.duration = 2 * self.t_acc + cruise
        self._h, self._acc, self._vel, self._pos, self._cruise = h, acc, vel, pos, cruise

    def at(self, t):
        """(position, speed, acceleration) along the leg at its own time t."""
        t = min(max(t, 0.0), self.duration)
        ta, h = self.t_acc, self._h
        if t <= ta:
            i = min(int(t / h), len(self._vel) - 1)
            return self._pos[i], self._vel[i], self._acc[i]
        if t <= ta + self._cruise:
            return self._pos[-1] + self.peak * (t - ta), self.peak, 0.0
        p, v, a = self.at(self.duration - t)
        return self.length - p, v, -a


def _reference(points, vmax, prof):
    """Arrival times and positions (at DT) of the mission flown by the law, step by step."""
    pts = np.asarray(points, float)
    d = np.diff(pts, axis=0)
    lengths = np.linalg.norm(d, axis=1)
    units = d / lengths[:, None]
    legs = [_Leg(L, vmax, prof.accel_h_m_s2, prof.jerk_m_s3, 2 * scurve.INPUT_TC_S)
            for L in lengths]
    radius, corner = prof.acceptance_radius_m, 2 * prof.accel_h_m_s2
    k, tk, tn = 0, 0.0, None  # this leg, its time, the next leg's time (None: not started)
    prev_tail = None  # (leg, its time) of the previous leg while it still runs
    t, arrive, track = 0.0, [0.0], []
    while k < len(legs):
        t += DT
        tk += DT
        if prev_tail is not None:
            prev_tail = (prev_tail[0], prev_tail[1] + DT)
        leg = legs[k]
        rem = leg.duration - tk
        if tn is None and k + 1 < len(legs):
            nxt = legs[k + 1]
            if tk >= leg.duration - leg.t_acc and rem <= nxt.t_acc:
                pk, vk, ak = leg.at(tk + rem / 2)
                pn, vn, an = nxt.at(rem / 2)
                pos = -units[k] * (leg.length - pk) + units[k + 1] * pn
                vel = units[k] * vk + units[k + 1] * vn
                acc = units[k] * ak + units[k + 1] * an
                if (np.linalg.norm(pos) < radius and np.linalg.norm(vel) < vmax
                        and math.hypot(acc[0], acc[1]) < corner and abs(acc[2]) < 1.0):
                    tn = DT
        elif tn is not None:
            tn += DT
        where = pts[k] + units[k] * leg.at(tk)[0]
        if prev_tail is not None:
            where -= units[k - 1] * (legs[k - 1].length - legs[k - 1].at(prev_tail[1])[0])
        if tn is not None:
            where += units[k + 1] * legs[k + 1].at(tn)[0]
        track.append((t, *where))
        if tn is not None and tn >= rem:  # the middle of the overlap: reached, go on
            arrive.append(t)
            prev_tail, k, tk, tn = (leg, tk), k + 1, tn, None
        elif tk >= leg.duration and tn is None:  # a stop
            arrive.append(t)
            prev_tail, k, tk = None, k + 1, 0.0
    return np.array(arrive), np.array(track)


CASES = {
    "straight chain of short legs": [[0, 0, 10], [22, 0, 10], [44, 0, 10], [68, 0, 10]],
    "gentle turns": [[0, 0, 10], [24, 0, 10], [46, 4, 10], [66, 12, 10], [88, 12, 12]],
    "a right angle and a long leg": [[0, 0, 10], [30, 0, 10], [30, 30, 10], [120, 30, 10]],
    "a reversal": [[0, 0, 10], [40, 0, 10], [0, 1, 10]],
    "a climb on the way": [[0, 0, 10], [25, 0, 10], [50, 0, 14], [75, 0, 14]],
}


@pytest.mark.parametrize("name", list(CASES))
def test_ardupilot_law_matches_a_step_by_step_reference(name):
    pts = CASES[name]
    vmax = 8.0
    f = fly(pts, [vmax] * (len(pts) - 1), [0.0] * len(pts), ARDUPILOT)
    arrive, track = _reference(pts, vmax, ARDUPILOT)
    # (the reference starts an overlap at the first 2.5 ms step that passes the check)
    np.testing.assert_allclose(f.arrive_s, arrive, atol=0.05)
    # the dense trajectory lies on the reference's path (the corners cut alike) ...
    gap = np.linalg.norm(f.enu_m[:, None, :] - track[None, :, 1:], axis=2).min(axis=1)
    assert gap.max() < 0.05
    # ... and is where the reference is at the same times, within the arrival tolerance
    ref = np.stack([np.interp(f.t_s, track[:, 0], track[:, i]) for i in (1, 2, 3)], axis=1)
    assert np.linalg.norm(f.enu_m - ref, axis=1).max() < 0.05 * 8.0
    np.testing.assert_allclose(f.enu_m[-1], pts[-1])


def test_short_legs_never_pass_the_peak_they_reach_alone():
    # 22 m at WPNAV_ACCEL 2.5 m/s², WPNAV_JERK 1 m/s³: under 5 m/s whatever the command (the
    # speed real ArduCopter SITL topped out at on the paper-crossing plan's legs)
    pts = [[0, 0, 10], [22, 0, 10], [44, 0, 10], [66, 0, 10], [88, 0, 10]]
    f = fly(pts, [10.0] * 4, [0.0] * 5, ARDUPILOT)
    v = np.linalg.norm(np.diff(f.enu_m, axis=0), axis=1) / np.diff(f.t_s)
    assert 4.5 < v.max() < 4.8
    assert np.all(f.peak_m_s < 4.8)
    # on a straight chain each waypoint is passed near that peak, not at a stop
    assert np.all(f.node_speed_m_s[1:-1] > 4.0)


def test_a_hold_is_a_stop_and_a_corner_stays_inside_the_radius():
    pts = np.array([[0, 0, 10], [30, 0, 10], [30, 30, 10], [60, 30, 10]], float)
    f = fly(pts, [8.0] * 3, [0, 0, 3.0, 0], ARDUPILOT)
    assert f.node_speed_m_s[2] == 0.0 and f.depart_s[2] - f.arrive_s[2] == pytest.approx(3.0)
    at_hold = f.enu_m[(f.t_s >= f.arrive_s[2]) & (f.t_s <= f.depart_s[2])]
    np.testing.assert_allclose(at_hold, np.repeat(pts[2:3], len(at_hold), axis=0))
    d = np.linalg.norm(f.enu_m - pts[1], axis=1)
    assert 0 < f.node_speed_m_s[1] and d.min() < ARDUPILOT.acceptance_radius_m


def test_batched_ardupilot_flights_equal_single_ones():
    rng = np.random.default_rng(3)
    paths = []
    for _ in range(5):
        m = int(rng.integers(2, 7))
        p = np.cumsum(rng.normal(0, 20, (m, 3)), axis=0)
        paths.append((p, rng.uniform(0.5, 10, m - 1), np.where(rng.random(m) < 0.3, 2.0, 0.0),
                      float(rng.uniform(0, 20))))
    from gcs.core.motion import fly_many
    for path, got in zip(paths, fly_many(paths, ARDUPILOT), strict=True):
        alone = fly(*path[:3], ARDUPILOT, start_s=path[3])
        np.testing.assert_array_equal(got.t_s, alone.t_s)
        np.testing.assert_array_equal(got.enu_m, alone.enu_m)
        np.testing.assert_array_equal(got.arrive_s, alone.arrive_s)


@pytest.mark.parametrize("length_m, vmax_m_s", [(0.0, 5.0), (20.0, 0.0), (0.0, 0.0),
                                                (20.0, -1.0)])
def test_a_leg_with_no_length_or_no_speed_does_not_move(length_m, vmax_m_s):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no 0 / 0 on the way
        c = scurve.curves(np.array([length_m]), np.array([vmax_m_s]), np.array([2.5]),
                          np.array([1.0]), 2.0 * scurve.INPUT_TC_S)
    assert c.duration_s.tolist() == [0.0] and c.peak_m_s.tolist() == [0.0]
    for f in ("t_s", "accel", "speed", "pos"):
        assert np.isfinite(getattr(c, f)).all()
    # the tiniest leg still moves (the simulator's waypoint navigation flies one for a
    # waypoint where the vehicle already is)
    tiny = scurve.curves(np.array([1e-6]), np.array([0.1]), np.array([2.5]), np.array([1.0]),
                         2.0 * scurve.INPUT_TC_S)
    assert 0.0 < float(tiny.duration_s[0]) < 1.0
    assert float(scurve.state(tiny, [0], tiny.duration_s)[0][0]) == pytest.approx(1e-6)
