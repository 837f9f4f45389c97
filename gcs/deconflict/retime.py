"""Feasible timing: retime a track so that a vehicle with a given profile really flies it.

A revised (or planned) track is a list of timed points. Flown as a mission, each leg between two
distinct points gets a commanded speed, a point the track lingers at becomes a hold, and the
vehicle accelerates, turns and stops as :mod:`gcs.core.motion` models it. :func:`retime` finds,
per leg, the commanded speed that makes the modelled leg take as long as the track says; where
no speed can (too fast for the profile, or no room to accelerate out of a stop or into a turn)
the leg is flown as fast as the profile allows and the track's time stretches there. A leg the
track asks slower than :data:`MIN_SPEED_M_S` (or a vertical one slower than the vertical limit)
is flown at that speed and holds at its end for the rest of its time. The path keeps its shape;
the later legs keep their durations, shifted by the stretch so far.

Retiming plans at the profile's headroom (:meth:`~gcs.core.profile.VehicleProfile.planning`):
every leg's speed, climb/descent rate and acceleration stays at that fraction of the
autopilot's limit, so the vehicle has authority left to keep the plan's clock.

The result carries both the sparse waypoints with their modelled arrival times (what a mission
encodes) and the densely sampled flight (what conflict detection and planning must check).
Retiming the waypoints again gives the same timing. Pure numpy, no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.core.arrays import ranks
from gcs.core.leglimits import HOVER_M, LegLimits, leg_limits
from gcs.core.motion import ModelFlight, fly_laid, solve
from gcs.core.profile import VehicleProfile
from gcs.core.trajectory import Trajectory

#: Commanded speeds never go below this (m/s): the autopilots read 0 as "no change".
MIN_SPEED_M_S = 0.1
#: A leg counts as retimed when it takes this much longer (s) than the track asked.
RETIMED_S = 0.05
#: A wait shorter than this (s) is no hold: the vehicle passes there. A hold makes the model
#: stop at its node, so the rounding left in a retimed track's own times (~1e-15 s) must not
#: turn a pass into a stop when the track is retimed again.
HOLD_S = 1e-6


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
    flight : ModelFlight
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
    flight: ModelFlight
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
    return retime_many([track], profile, iterations=iterations)[0]


def retime_many(tracks: Sequence[Trajectory], profile: VehicleProfile, *,
                iterations: int = 20) -> list[Retimed]:
    """:func:`retime` of several tracks with one profile, in one pass.

    The planner retimes all of a vehicle's candidate manoeuvres at once: their legs are laid
    end to end (:func:`gcs.core.motion.leg_limits` ``starts``) so that every round of the speed
    fit is one model solve for all of them, and the flights are sampled together
    (:func:`gcs.core.motion.fly_laid`, on the leg limits the fit used). Each track's fit stops
    when it has converged, as it would alone, so each answer is the one :func:`retime` gives.
    """
    limits, prof = profile, profile.planning()
    split = [nodes_of(tr) for tr in tracks]
    sizes = np.array([len(nd) for nd, _, _ in split], dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    nodes = np.concatenate([nd for nd, _, _ in split])
    arrive = np.concatenate([a for _, a, _ in split])
    depart = np.concatenate([d for _, _, d in split])
    hold = np.where(depart - arrive > HOLD_S, depart - arrive, 0.0)
    lim = leg_limits(nodes, prof, starts=starts)
    nl = lim.length_m.size
    gap = np.zeros(nl, dtype=bool)
    gap[starts[1:] - 1] = True
    track_of_leg = np.searchsorted(starts, np.arange(nl), side="right") - 1
    track_of_node = np.searchsorted(starts, np.arange(nodes.shape[0]), side="right") - 1
    want = np.where(gap, 1.0, arrive[1:] - depart[:-1])  # leg durations the tracks ask for
    # legs a track asks to fly in no more than their fastest time are flown flat out; the
    # others start from their mean speed and speed up until the modelled time fits
    fastest = solve(lim, lim.vmax_m_s, hold > 0)[3]
    speed = np.where(want <= fastest * (1 + 1e-6), lim.vmax_m_s,
                     np.clip(lim.length_m / want, MIN_SPEED_M_S, lim.vmax_m_s))
    extra = np.zeros(nodes.shape[0])
    ends = starts + sizes - 1  # last node of each track
    last_leg = ends - 1
    moves = sizes > 1
    landing = ends[moves][lim.vertical[last_leg[moves]] & (lim.unit[last_leg[moves], 2] < 0)]
    vertical = lim.vertical & ~gap
    active = moves
    prev: tuple[np.ndarray, np.ndarray] | None = None
    for _ in range(iterations):
        if not active.any():
            break
        dur = _solve_some(lim, speed, (hold + extra) > 0, active, starts, sizes, fastest)
        # a vertical leg is flown at the vertical limit, a leg asked slower than the speed
        # floor at the floor: what they save is a hold at their end, except before the final
        # descent to the ground, which waits at its top
        stops = (hold + extra) > 0
        slack = np.where(vertical | (~gap & (speed <= MIN_SPEED_M_S)), want - dur, 0.0)
        slack = _slack_at_rest(lim, speed, stops, slack, want, dur, active, starts, sizes)
        slack = np.where(slack > HOLD_S, slack, 0.0)
        extra_new = np.concatenate([[0.0], slack])
        extra_new[landing - 1] += extra_new[landing]
        extra_new[landing] = 0.0
        new = np.clip(_next_speed(speed, dur, want, prev), MIN_SPEED_M_S, lim.vmax_m_s)
        prev = (speed, dur)
        # numpy.allclose's test, without its overhead; per track
        moved = ~(np.abs(new - speed) <= 1e-9 + 1e-5 * np.abs(speed)) & ~gap
        moved_x = ~(np.abs(extra_new - extra) <= 1e-6 + 1e-5 * np.abs(extra))
        busy = active[track_of_leg] & ~gap
        speed = np.where(busy, new, speed)
        extra = np.where(active[track_of_node], extra_new, extra)
        still = np.zeros(active.size, dtype=bool)
        still[track_of_leg[moved]] = True
        still[track_of_node[moved_x]] = True
        active &= still
    hold_all = hold + extra
    # the legs joining two tracks at 1 m/s, as fly_many lays them
    flights = fly_laid(lim, nodes, np.where(gap, 1.0, speed), hold_all, starts,
                       [float(x) for x in arrive[starts]])
    return [_retimed(tr, flight, nodes[s0:s0 + m], want[s0:s0 + m - 1], hold_all[s0:s0 + m],
                     lim.vertical[s0:s0 + m - 1], prof, limits)
            for tr, flight, s0, m in zip(tracks, flights, starts.tolist(), sizes.tolist(),
                                         strict=True)]


def retime_each(tracks: Sequence[Trajectory], profiles: Sequence[VehicleProfile]
                ) -> list[Retimed]:
    """:func:`retime` of each track with its own profile: one :func:`retime_many` batch per
    distinct profile."""
    groups: dict[VehicleProfile, list[int]] = {}
    for k, prof in enumerate(profiles):
        groups.setdefault(prof, []).append(k)
    out: list[Retimed | None] = [None] * len(tracks)
    for prof, ks in groups.items():
        for k, r in zip(ks, retime_many([tracks[k] for k in ks], prof), strict=True):
            out[k] = r
    return [r for r in out if r is not None]


def _solve_some(lim: LegLimits, speed: np.ndarray, stops: np.ndarray, active: np.ndarray,
                starts: np.ndarray, sizes: np.ndarray, fill: np.ndarray) -> np.ndarray:
    """Leg durations of the ``active`` tracks (laid end to end in ``lim``), the others'
    taken from ``fill``: the fit solves only what has not converged yet."""
    if active.all():
        return solve(lim, speed, stops)[3]
    k = np.flatnonzero(active)
    # each active track's legs and the gap after it (the gap's limits are the same
    # placeholders whatever it joins), the last one's gap left out
    cnt = sizes[k].copy()
    cnt[-1] -= 1
    legs = np.repeat(starts[k], cnt) + ranks(cnt)
    nodes = np.append(legs, legs[-1] + 1) if legs.size else starts[k]
    out = fill.copy()
    out[legs] = solve(lim.take(legs, nodes), speed[legs], stops[nodes])[3]
    return out


def _slack_at_rest(lim: LegLimits, speed: np.ndarray, stops: np.ndarray, slack: np.ndarray,
                   want: np.ndarray, dur: np.ndarray, active: np.ndarray, starts: np.ndarray,
                   sizes: np.ndarray) -> np.ndarray:
    """``slack`` (the track's ``want`` minus the leg's ``dur``, s) of the legs that pass their
    end node, measured as if they stopped there: the hold that takes it up makes them stop.

    Measured on the passing leg, the slack would make a hold, the hold a stop, the stop (which
    takes longer) no slack, and so on: the fit would not settle, and retiming the result again
    could choose the other way. Measured at rest it settles: a hold where the stopped leg still
    leaves time, otherwise the vehicle passes (and arrives up to what passing saves early).
    The PX4 and plain models end a vertical leg at rest anyway; ArduCopter overlaps it.
    """
    at_rest = stops if lim.stop_node is None else stops | lim.stop_node
    if lim.wpnav is None:
        at_rest = at_rest | np.concatenate([[False], lim.vertical])
    legs = np.flatnonzero((slack > HOLD_S) & ~at_rest[1:])
    if legs.size == 0:
        return slack
    stopped = stops.copy()
    stopped[legs + 1] = True
    out = slack.copy()
    out[legs] = (want - _solve_some(lim, speed, stopped, active, starts, sizes, dur))[legs]
    return out


def _retimed(track: Trajectory, flight: ModelFlight, nodes: np.ndarray, want: np.ndarray,
             hold_all: np.ndarray, vertical: np.ndarray, profile: VehicleProfile,
             limits: VehicleProfile) -> Retimed:
    """The :class:`Retimed` of one track from its modelled flight."""
    if nodes.shape[0] == 1:
        return Retimed(track, track, nodes, np.zeros(0), hold_all, flight, 0.0, 0, profile,
                       limits)
    # sparse waypoints at the modelled times; a held node appears at arrival and departure
    held = hold_all > 0
    k = np.repeat(np.arange(nodes.shape[0]), np.where(held, 2, 1))
    second = np.concatenate([[False], k[1:] == k[:-1]])
    wt_a = np.where(second, flight.depart_s[k], flight.arrive_s[k])
    keep = np.concatenate([[True], np.diff(wt_a) > 1e-9])
    waypoints = track.replace(t_s=wt_a[keep], enu_m=nodes[k][keep])
    flown = track.replace(t_s=flight.t_s, enu_m=flight.enu_m)
    stretch = float(flight.t_s[-1] - track.end_s)
    # a vertical leg's own slack (the hold it gave away) does not count as lateness
    slack = np.where(vertical, np.maximum(want - flight.leg_s, 0.0), 0.0)
    legs_retimed = int(np.sum(flight.leg_s + slack > want + RETIMED_S))
    return Retimed(waypoints, flown, nodes, flight.cruise_m_s, hold_all, flight, stretch,
                   legs_retimed, profile, limits)
