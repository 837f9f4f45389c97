"""Conformance of a flying vehicle to its planned 4D trajectory.

Flying a deconflicted plan only keeps its separation if every vehicle is where the plan says
*when* the plan says. For a vehicle at a live position at shared-clock time ``t``, this finds the
closest point of its planned path near the expected time (vectorised over segments), and reports

- ``timing_error_s``: how late the vehicle is along its path (positive = behind schedule: it is
  where the plan had it ``timing_error_s`` seconds ago);
- ``cross_track_m``: its distance from the planned path.

:class:`ConformanceBound` says when a vehicle counts as flying its plan (the monitor then
predicts it along its plan, see :mod:`gcs.fly.intent`), and :func:`fit_plan` applies it to a live
position and velocity, phase by phase: while the plan is on or over its take-off pad and once it
is over its landing spot only the horizontal offset counts (the flight takes off to takeoff
height before the plan's clock starts and lands at the autopilot's rate); in between the
vehicle is fitted to its plan where it really is along it, but at a plan time no further from
its own than the timing bound, and the horizontal and vertical offsets from there, and where the
live deviation velocity takes them within ``look_ahead_s``, must stay within the bound: what the
planner verified (any position within the margins of the plan at any time within the timing
tolerance), so a vehicle late by more than the bound where its plan is slow, but still within
the margins of where its plan was one bound ago, conforms.

The timing error becomes a speed command in mission mode in :mod:`gcs.fly.missionspeed`.

Pure numpy, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core.limits import Margins
from gcs.core.trajectory import Trajectory


@dataclass(frozen=True)
class Conformance:
    """Where a vehicle is relative to its plan at one instant.

    Attributes
    ----------
    t_s : float
        Shared-clock time of the observation, seconds.
    planned_t_s : float
        Plan time of the closest point of the planned path, seconds.
    timing_error_s : float
        ``t_s - planned_t_s``: > 0 behind schedule, < 0 ahead, seconds.
    cross_track_m : float
        Distance to the planned path, metres.
    along_track_error_m : float
        Distance along the path between the planned position now and the closest point, metres
        (signed like ``timing_error_s``).
    leg : int
        Index of the planned segment the vehicle is on (segment k joins points k and k+1).
    planned_speed_m_s : float
        The plan's ground speed on that leg, m/s.
    """

    t_s: float
    planned_t_s: float
    timing_error_s: float
    cross_track_m: float
    along_track_error_m: float
    leg: int
    planned_speed_m_s: float


def conformance(
    plan: Trajectory, pos_enu_m, t_s: float, *, window_s: float = 30.0
) -> Conformance:
    """Compare a live position with the planned trajectory.

    Parameters
    ----------
    plan : Trajectory
        The planned track, ENU in the same frame as ``pos_enu_m``, shared-clock times.
    pos_enu_m : array_like, shape (3,)
        Live position, ENU metres.
    t_s : float
        Shared-clock time of that position, seconds.
    window_s : float
        Only path points planned within ``t_s ± window_s`` seconds are candidates, so a path
        that passes the same place twice is matched to the right pass.

    Returns
    -------
    Conformance
    """
    t = np.asarray(plan.t_s)
    p = np.asarray(plan.enu_m)
    x = np.asarray(pos_enu_m, dtype=float).reshape(3)
    if len(t) == 1:
        d = float(np.linalg.norm(x - p[0]))
        return Conformance(t_s, float(t[0]), 0.0, d, 0.0, 0, 0.0)
    a, b = p[:-1], p[1:]
    t0, t1 = t[:-1], t[1:]
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.where(ll > 0, np.einsum("ij,ij->i", x - a, ab) / ll, 0.0)
    u = np.clip(u, 0.0, 1.0)
    # A hover (zero-length leg) matches any time in it: take the one closest to now.
    tau = np.where(ll > 0, t0 + u * (t1 - t0), np.clip(t_s, t0, t1))
    d = np.linalg.norm(a + ab * u[:, None] - x, axis=1)
    in_window = (t1 >= t_s - window_s) & (t0 <= t_s + window_s)
    if not in_window.any():
        in_window[:] = True
    # Ties (e.g. a hover point shared by two legs) go to the time nearest to now, and at a
    # corner to the leg that starts there (the one the vehicle is about to fly).
    later = 1e-6 * np.arange(len(d)) / len(d)
    cost = np.where(in_window, d + 1e-3 * np.abs(tau - t_s) - later, np.inf)
    k = int(np.argmin(cost))
    seg_len = np.sqrt(ll)
    speed = seg_len / (t1 - t0)
    err_t = float(t_s - tau[k])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])

    def s_at(tq):  # path length covered by the plan at time tq
        return float(np.interp(tq, t, cum))

    along = s_at(t_s) - s_at(tau[k])
    return Conformance(
        t_s=float(t_s),
        planned_t_s=float(tau[k]),
        timing_error_s=err_t,
        cross_track_m=float(d[k]),
        along_track_error_m=float(along),
        leg=k,
        planned_speed_m_s=float(speed[k]),
    )


@dataclass(frozen=True)
class ConformanceBound:
    """How far from its plan a vehicle may be and still count as flying it.

    Every field is a float, or an (N,) array with one value per vehicle of a fleet
    (:func:`fit_fleet`); :meth:`from_plan` derives them from what the plan allows.

    Parameters
    ----------
    cross_track_h_m, cross_track_v_m : float or (N,) array
        Largest horizontal / vertical offset from the plan's path, metres.
    timing_s : float or (N,) array
        Largest |timing error| along the path, seconds: the vehicle is judged against its
        plan at a plan time no further than this from its own (:func:`fit_fleet`).
    look_ahead_s : float
        The offset the live deviation velocity (live velocity minus the plan's) reaches this
        many seconds from now must be within the bound too, so a vehicle leaving its plan is
        not trusted to follow it any more from the moment it starts leaving.
    """

    cross_track_h_m: float | np.ndarray = 2.0
    cross_track_v_m: float | np.ndarray = 1.5
    timing_s: float | np.ndarray = 1.5
    look_ahead_s: float = 0.5

    def __post_init__(self) -> None:
        # 0 is a bound too: a plan made with no margins or no timing tolerance trusts no
        # vehicle off it by more than its reported accuracy, or off its time at all
        if not (np.all(np.asarray(self.cross_track_h_m) >= 0)
                and np.all(np.asarray(self.cross_track_v_m) >= 0)
                and np.all(np.asarray(self.timing_s) >= 0) and self.look_ahead_s >= 0):
            raise ValueError("conformance bounds must be >= 0")

    @classmethod
    def from_plan(cls, margins: Margins, timing_tolerance_s: float, *,
                  accuracy_h_m=np.nan, accuracy_v_m=np.nan,
                  look_ahead_s: float = 0.5) -> ConformanceBound:
        """The bound of a plan made with these margins and timing tolerance, for vehicles
        that report their position this accurately.

        The planner kept every pair the separation plus ``margins`` apart for any
        relative timing within ±``timing_tolerance_s``: a vehicle that is off its plan by no
        more than that, while the other flies its own, keeps the plan's separation. So that
        is the bound, on the *true* offset. What the vehicle reports carries its position
        error too, so the bound on the reported offset is widened by
        :data:`ACCURACY_SIGMAS` times its reported accuracy (1-sigma, metres; NaN = not
        given: no widening): a vehicle on its plan is not distrusted for its GPS wandering
        (with 0.5 m of simulated GPS error the fixed 2 m bound distrusted conforming
        vehicles and raised alerts), and one further off than that is not trusted. The timing
        bound is the plan's tolerance: an along-path position error is within the widened
        offset from the plan's position one tolerance ago (:func:`fit_fleet`).

        ``accuracy_h_m`` / ``accuracy_v_m`` may be (N,) arrays (one per vehicle).
        """
        acc_h = np.nan_to_num(np.asarray(accuracy_h_m, float), nan=0.0)
        acc_v = np.nan_to_num(np.asarray(accuracy_v_m, float), nan=0.0)
        h = margins.h_m + ACCURACY_SIGMAS * acc_h
        v = margins.v_m + ACCURACY_SIGMAS * acc_v
        return cls(cross_track_h_m=_scalar_or_array(h), cross_track_v_m=_scalar_or_array(v),
                   timing_s=float(timing_tolerance_s), look_ahead_s=look_ahead_s)


def _scalar_or_array(x: np.ndarray) -> float | np.ndarray:
    return float(x) if np.ndim(x) == 0 else x


#: How many reported 1-sigma position accuracies widen a plan's conformance bound
#: (:meth:`ConformanceBound.from_plan`): an error beyond 3 sigma is rare enough (about 1 % of
#: a wandering GPS error's time, horizontally) not to be taken for leaving the plan.
ACCURACY_SIGMAS = 3.0


@dataclass(frozen=True)
class PlanFit:
    """A live position and velocity against the plan, judged by a :class:`ConformanceBound`.

    Attributes
    ----------
    phase : str
        ``"takeoff"`` (plan time before the plan leaves its pad — on it or climbing or hovering
        over it — and the vehicle within the horizontal bound of it), ``"landing"`` (likewise
        over its landing spot, see :func:`pad_window_s`) or ``"cruise"``.
    along_t_s : float
        Plan time the vehicle is judged at, seconds: ``found_t_s`` held within the timing
        bound of its plan time (what the planner verified); the plan time itself over the pad.
    offset_enu_m : numpy.ndarray, shape (3,)
        Live position minus the plan's position at ``along_t_s``, metres (the offset the
        bound judges).
    timing_error_s : float
        Plan time minus ``found_t_s``, seconds (> 0 late; ``along_t_s`` holds within the
        bound of it).
    conforms : bool
    reason : str
        Why not, when it does not conform ("" when it does).
    found_t_s : float
        Plan time of where the vehicle really is along its plan, seconds (its plan time minus
        its timing error, not held within the bound; the plan time itself over the pad): what
        its plan has it do next (:mod:`gcs.fly.intent` predicts from here).
    found_offset_enu_m : numpy.ndarray, shape (3,)
        Live position minus the plan's position at ``found_t_s``, metres.
    """

    phase: str
    along_t_s: float
    offset_enu_m: np.ndarray
    timing_error_s: float
    conforms: bool
    reason: str
    found_t_s: float
    found_offset_enu_m: np.ndarray


def pad_window_s(plan: Trajectory, *, pad_radius_m: float = 0.5) -> tuple[float, float]:
    """Plan times at which the plan leaves its take-off pad and reaches its landing spot.

    Before the first time the plan is on its pad or straight above it (waiting, climbing,
    hovering over it), after the second it is above its landing spot; "above" means within
    ``pad_radius_m`` horizontally (metres). A plan that never leaves its pad: (inf, inf).
    """
    xy = plan.enu_m[:, :2]
    away = np.flatnonzero(np.hypot(*(xy - xy[0]).T) > pad_radius_m)
    if not away.size:
        return float("inf"), float("inf")
    off_end = np.flatnonzero(np.hypot(*(xy - xy[-1]).T) > pad_radius_m)
    # the last point still over the pad, and the first one over the landing spot
    return float(plan.t_s[away[0] - 1]), float(plan.t_s[off_end[-1] + 1])


class PlanBank:
    """Several plans stacked so that the whole fleet is queried in one numpy pass.

    Parameters
    ----------
    plans : sequence of Trajectory
        In one ENU frame, plan-clock times.
    """

    def __init__(self, plans):
        self.plans = list(plans)
        ts, ps = [], []
        for p in self.plans:
            t, x = np.asarray(p.t_s, float), np.asarray(p.enu_m, float)
            if len(t) == 1:  # a point plan holds its point
                t, x = np.array([t[0], t[0] + 1.0]), np.vstack([x, x])
            ts.append(t)
            ps.append(x)
        self.n = len(ts)
        counts = np.array([len(t) for t in ts])
        self._start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
        self._end = self._start + counts - 1  # last point of each plan
        self._t = np.concatenate(ts)
        self._p = np.concatenate(ps)
        self.t_first = self._t[self._start]
        self.t_last = self._t[self._end]
        # Rows of one flat, strictly increasing time axis: plan k's times shifted by k * span.
        self._span = float(np.max(np.abs(self._t))) * 2.0 + 10.0
        self._owner_pt = np.repeat(np.arange(self.n), counts)
        self._flat_t = self._t + self._owner_pt * self._span
        # Segments (point i to i + 1 within one plan).
        seg = np.ones(len(self._t), bool)
        seg[self._end] = False
        self._a = np.flatnonzero(seg)
        self._owner = self._owner_pt[self._a]
        self._seg_start = np.concatenate([[0], np.cumsum(counts - 1)[:-1]]).astype(int)
        self._local = self._a - self._start[self._owner]
        self._nseg = (counts - 1)[self._owner]

    def positions_at(self, t_s) -> np.ndarray:
        """Each plan's position at its own times: ``t_s`` shape (N,) or (N, K) -> (..., 3),
        holding the end points outside a plan."""
        t = np.asarray(t_s, float)
        shape = t.shape
        t2 = t.reshape(self.n, -1)
        q = np.clip(t2, self.t_first[:, None], self.t_last[:, None])
        off = (np.arange(self.n) * self._span)[:, None]
        idx = np.searchsorted(self._flat_t, q + off, side="right") - 1
        idx = np.clip(idx, self._start[:, None], (self._end - 1)[:, None])
        t0, t1 = self._t[idx], self._t[idx + 1]
        frac = (q - t0) / (t1 - t0)
        out = self._p[idx] + frac[..., None] * (self._p[idx + 1] - self._p[idx])
        return out.reshape(*shape, 3)

    def closest(self, pos_enu_m, t_s, *, window_s: float = 30.0):
        """Per plan, the closest point of its path to ``pos_enu_m[k]`` near plan time ``t_s[k]``
        (as :func:`conformance` finds it): ``(planned_t_s (N,), point (N, 3))``."""
        x = np.asarray(pos_enu_m, float).reshape(self.n, 3)[self._owner]
        t = np.asarray(t_s, float).reshape(self.n)[self._owner]
        a, b = self._p[self._a], self._p[self._a + 1]
        t0, t1 = self._t[self._a], self._t[self._a + 1]
        ab = b - a
        ll = np.einsum("ij,ij->i", ab, ab)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(ll > 0, np.einsum("ij,ij->i", x - a, ab) / ll, 0.0)
        u = np.clip(np.nan_to_num(u), 0.0, 1.0)
        tau = np.where(ll > 0, t0 + u * (t1 - t0), np.clip(t, t0, t1))
        pt = a + ab * u[:, None]
        d = np.linalg.norm(pt - x, axis=1)
        in_window = (t1 >= t - window_s) & (t0 <= t + window_s)
        any_in = np.logical_or.reduceat(in_window, self._seg_start)
        in_window |= ~any_in[self._owner]
        later = 1e-6 * self._local / self._nseg
        cost = np.where(in_window, d + 1e-3 * np.abs(tau - t) - later, np.inf)
        cost = np.where(np.isfinite(cost), cost, np.inf)
        best = np.lexsort((cost, self._owner))[self._seg_start]
        return tau[best], pt[best]


@dataclass(frozen=True)
class FleetFit:
    """:func:`fit_fleet`'s result, one row per vehicle (see :class:`PlanFit` for the fields)."""

    phase: np.ndarray
    along_t_s: np.ndarray
    offset_enu_m: np.ndarray
    timing_error_s: np.ndarray
    conforms: np.ndarray
    reason: list[str]
    found_t_s: np.ndarray
    found_offset_enu_m: np.ndarray

    def row(self, k: int) -> PlanFit:
        return PlanFit(str(self.phase[k]), float(self.along_t_s[k]), self.offset_enu_m[k],
                       float(self.timing_error_s[k]), bool(self.conforms[k]), self.reason[k],
                       float(self.found_t_s[k]), self.found_offset_enu_m[k])


def fit_fleet(bank: PlanBank, pos_enu_m, vel_enu_m_s, t_s,
              bound: ConformanceBound = ConformanceBound(), *,
              pad_s: np.ndarray | None = None) -> FleetFit:
    """:func:`fit_plan` for every vehicle of ``bank`` at once (positions and velocities (N, 3),
    plan times (N,); ``pad_s`` (N, 2): each plan's :func:`pad_window_s`)."""
    x = np.asarray(pos_enu_m, float).reshape(bank.n, 3)
    v = np.asarray(vel_enu_m_s, float).reshape(bank.n, 3)
    t = np.asarray(t_s, float).reshape(bank.n)
    pads = np.asarray(pad_s if pad_s is not None else
                      [pad_window_s(p) for p in bank.plans], float).reshape(bank.n, 2)
    known = np.isfinite(x).all(axis=1)
    # Over the pad: the flight is at takeoff height while the plan still climbs (or descends
    # at the autopilot's own rate); only where it is horizontally counts. A vehicle that has
    # left the pad's column or is leaving it (early) is fitted along its path like in cruise.
    d_pad = x - bank.positions_at(t)
    d_next = d_pad + np.where(np.isfinite(v), v, 0.0) * bound.look_ahead_s
    over_pad = ((t < pads[:, 0]) | (t > pads[:, 1])) & \
        (np.maximum(np.hypot(d_pad[:, 0], d_pad[:, 1]), np.hypot(d_next[:, 0], d_next[:, 1]))
         <= bound.cross_track_h_m)
    tau, _ = bank.closest(np.where(known[:, None], x, 0.0), t)
    found = np.where(over_pad, t, tau)
    timing = t - found
    dt = 0.2
    tol = np.broadcast_to(np.asarray(bound.timing_s, float), (bank.n,))
    # Fitted to the plan at a time within the timing bound of its plan time: the planner kept
    # every pair apart for any position within the margins of the plan at any such time. A
    # vehicle later than the bound where its plan is slow (leaving a hold, accelerating from
    # rest) may still be within the margins of its plan's position one bound ago: then it
    # conforms (pad fleet 10, PX4 mission: a vehicle released from its pad hold 0.3 s late was
    # 1.5 s "late" 0.7 s later, a few decimetres behind its plan).
    # Judged there, but predicted from where it really is (gcs.fly.intent): a conforming
    # vehicle 3 s behind a slow leg flies the fast one that follows 3 s late, not one bound.
    along = np.where(over_pad, t, np.clip(found, t - tol, t + tol))
    here, before, after, really = np.moveaxis(
        bank.positions_at(np.stack([along, along - dt, along + dt, found], axis=1)), 1, 0)
    off = x - here
    plan_vel = (after - before) / (2 * dt)
    v_ok = np.isfinite(v).all(axis=1)
    dev = off + np.where(v_ok[:, None], v - plan_vel, 0.0) * bound.look_ahead_s
    h_now, h_next = np.hypot(off[:, 0], off[:, 1]), np.hypot(dev[:, 0], dev[:, 1])
    v_now, v_next = np.abs(off[:, 2]), np.abs(dev[:, 2])
    cruise = ~over_pad
    b_h = np.broadcast_to(np.asarray(bound.cross_track_h_m, float), (bank.n,))
    b_v = np.broadcast_to(np.asarray(bound.cross_track_v_m, float), (bank.n,))
    bad_h = np.maximum(h_now, h_next) > bound.cross_track_h_m
    bad_v = cruise & (np.maximum(v_now, v_next) > bound.cross_track_v_m)
    # beyond the timing bound and off the plan where it stood one bound ago: late (early)
    bad_t = cruise & (np.abs(timing) > tol) & (bad_h | bad_v)
    conforms = known & ~bad_h & ~bad_v
    look = f"{bound.look_ahead_s:g} s"
    reason = [""] * bank.n
    for k in np.flatnonzero(~conforms).tolist():
        if not known[k]:
            reason[k] = "no position"
        elif bad_t[k]:
            reason[k] = f"{abs(timing[k]):.1f} s {'late' if timing[k] > 0 else 'early'}"
        elif bad_h[k]:
            reason[k] = (f"{h_now[k]:.1f} m off its plan horizontally"
                         if h_now[k] > b_h[k] else
                         f"leaving its plan horizontally ({h_next[k]:.1f} m in {look})")
        else:
            reason[k] = (f"{v_now[k]:.1f} m off its plan vertically"
                         if v_now[k] > b_v[k] else
                         f"leaving its plan vertically ({v_next[k]:.1f} m in {look})")
    phase = np.where(over_pad & (t < pads[:, 0]), "takeoff",
                     np.where(over_pad, "landing", "cruise"))
    return FleetFit(phase, along, off, timing, conforms, reason, found, x - really)


def fit_plan(plan: Trajectory, pos_enu_m, vel_enu_m_s, t_s: float,
             bound: ConformanceBound = ConformanceBound(), *,
             pad_s: tuple[float, float] | None = None) -> PlanFit:
    """Judge a live position and velocity against the plan at plan time ``t_s``.

    Parameters
    ----------
    plan : Trajectory
        ENU in the frame of ``pos_enu_m``, plan-clock times.
    pos_enu_m, vel_enu_m_s : array_like, shape (3,)
        Live position (m) and velocity (m/s, NaN = unknown: no look-ahead check).
    t_s : float
        Where on its plan's clock the vehicle should be now, seconds.
    bound : ConformanceBound
    pad_s : (float, float), optional
        :func:`pad_window_s` of the plan (computed when not given).
    """
    return fit_fleet(PlanBank([plan]), np.reshape(pos_enu_m, (1, 3)),
                     np.reshape(vel_enu_m_s, (1, 3)), [t_s], bound,
                     pad_s=None if pad_s is None else np.array([pad_s])).row(0)
