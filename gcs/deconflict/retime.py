"""Feasible timing: retime a track so that a vehicle with a given profile really flies it.

A revised (or planned) track is a list of timed points. Flown as a mission, each leg between two
distinct points gets a commanded speed, a point the track lingers at becomes a hold, and the
vehicle accelerates, turns and stops as :mod:`gcs.core.motion` models it. :func:`retime` finds,
per leg, the commanded speed that makes the modelled leg take as long as the track says; where
no speed can (too fast for the profile, or no room to accelerate out of a stop or into a turn)
the leg is flown as fast as the profile allows and the track's time stretches there. The path
keeps its shape; the later legs keep their durations, shifted by the stretch so far.

Retiming plans at the profile's headroom (:meth:`~gcs.core.profile.VehicleProfile.planning`):
every leg's speed, climb/descent rate and acceleration stays at that fraction of the
autopilot's limit, so the vehicle has authority left to keep the plan's clock.

The result carries both the sparse waypoints with their modelled arrival times (what a mission
encodes) and the densely sampled flight (what conflict detection and planning must check).
Retiming the waypoints again gives the same timing. Pure numpy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core.motion import HOVER_M, Flight, fly, leg_limits, solve
from gcs.core.profile import VehicleProfile
from gcs.core.trajectory import Trajectory

#: Commanded speeds never go below this (m/s): the autopilots read 0 as "no change".
MIN_SPEED_M_S = 0.1
#: A leg counts as retimed when it takes this much longer (s) than the track asked.
RETIMED_S = 0.05


@dataclass(frozen=True)
class Retimed:
    """A track as a vehicle with ``profile`` flies it.

    Attributes
    ----------
    waypoints : Trajectory
        The distinct points of the input at their modelled arrival times (a hold is the point
        twice: arrival and departure). A mission encodes these.
    flown : Trajectory
        The modelled flight, densely sampled (chords within ~0.1 m of the motion).
    nodes_enu_m : numpy.ndarray (m, 3)
        The distinct points, metres ENU.
    speed_m_s : numpy.ndarray (m - 1,)
        Commanded speed along each leg between nodes, m/s (the cruise speed of the model).
    hold_s : numpy.ndarray (m,)
        Hold at each node after arriving, seconds.
    flight : Flight
        The model's full answer (arrival times, node speeds, leg durations).
    stretch_s : float
        How much later the flight ends than the input did, seconds (>= 0 up to rounding).
    legs_retimed : int
        Legs that take more than :data:`RETIMED_S` longer than the input asked.
    profile : VehicleProfile
        The limits the timing was modelled with: the asked profile's
        :meth:`~gcs.core.profile.VehicleProfile.planning` (fly the mission with these).
    limits : VehicleProfile
        The profile asked for (the autopilot's limits, with its headroom), for reports.
    """

    waypoints: Trajectory
    flown: Trajectory
    nodes_enu_m: np.ndarray
    speed_m_s: np.ndarray
    hold_s: np.ndarray
    flight: Flight
    stretch_s: float
    legs_retimed: int
    profile: VehicleProfile
    limits: VehicleProfile

    def summary(self) -> dict:
        """For ``report.json``: stretch and retimed legs."""
        return {"stretch_s": round(self.stretch_s, 3), "legs": int(self.speed_m_s.size),
                "legs_retimed": self.legs_retimed,
                "max_speed_m_s": round(float(self.flight.peak_m_s.max(initial=0.0)), 3)}


def nodes_of(track: Trajectory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distinct points, arrival and departure times: points within :data:`HOVER_M` of the
    current node are the vehicle lingering there (a hold, or a wait before departure)."""
    t, p = track.t_s, track.enu_m
    pos = [p[0]]
    arrive = [float(t[0])]
    depart = [float(t[0])]
    for i in range(1, len(track)):
        if float(np.linalg.norm(p[i] - pos[-1])) < HOVER_M:
            depart[-1] = float(t[i])
        else:
            pos.append(p[i])
            arrive.append(float(t[i]))
            depart.append(float(t[i]))
    return np.array(pos), np.array(arrive), np.array(depart)


def _next_speed(speed: np.ndarray, dur: np.ndarray, want: np.ndarray,
                prev: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """The next commanded speeds of the fit: per leg a secant step on ``duration(speed) =
    want`` from the last two rounds, where it is defined and moderate; else the speed scaled
    by ``duration / want`` (which converges only as fast as acceleration time is small)."""
    scaled = speed * dur / want
    if prev is None:
        return scaled
    ds, dd = speed - prev[0], dur - prev[1]
    ok = (np.abs(ds) > 1e-12) & (np.abs(dd) > 1e-12)
    with np.errstate(divide="ignore", invalid="ignore"):
        sec = speed - (dur - want) * ds / np.where(ok, dd, 1.0)
    ok &= (sec > 0.5 * speed) & (sec < 2.0 * speed)
    return np.where(ok, sec, scaled)


def retime(track: Trajectory, profile: VehicleProfile, *, iterations: int = 20) -> Retimed:
    """The track as a vehicle with ``profile`` flies it (see the module docstring).

    Parameters
    ----------
    track : Trajectory
        Revised or planned track; its first point is where the vehicle starts (at rest).
    profile : VehicleProfile
        The vehicle's limits; legs are planned at its headroom of them.
    iterations : int
        Rounds of the speed fit (each one is a model solve; 4-6 usually converge).
    """
    limits, profile = profile, profile.planning()
    nodes, arrive, depart = nodes_of(track)
    hold = depart - arrive
    m = len(nodes)
    if m == 1:
        return Retimed(track, track, nodes, np.zeros(0), hold,
                       fly(nodes, [], hold, profile, start_s=float(arrive[0])), 0.0, 0, profile,
                       limits)
    want = arrive[1:] - depart[:-1]  # leg durations the track asks for
    lim = leg_limits(nodes, profile)
    # legs the track asks to fly in no more than their fastest time are flown flat out; the
    # others start from their mean speed and speed up until the modelled time fits
    fastest = solve(lim, lim.vmax_m_s, hold > 0)[3]
    speed = np.where(want <= fastest * (1 + 1e-6), lim.vmax_m_s,
                     np.clip(lim.length_m / want, MIN_SPEED_M_S, lim.vmax_m_s))
    extra = np.zeros(m)
    last_is_landing = bool(lim.vertical[-1] and lim.unit[-1, 2] < 0)
    prev: tuple[np.ndarray, np.ndarray] | None = None
    for _ in range(iterations):
        dur = solve(lim, speed, (hold + extra) > 0)[3]
        # a vertical leg is flown at the vertical limit: what it saves is a hold at its end,
        # except before the final descent to the ground, which waits at its top
        slack = np.where(lim.vertical, np.maximum(want - dur, 0.0), 0.0)
        extra_new = np.concatenate([[0.0], slack])
        if last_is_landing:
            extra_new[-2] += extra_new[-1]
            extra_new[-1] = 0.0
        new = np.clip(_next_speed(speed, dur, want, prev), MIN_SPEED_M_S, lim.vmax_m_s)
        prev = (speed, dur)
        # numpy.allclose's test, without its overhead (this loop runs for every candidate)
        done = bool((np.abs(new - speed) <= 1e-9 + 1e-5 * np.abs(speed)).all()
                    and (np.abs(extra_new - extra) <= 1e-6 + 1e-5 * np.abs(extra)).all())
        speed, extra = new, extra_new
        if done:
            break
    hold_all = hold + extra
    flight = fly(nodes, speed, hold_all, profile, start_s=float(arrive[0]))
    # sparse waypoints at the modelled times; a held node appears at arrival and departure
    wt, wp = [], []
    for k in range(m):
        wt.append(flight.arrive_s[k])
        wp.append(nodes[k])
        if hold_all[k] > 1e-9:
            wt.append(flight.depart_s[k])
            wp.append(nodes[k])
    wt_a = np.asarray(wt)
    keep = np.concatenate([[True], np.diff(wt_a) > 1e-9])
    waypoints = track.replace(t_s=wt_a[keep], enu_m=np.asarray(wp)[keep])
    flown = track.replace(t_s=flight.t_s, enu_m=flight.enu_m)
    stretch = float(flight.t_s[-1] - track.end_s)
    # a vertical leg's own slack (the hold it gave away) does not count as lateness
    slack = np.where(lim.vertical, np.maximum(want - flight.leg_s, 0.0), 0.0)
    legs_retimed = int(np.sum(flight.leg_s + slack > want + RETIMED_S))
    return Retimed(waypoints, flown, nodes, flight.cruise_m_s, hold_all, flight, stretch,
                   legs_retimed, profile, limits)
