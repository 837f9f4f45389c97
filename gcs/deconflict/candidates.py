"""Candidate manoeuvres of the prioritised planner, their costs and cheap lower bounds.

For a vehicle in conflict with the ones planned before it, the planner tries manoeuvres on its
revised waypoints; each is retimed with the vehicle's profile (``retime.py``) so that what is
checked is what it really flies:

- ``paper``: the paper's pairwise CPA avoidance (:func:`gcs.deconflict.paper.plan` on the
  pair), for a two-vehicle encounter;
- ``layer``: the airborne part moved up or down by whole altitude layers;
- ``lateral``: the conflict window displaced sideways by ``H + margin_h`` plus a buffer;
- ``hover``: a hold at the last airborne waypoint before the conflict;
- ``speed``: the flight slowed down by a factor after departure;
- ``delay`` (and ``layer+delay``): a later departure; :func:`delayed` builds it.

A candidate's cost is the time it adds at the end of the flight plus the distance it adds at
cruise speed (:class:`Cost`). Families of candidates come in increasing cost, and each carries a
lower bound of its cost known before it is built (a hold of ``h`` seconds adds at least ``h``),
so the search builds and retimes only those that could still beat the best found.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np

from gcs.core.limits import TAKEOFF_ALT_M
from gcs.core.profile import VehicleProfile
from gcs.core.trajectory import Trajectory
from gcs.deconflict.detours import detour
from gcs.deconflict.paper import plan
from gcs.deconflict.retime import Retimed, retime, retime_many

#: Clearance an avoidance aims for beyond the (margin-grown) cylinder, metres.
BUFFER_M = 0.5
#: Altitude layers tried (multiples of the layer height), holds (s) and slow-down factors.
LAYERS = (1, 2, 3)
HOLDS_S = (2.0, 4.0, 8.0)
SLOWER = (1.25, 1.6)
#: Allowance (s) for retiming ending a hair before the time its waypoints ask.
BOUND_SLACK_S = 0.05


def path_length_m(tr: Trajectory) -> float:
    """Length of the polyline of ``tr``, metres."""
    return float(np.linalg.norm(np.diff(tr.enu_m, axis=0), axis=1).sum()) if len(tr) > 1 else 0.0


@dataclass(frozen=True)
class Cost:
    """What a flight costs against the vehicle's own retimed flight: ``end_s``, ``length_m``
    of that flight and the cruise speed ``speed_m_s`` that turns distance into time."""

    end_s: float
    length_m: float
    speed_m_s: float

    def of(self, r: Retimed, delay_s: float = 0.0) -> tuple[float, float, float]:
        """``(cost, added time s, added distance m)`` of ``r`` departing ``delay_s`` later."""
        added_t = r.flown.end_s + delay_s - self.end_s
        added_d = max(path_length_m(r.flown) - self.length_m, 0.0)
        return added_t + added_d / self.speed_m_s, added_t, added_d


@dataclass(frozen=True)
class Candidate:
    """One manoeuvre: its :class:`Choice` fields, a lower bound of its cost, and how
    :func:`build_all` makes it: ``layer`` (the height of a :class:`Layers` entry),
    ``waypoints`` (retimed in the batch), or else ``build`` (the paper's avoidance)."""

    info: dict
    build: Callable[[], Retimed | None] | None = None
    bound: float = -math.inf
    waypoints: Callable[[], Trajectory | None] | None = None
    layer: float | None = None


class Layers:
    """The vehicle's flight moved by altitude layers, built once per height and kept."""

    def __init__(self, wp: Trajectory, prof: VehicleProfile):
        self.wp, self.prof = wp, prof
        self._made: dict[float, Retimed | None] = {}

    def shifted(self, dz_m: float) -> Trajectory | None:
        """The waypoints moved by ``dz_m`` (None where that goes below takeoff height)."""
        return shift_airborne(self.wp, dz_m, float(self.wp.enu_m[0, 2]) + TAKEOFF_ALT_M)

    def __contains__(self, dz_m: float) -> bool:
        return dz_m in self._made

    def put(self, dz_m: float, r: Retimed | None) -> None:
        self._made[dz_m] = r

    def __call__(self, dz_m: float) -> Retimed | None:
        if dz_m not in self._made:
            s = self.shifted(dz_m)
            self._made[dz_m] = None if s is None else retime(s, self.prof)
        return self._made[dz_m]


def build_all(cands: Sequence[Candidate], prof: VehicleProfile, layers: Layers
              ) -> list[Retimed | None]:
    """What ``build`` gives for each of ``cands``, the retiming done in one batch
    (:func:`~gcs.deconflict.retime.retime_many`): every layer height not built yet and every
    candidate with ``waypoints``; the others (the paper's avoidance) are built one by one."""
    dzs = [c.layer for c in cands if c.layer is not None and c.layer not in layers]
    dzs = list(dict.fromkeys(dzs))
    wps: list[Trajectory | None] = [layers.shifted(dz) for dz in dzs]
    own = [c.waypoints() if c.layer is None and c.waypoints is not None else None
           for c in cands]
    todo = [w for w in wps + own if w is not None]
    done = iter(retime_many(todo, prof) if todo else [])
    for dz, w in zip(dzs, wps, strict=True):
        layers.put(dz, None if w is None else next(done))
    out: list[Retimed | None] = []
    for c, w in zip(cands, own, strict=True):
        if c.layer is not None:
            out.append(layers(c.layer))
        elif c.waypoints is not None:
            out.append(None if w is None else next(done))
        else:
            assert c.build is not None, c.info
            out.append(c.build())
    return out


def families(base: Retimed, prof: VehicleProfile, layer_m: float,
             h_m: float, tol_s: float, window: tuple[float, float, float] | None,
             paper: Callable[[], Retimed | None] | None) -> list[list[Candidate]]:
    """The candidate families for one vehicle, each in increasing cost.

    ``window``: its first conflict window (start, end, closest approach, own clock), which
    places the lateral offset and the hover; ``paper``: builds the paper's avoidance, when the
    conflict is a two-vehicle encounter.
    """
    wp = base.waypoints
    fams: list[list[Candidate]] = []
    if paper is not None:
        fams.append([Candidate({"kind": "paper"}, paper)])
    for sgn in (1, -1):
        fams.append([Candidate({"kind": "layer", "dz_m": sgn * k * layer_m},
                               layer=sgn * k * layer_m)
                     for k in LAYERS])
    if window is not None:
        w = (window[0] - tol_s, window[1] + tol_s, window[2])
        for sgn in (1, -1):
            off = sgn * (h_m + BUFFER_M + prof.speed_h_m_s * tol_s)
            ramp = max(abs(off) / (0.5 * prof.speed_h_m_s), 2.0)
            fams.append([Candidate({"kind": "lateral", "lateral_m": off},
                                   waypoints=partial(lateral, wp, base.flown, w, off, ramp))])
        # a hold of h seconds makes the flight end at least h later
        fams.append([Candidate({"kind": "hover", "hover_s": hold}, bound=hold,
                               waypoints=partial(hover_before, wp, w[0], hold))
                     for hold in HOLDS_S])
    # flown slower, the flight ends at least as late as its slowed waypoints ask (retiming
    # only ever stretches time), less a rounding allowance
    fams.append([Candidate({"kind": "speed", "speed_factor": f},
                           bound=slower(wp, f).end_s - base.flown.end_s - BOUND_SLACK_S,
                           waypoints=partial(slower, wp, f))
                 for f in SLOWER])
    return fams


def delayed(r: Retimed, delay_s: float) -> Retimed:
    """The same flight departing ``delay_s`` later (it waits on its first point)."""
    if delay_s <= 0:
        return r
    wp = r.waypoints
    t = np.concatenate([[wp.t_s[0]], wp.t_s + delay_s])
    p = np.concatenate([wp.enu_m[:1], wp.enu_m])
    ft = np.concatenate([[r.flown.t_s[0]], r.flown.t_s + delay_s])
    fp = np.concatenate([r.flown.enu_m[:1], r.flown.enu_m])
    hold = r.hold_s.copy()
    hold[0] += delay_s
    f = r.flight
    arrive = np.concatenate([f.arrive_s[:1], f.arrive_s[1:] + delay_s])
    flight = dataclasses.replace(f, arrive_s=arrive, depart_s=f.depart_s + delay_s, t_s=ft,
                                 enu_m=fp)
    return dataclasses.replace(
        r, waypoints=wp.replace(t_s=t, enu_m=p), flown=r.flown.replace(t_s=ft, enu_m=fp),
        hold_s=hold, flight=flight, stretch_s=r.stretch_s + delay_s)


def paper_avoidance(other: Trajectory, wp: Trajectory, prof: VehicleProfile, h_m: float,
                    v_m: float) -> Retimed | None:
    """The paper's pairwise CPA avoidance of ``wp`` against the fixed flight ``other``."""
    if other.name == wp.name:
        other = other.replace(name=other.name + "~")
    res = plan([other, wp], separation_h_m=h_m, separation_v_m=v_m, priority=[0],
               max_speed_h_m_s=prof.speed_h_m_s, max_speed_v_m_s=min(prof.climb_m_s,
                                                                     prof.descent_m_s),
               near_m=0.0, max_sweeps=3)
    if not res.manoeuvres:
        return None
    return retime(res.tracks[1], prof)


def _ground_runs(p: np.ndarray) -> tuple[int, int]:
    """Index of the first point off the start and of the last point off the end (points
    within ``numpy.allclose`` of an end count as on it)."""
    off_start = np.flatnonzero((np.abs(p - p[0]) > 1e-8 + 1e-5 * np.abs(p[0])).any(axis=1))
    off_end = np.flatnonzero((np.abs(p - p[-1]) > 1e-8 + 1e-5 * np.abs(p[-1])).any(axis=1))
    a = int(off_start[0]) if off_start.size else len(p)
    b = int(off_end[-1]) if off_end.size else -1
    return a, b


def shift_airborne(wp: Trajectory, dz: float, min_alt_m: float) -> Trajectory | None:
    """Waypoints with every point but the ground runs at both ends moved by ``dz`` metres."""
    p = wp.enu_m.copy()
    a, b = _ground_runs(p)
    if a > b:
        return None
    seg = p[a:b + 1, 2] + dz
    if dz < 0 and (seg < np.minimum(p[a:b + 1, 2], min_alt_m) - 1e-9).any():
        return None
    p[a:b + 1, 2] = seg
    return wp.replace(enu_m=p)


def slower(wp: Trajectory, factor: float) -> Trajectory:
    """Waypoints flown ``factor`` times slower after the departure (the pad wait stays)."""
    t = wp.t_s.copy()
    k = max(_ground_runs(wp.enu_m)[0] - 1, 0)
    t[k:] = t[k] + (t[k:] - t[k]) * factor
    return wp.replace(t_s=t)


def lateral(wp: Trajectory, flown: Trajectory, window: tuple[float, float, float],
            offset_m: float, ramp_s: float) -> Trajectory | None:
    """Waypoints displaced sideways by ``offset_m`` over the conflict window (with ramps)."""
    t_in, t_out, t_c = window
    v = flown.position_at([t_c + 0.5])[0] - flown.position_at([t_c - 0.5])[0]
    nh = math.hypot(v[0], v[1])
    if nh < 1e-3:
        return None
    side = np.array([v[1], -v[0], 0.0]) / nh * offset_m
    got = detour(wp, side, t_in, t_out, t_c, ramp_s)
    return None if got is None else got[0]


def hover_before(wp: Trajectory, t_s: float, hold_s: float) -> Trajectory | None:
    """A hold of ``hold_s`` at the last airborne waypoint before ``t_s``."""
    t = wp.t_s
    z0 = wp.enu_m[0, 2]
    before = np.flatnonzero((t < t_s) & (wp.enu_m[:, 2] > z0 + 1.0))
    if before.size == 0:
        return None
    k = int(before[-1])
    new_t = np.concatenate([t[: k + 1], [t[k] + hold_s], t[k + 1:] + hold_s])
    new_p = np.concatenate([wp.enu_m[: k + 1], wp.enu_m[k: k + 1], wp.enu_m[k + 1:]])
    return wp.replace(t_s=new_t, enu_m=new_p)
