"""A kinematic model of a multicopter flying a waypoint mission with a :class:`VehicleProfile`.

The vehicle follows the straight legs between waypoints. Along the path (arc length ``s``) its
speed obeys, per leg:

- a cruise speed: the commanded speed of the leg, never more than the profile allows on that
  leg's slope (``speed_h / |u_h|`` and ``climb / |u_z|`` or ``descent / |u_z|``; the takeoff
  climb and the final descent use the takeoff and landing speeds);
- speed changes with a jerk-limited (S-curve) profile: acceleration ramps up at the jerk limit,
  holds at the acceleration limit, ramps down; a change ``dv`` takes ``dv/a + a/j`` seconds
  (``2 sqrt(dv/j)`` when it never reaches ``a``) and, by symmetry, covers that time times the
  mean of the two speeds;
- at a waypoint it stops (start, end, hold) or passes at the corner speed
  ``sqrt(a_h R / tan(d/2))`` for a turn by ``d`` with acceptance radius ``R`` (the speed at which
  an arc tangent to both legs inside the acceptance radius needs lateral acceleration ``a_h``, as
  PX4 and ArduPilot compute it), capped by both legs' cruise speeds;
- between those constraints it flies as fast as the limits let it (forward/backward pass).

That is PX4's mission motion. ArduCopter flies a mission differently: every leg is its own
rest-to-rest S-curve (never faster than what half the leg reaches from rest), and at a
pass-through waypoint the next leg's S-curve starts while this one slows down, the two adding
up. :mod:`gcs.core.scurve` keeps that law; a profile whose ``mission_motion`` is
:attr:`~gcs.core.profile.MissionMotion.SCURVE_LEGS` is flown with it (:class:`LegLimits`
carries its :class:`~gcs.core.scurve.WPNav`). PX4's own slow-down and speed-up are in
:mod:`gcs.core.px4motion`.

The parts: the speed changes (:mod:`gcs.core.speedchange`), the legs and their limits
(:mod:`gcs.core.leglimits`), PX4's law (:mod:`gcs.core.px4motion`), the dense samples
(:mod:`gcs.core.motionsamples`); this module solves and flies them.

:func:`fly` gives the arrival time at every waypoint and a densely sampled trajectory whose
piecewise-linear chords stay within ~0.1 m of the modelled motion. The planner uses it to retime
tracks (``gcs.deconflict.retime``), the tests use it to fly exported missions. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core import scurve
from gcs.core.leglimits import LegLimits, leg_limits
from gcs.core.motionsamples import samples, samples_wpnav
from gcs.core.profile import VehicleProfile
from gcs.core.px4motion import solve_px4
from gcs.core.speedchange import peak_m_s, reach_m_s, tchange_s

#: Longest chord of the dense trajectory inside a speed change (s): chord error a dt²/8.
SAMPLE_S = 0.5


@dataclass(frozen=True)
class ModelFlight:
    """A waypoint mission as the model flies it: what :func:`fly` computed.

    Attributes
    ----------
    arrive_s : numpy.ndarray (n,)
        Arrival time at each waypoint, seconds (the first: the start time).
    depart_s : numpy.ndarray (n,)
        Departure time from each waypoint (arrival plus its hold), seconds.
    node_speed_m_s : numpy.ndarray (n,)
        Speed when passing each waypoint (0 where it stops), m/s.
    peak_m_s : numpy.ndarray (n - 1,)
        Highest speed on each leg, m/s.
    cruise_m_s : numpy.ndarray (n - 1,)
        The cruise speed each leg was flown with (commanded speed capped by the limits), m/s.
    leg_s : numpy.ndarray (n - 1,)
        Duration of each leg, seconds.
    t_s, enu_m : numpy.ndarray
        Dense samples of the flight (strictly increasing times; holds as two samples).
    """

    arrive_s: np.ndarray
    depart_s: np.ndarray
    node_speed_m_s: np.ndarray
    peak_m_s: np.ndarray
    cruise_m_s: np.ndarray
    leg_s: np.ndarray
    t_s: np.ndarray
    enu_m: np.ndarray


def solve(lim: LegLimits, speed_m_s, stops) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                    np.ndarray]:
    """Node speeds, leg peak speeds, cruise speeds and leg durations (no sampling).

    ``speed_m_s`` (n - 1,) are the commanded path speeds, ``stops`` (n,) a mask of waypoints
    the vehicle stops at (besides the first and last). Paths laid end to end
    (``leg_limits(..., starts=...)``) are solved in one call. The passes run leg by leg: on
    the few legs of a planned track numpy's per-call cost is more than the loop's (a
    vectorised version measured 2-5x slower on 3-80 legs). ArduCopter's law
    (``lim.wpnav``) is solved leg by leg in closed form instead (:func:`_solve_wpnav`).
    """
    w, peak, cruise, dur, *_ = _solve(lim, speed_m_s, stops)
    return w, peak, cruise, dur


def _solve(lim: LegLimits, speed_m_s, stops) -> tuple:
    """:func:`solve`, and for ArduCopter's law also its curves and overlaps."""
    n = lim.length_m.size
    cruise = np.minimum(np.asarray(speed_m_s, dtype=float), lim.vmax_m_s)
    cruise = np.where(lim.vertical, lim.vmax_m_s, cruise)
    cap = lim.corner_m_s.copy()
    cap[np.asarray(stops, dtype=bool)] = 0.0
    if n:
        cap[1:-1] = np.minimum(cap[1:-1], np.minimum(cruise[:-1], cruise[1:]))
        # vertical legs start and end at rest (PX4 stops around a vertical leg)
        cap[:-1] = np.where(lim.vertical, 0.0, cap[:-1])
        cap[1:] = np.where(lim.vertical, 0.0, cap[1:])
    cap[0] = cap[-1] = 0.0
    if lim.px4 is not None:
        return solve_px4(lim, cruise, cap)
    if lim.wpnav is not None:
        # ArduCopter decides at each corner itself (even a reversal, even onto or off a
        # vertical leg, can overlap), except where its mission has it stop
        passes = ~np.asarray(stops, dtype=bool)
        if lim.stop_node is not None:
            passes &= ~lim.stop_node
        passes[0] = passes[-1] = False
        return _solve_wpnav(lim, cruise, passes)
    w = cap.tolist()
    L, A, J = lim.length_m.tolist(), lim.accel_m_s2.tolist(), lim.jerk_m_s3.tolist()
    C = cruise.tolist()
    for k in range(n):
        w[k + 1] = min(w[k + 1], reach_m_s(w[k], L[k], A[k], J[k]))
    for k in range(n - 1, -1, -1):
        w[k] = min(w[k], reach_m_s(w[k + 1], L[k], A[k], J[k]))
    peak, dur = [0.0] * n, [0.0] * n
    for k in range(n):
        a, j, w0, w1 = A[k], J[k], w[k], w[k + 1]
        # most legs reach their cruise speed (the first test of peak_m_s): the changes into and
        # out of it are then the leg's own, computed once
        vp = max(C[k], w0, w1)
        t1, t2 = tchange_s(vp - w0, a, j), tchange_s(vp - w1, a, j)
        d1, d2 = 0.5 * (w0 + vp) * t1, 0.5 * (vp + w1) * t2
        if d1 + d2 > L[k]:
            vp = peak_m_s(w0, w1, C[k], L[k], a, j)
            t1, t2 = tchange_s(vp - w0, a, j), tchange_s(vp - w1, a, j)
            d1, d2 = 0.5 * (w0 + vp) * t1, 0.5 * (vp + w1) * t2
        cruise_t = max(L[k] - d1 - d2, 0.0) / vp if vp > 0 else 0.0
        peak[k] = vp
        dur[k] = t1 + t2 + cruise_t
    return np.array(w), np.array(peak), cruise, np.array(dur)


def _solve_wpnav(lim: LegLimits, cruise: np.ndarray, passes: np.ndarray) -> tuple:
    """ArduCopter's law (:mod:`gcs.core.scurve`): node speeds, peaks, cruise speeds and leg
    durations (arrival to departure, the overlaps split at their middles), the curves and the
    overlaps (s, per node)."""
    assert lim.wpnav is not None
    c = scurve.curves(lim.length_m, cruise, lim.accel_m_s2, lim.jerk_m_s3, lim.wpnav.ramp_s)
    r, w = scurve.overlaps(c, lim.unit, cruise, passes, lim.wpnav)
    dur = c.duration_s - 0.5 * (r[:-1] + r[1:])
    return w, c.peak_m_s, cruise, dur, c, r


def fly(points_enu_m, speed_m_s, hold_s, profile: VehicleProfile, *, start_s: float = 0.0,
        sample_s: float = SAMPLE_S, takeoff: bool = True) -> ModelFlight:
    """Fly waypoints ``points_enu_m`` (n, 3) with commanded path speeds and holds.

    Parameters
    ----------
    points_enu_m : array (n, 3)
        Waypoints, metres ENU; consecutive ones at least :data:`HOVER_M` apart.
    speed_m_s : array (n - 1,)
        Commanded speed along each leg, m/s (capped by the profile on that leg); > 0 on
        every leg (ValueError naming the leg otherwise).
    hold_s : array (n,)
        Time to hold at each waypoint after arriving (s); the vehicle stops where it is > 0.
    profile : VehicleProfile
    start_s : float
        Departure time from the first waypoint (after its hold), seconds.
    sample_s : float
        Longest chord (s) of the dense samples inside a speed change.
    takeoff : bool
        The first point is on the ground (see :func:`leg_limits`).
    """
    return fly_many([(points_enu_m, speed_m_s, hold_s, start_s)], profile, sample_s=sample_s,
                    takeoff=takeoff)[0]


def fly_many(paths, profile: VehicleProfile, *, sample_s: float = SAMPLE_S,
             takeoff: bool = True) -> list[ModelFlight]:
    """:func:`fly` for several paths with one profile, in one pass over all their legs.

    ``paths`` holds ``(points_enu_m, speed_m_s, hold_s, start_s)`` per path. The paths are
    laid end to end (``leg_limits(..., starts=...)``), solved and sampled together; each one's
    :class:`ModelFlight` is what :func:`fly` gives it alone (its clock and arc length are summed
    on their own, in the same order).
    """
    pts = [np.asarray(p, dtype=float).reshape(-1, 3) for p, *_ in paths]
    for i, (p, (_, v, _, _)) in enumerate(zip(pts, paths, strict=True)):
        _check_speeds(p, v, f"path {i} " if len(paths) > 1 else "")
    sizes = np.array([len(p) for p in pts], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    hold = np.concatenate([np.asarray(h, dtype=float).reshape(-1) for _, _, h, _ in paths])
    gap = np.ones(1)
    speed = np.concatenate([z for i, (_, v, _, _) in enumerate(paths)
                            for z in ((np.asarray(v, dtype=float).reshape(-1),)
                                      + ((gap,) if i + 1 < len(paths) else ()))])
    nodes = np.concatenate(pts)
    lim = leg_limits(nodes, profile, takeoff=takeoff, starts=starts)
    return fly_laid(lim, nodes, speed, hold, starts, [t0 for *_, t0 in paths],
                    sample_s=sample_s)


def _check_speeds(points_enu_m: np.ndarray, speed_m_s, where: str) -> None:
    """ValueError naming the first leg that moves (length > 0) with no positive speed: the
    model would fly it in no time (or not at all)."""
    v = np.asarray(speed_m_s, dtype=float).reshape(-1)
    moves = np.linalg.norm(np.diff(points_enu_m, axis=0), axis=1) > 0
    if v.size != moves.size:
        raise ValueError(f"{where}{moves.size} legs but {v.size} speeds")
    bad = np.flatnonzero(moves & ~(v > 0))
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"{where}leg {k} (waypoint {k} -> {k + 1}): commanded speed "
                         f"{v[k]:g} m/s, must be > 0")


@dataclass(frozen=True)
class Timing:
    """What :func:`fly_times` computed: :class:`ModelFlight`'s times, without its samples.

    ``arrive_s``, ``depart_s`` (n,) and ``leg_s`` (n - 1,), seconds, as in :class:`ModelFlight`.
    """

    arrive_s: np.ndarray
    depart_s: np.ndarray
    leg_s: np.ndarray


def fly_times(points_enu_m, speed_m_s, hold_s, profile: VehicleProfile, *,
              start_s: float = 0.0, takeoff: bool = True,
              limits: LegLimits | None = None) -> Timing:
    """The arrival, departure and leg times of :func:`fly` (the same numbers), without the dense
    samples: for a caller that tunes speeds or holds to meet arrival times. ``limits``: the
    path's :func:`path_limits` (they depend on the points, the profile and ``takeoff`` only),
    for a caller that flies the same path many times."""
    pts = np.asarray(points_enu_m, dtype=float).reshape(-1, 3)
    _check_speeds(pts, speed_m_s, "")
    hold = np.asarray(hold_s, dtype=float).reshape(-1)
    lim = path_limits(pts, profile, takeoff=takeoff) if limits is None else limits
    _, _, _, dur, *_ = _solve(lim, np.asarray(speed_m_s, dtype=float).reshape(-1), hold > 0)
    arrive, depart, _ = _clock(lim, dur, hold, np.zeros(1, dtype=np.int64), [start_s])
    return Timing(arrive, depart, dur)


def path_limits(points_enu_m, profile: VehicleProfile, *, takeoff: bool = True) -> LegLimits:
    """The :class:`LegLimits` :func:`fly` flies one path ``points_enu_m`` (n, 3) with."""
    pts = np.asarray(points_enu_m, dtype=float).reshape(-1, 3)
    return leg_limits(pts, profile, takeoff=takeoff, starts=np.zeros(1, dtype=np.int64))


def _clock(lim: LegLimits, dur: np.ndarray, hold: np.ndarray, starts: np.ndarray, start_s
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arrival and departure times and arc length (m) at every node: each path's clock and arc
    length summed on their own: start, hold 0, leg 0, hold 1, ..."""
    sizes = np.diff(np.append(starts, hold.size)).astype(np.int64)
    arrive, depart, s_node = np.empty(hold.size), np.empty(hold.size), np.empty(hold.size)
    for t0, s0, m in zip(start_s, starts.tolist(), sizes.tolist(), strict=True):
        steps = np.empty(2 * m)
        steps[0], steps[1::2], steps[2::2] = t0, hold[s0:s0 + m], dur[s0:s0 + m - 1]
        acc = np.cumsum(steps)
        depart[s0:s0 + m] = acc[1::2]
        arrive[s0], arrive[s0 + 1:s0 + m] = t0, acc[2::2]
        s_node[s0] = 0.0
        s_node[s0 + 1:s0 + m] = np.cumsum(lim.length_m[s0:s0 + m - 1])
    return arrive, depart, s_node


def fly_laid(lim: LegLimits, nodes_enu_m: np.ndarray, speed_m_s: np.ndarray,
             hold_s: np.ndarray, starts: np.ndarray, start_s, *,
             sample_s: float = SAMPLE_S) -> list[ModelFlight]:
    """The flights of paths already laid end to end (:func:`fly_many`'s second half, for a
    caller that has their :class:`LegLimits`): ``nodes_enu_m`` (n, 3) m, ``speed_m_s`` per
    leg (the legs joining two paths included, at 1 m/s), ``hold_s`` per node, ``starts`` the
    first node of each path, ``start_s`` each path's start time, s."""
    hold = hold_s
    sizes = np.diff(np.append(starts, len(nodes_enu_m))).astype(np.int64)
    pts = [nodes_enu_m[s0:s0 + m] for s0, m in zip(starts.tolist(), sizes.tolist(), strict=True)]
    w, peak, cruise, dur, *curved = _solve(lim, speed_m_s, hold > 0)
    arrive, depart, s_node = _clock(lim, dur, hold, starts, start_s)
    if curved:
        c, r = curved
        t, xyz, path = samples_wpnav(lim, c, r, nodes_enu_m, hold, arrive, depart, starts,
                                      sample_s)
    else:
        t, s, path = samples(lim, w, peak, dur, hold, arrive, depart, s_node, starts,
                              sample_s)
    cuts = np.cumsum(np.bincount(path, minlength=len(pts)))[:-1]
    per = np.split(xyz, cuts) if curved else np.split(s, cuts)
    out = []
    for p, s0, m, tp, q in zip(pts, starts.tolist(), sizes.tolist(), np.split(t, cuts), per,
                               strict=True):
        keep = np.concatenate([[True], np.diff(tp) > 1e-9])
        tp, q = tp[keep], q[keep]
        if curved:
            enu = q
        else:
            sn = s_node[s0:s0 + m]
            # a hold repeats the arc length; interp gives the same point, which is what we want
            enu = np.stack([np.interp(q, sn, p[:, i]) for i in range(3)], axis=1)
        legs = slice(s0, s0 + m - 1)
        out.append(ModelFlight(arrive[s0:s0 + m], depart[s0:s0 + m], w[s0:s0 + m], peak[legs],
                          cruise[legs], dur[legs], tp, enu))
    return out
