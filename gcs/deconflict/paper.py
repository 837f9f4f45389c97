"""The paper's planner: avoidance path planning (its stage 3), verified by the exact check.

The paper's nine steps, as read in ``ALGORITHM.md``, and where each lives here:

1. pick the next pair (n1, n2); n1 gives way: :func:`_pairs_in_order` (with priorities);
2. merge the avoidance states A_n into R_n: :func:`~gcs.deconflict.detours.detour` /
   :func:`~gcs.deconflict.detours.hover` return the merged track at once;
3. state differences D_n (Eq. 11), per-segment displacement and duration, hence velocity:
   :func:`_segment_states`;
4. active segments j1, j2 at computation time t'_m (the paper's ``h``): :func:`_segment_states`;
5. R_{n,j} joins A_n: the existing breakpoints are kept as they are;
6. geometric prediction g, giving t'' and the miss vector: :func:`predict` (``geometry.cpa``);
7. avoidance direction U along the miss vector, and the point P: :func:`_candidates`;
8. P joins A_n1 with time t'_m + t'' (Eq. 14): the CPA point of
   :func:`~gcs.deconflict.detours.detour`;
9. the next t'_m; after the last one the next pair; sweep again until nothing is added:
   :meth:`_Planner.paper_pass`, :func:`plan`.

Where this goes further than the paper (see ``docs/planning.md``):

- the predicted conflict is cleared over its whole window, not only at the CPA instant: the
  avoidance point P sits on a plateau from window entry to exit, reached and left on ramps that
  respect the vehicle's maximum horizontal and vertical speed;
- the displacement leaves the cylinder the cheaper way (vertical by ``V``, or horizontal by
  ``H``), and when the miss vector vanishes (head-on, a hovering vehicle in the way) the choice is
  deterministic: climb first (as the paper's experiment resolves along Z), then sideways to the
  right of the relative motion;
- priorities: the lower-ranked vehicle of a pair gives way (default: the later one in input
  order); a detour that would need more speed than the vehicle has, would move its ground points,
  or would create a conflict with a third vehicle is rejected, and the give-way vehicle is
  delayed instead (it hovers, or waits on the ground, before the conflict); only when that fails
  too does the other vehicle give way;
- a sweep with no prediction left falls back to the exact windows from :func:`detect` (conflicts
  the segment-wise prediction cannot see, e.g. a CPA beyond the current segments);
- an iteration cap, and the exact check on the result: ``PlanResult.conflict_free`` is that
  check's verdict, and ``PlanResult.after`` lists whatever remains.

Pure numpy, no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gcs.core.limits import DEFAULT_SEPARATION
from gcs.core.trajectory import Trajectory
from gcs.deconflict.detect import Detection, detect
from gcs.deconflict.detours import TIME_GRID_S, detour, hover, on_grid_s
from gcs.deconflict.geometry import cpa, cylinder_window
from gcs.deconflict.result import AvoidanceState, Manoeuvre, PlanResult, vehicle_ranks
from gcs.errors import InputError, PlanError

#: A miss-vector component shorter than this (m) has no direction: the deterministic rule applies.
NO_DIRECTION_M = 0.05


# ---- steps 1, 3, 4, 6: pairs, state differences, active segments, prediction ------------------


def _pairs_in_order(pairs: Sequence[tuple[int, int]], rank: Sequence[int]) -> list[tuple[int, int]]:
    """Step 1: ``(give_way, keeper)`` per pair, the pairs of the highest-ranked keepers first."""
    out = []
    for i, j in pairs:
        g, k = (i, j) if rank[i] > rank[j] else (j, i)
        out.append((g, k))
    return sorted(out, key=lambda gk: (rank[gk[1]], rank[gk[0]]))


def _segment_states(track: Trajectory, t_s: np.ndarray):
    """Steps 3-4: position, active-segment velocity (Eq. 11) and time left in it, at ``t_s``.

    Before its start a vehicle holds its first point (velocity 0, "segment" until the start);
    after its end it holds the last one for ever.

    Returns
    -------
    p_m (M, 3), v_m_s (M, 3), left_s (M,)
    """
    t = np.asarray(t_s, dtype=float)
    ts, ps = track.t_s, track.enu_m
    j = np.searchsorted(ts, t, side="right") - 1  # the paper's h(): last state at or before t
    before = j < 0
    after = j >= len(ts) - 1
    jj = np.clip(j, 0, max(len(ts) - 2, 0))
    if len(ts) > 1:
        vel = track.segment_velocity_m_s()[jj]
        p = ps[jj] + vel * (t - ts[jj])[:, None]
        left = ts[np.minimum(jj + 1, len(ts) - 1)] - t
    else:
        vel = np.zeros((t.size, 3))
        p = np.repeat(ps[:1], t.size, axis=0)
        left = np.full(t.size, np.inf)
    vel = np.where((before | after)[:, None], 0.0, vel)
    p = np.where(before[:, None], ps[0], np.where(after[:, None], ps[-1], p))
    left = np.where(before, ts[0] - t, np.where(after, np.inf, left))
    return p, vel, left


def predict(r_m, c_m_s, left_s, separation_h_m: float, separation_v_m: float):
    """Step 6, the paper's function g, vectorised over computation times.

    Parameters
    ----------
    r_m : array (M, 3)
        Relative position of the keeper seen from the give-way vehicle at t'_m, metres.
    c_m_s : array (M, 3)
        Relative velocity on the active segments, m/s.
    left_s : array (M,)
        Time both stay on those segments, seconds.
    separation_h_m, separation_v_m : float
        Protected cylinder, metres.

    Returns
    -------
    t2_s : array (M,)
        Time to closest approach t'' (s).
    miss_m : array (M, 3)
        Miss-distance vector r + c t'' (m).
    hit : array of bool (M,)
        Collision predicted: ``0 < t'' <= left`` and the CPA is inside the cylinder.
    """
    t2, miss = cpa(r_m, c_m_s)
    inside = (np.hypot(miss[:, 0], miss[:, 1]) < separation_h_m) & (
        np.abs(miss[:, 2]) < separation_v_m
    )
    return t2, miss, (t2 > 0) & (t2 <= left_s) & inside


# ---- steps 7, 8, 2: direction, avoidance point, merged track -----------------------------------


def _candidates(miss_m: np.ndarray, c_m_s: np.ndarray, h_m: float, v_m: float, buffer_m: float):
    """Step 7: avoidance displacements for the give-way vehicle, cheapest first.

    ``miss_m`` points from the give-way vehicle to the keeper at CPA; the give-way vehicle moves
    the other way (along -U). Vanishing components get the deterministic choice: climb, and
    sideways to the right of the relative motion (east if there is none).
    """
    rz = float(miss_m[2])
    rh = np.asarray(miss_m[:2], dtype=float)
    nh = float(np.hypot(*rh))
    cands = []
    if abs(rz) > NO_DIRECTION_M:
        away = -math.copysign(1.0, rz)
        cands.append(np.array([0, 0, away * (v_m + buffer_m - abs(rz))]))
        cands.append(np.array([0, 0, -away * (v_m + buffer_m + abs(rz))]))
    else:
        cands.append(np.array([0, 0, v_m + buffer_m]))
        cands.append(np.array([0, 0, -(v_m + buffer_m)]))
    if nh > NO_DIRECTION_M:
        u = -rh / nh
        cands.append(np.append(u * (h_m + buffer_m - nh), 0.0))
        cands.append(np.append(-u * (h_m + buffer_m + nh), 0.0))
    else:
        ch = np.asarray(c_m_s[:2], dtype=float)
        nc = float(np.hypot(*ch))
        u = np.array([ch[1], -ch[0]]) / nc if nc > 1e-9 else np.array([1.0, 0.0])
        cands.append(np.append(u * (h_m + buffer_m), 0.0))
        cands.append(np.append(-u * (h_m + buffer_m), 0.0))
    # cheapest first; the away-directions win ties (stable sort)
    cands.sort(key=lambda d: float(np.linalg.norm(d)))
    return cands


# ---- the planner state ------------------------------------------------------------------------


class _Planner:
    def __init__(self, tracks, rank, h_m, v_m, step_s, vmax_h, vmax_v, buffer_m, max_delay_s,
                 min_agl_m):
        self.tracks = list(tracks)
        self.original = tuple(tracks)
        self.rank = rank
        self.h, self.v = h_m, v_m
        self.step = step_s
        self.vmax_h, self.vmax_v = vmax_h, vmax_v
        self.buffer = buffer_m
        self.max_delay = max_delay_s
        self.floor = [float(tr.enu_m[:, 2].min()) for tr in tracks]
        self.home_z = [float(tr.enu_m[0, 2]) for tr in tracks]
        self.min_agl = min_agl_m
        self.speed_cap = [self._speeds(tr) for tr in tracks]
        self.manoeuvres: list[Manoeuvre] = []

    @staticmethod
    def _speeds(tr: Trajectory) -> tuple[float, float]:
        if len(tr) < 2:
            return 0.0, 0.0
        v = tr.segment_velocity_m_s()
        return float(np.hypot(v[:, 0], v[:, 1]).max()), float(np.abs(v[:, 2]).max())

    def _durations(self, g: int, track: Trajectory) -> dict[int, float]:
        """Conflict time (s) of ``track`` (as vehicle g) with every other vehicle."""
        others = [*self.tracks[:g], track, *self.tracks[g + 1:]]
        n = len(others)
        pairs = np.array([(min(g, o), max(g, o)) for o in range(n) if o != g])
        det = detect(others, separation_h_m=self.h, separation_v_m=self.v, near_m=0.0,
                     pairs=pairs)
        out = {}
        for p in det.conflicts:
            out[p.j if p.i == g else p.i] = p.conflict_duration_s
        return out

    def _feasible(self, g: int, track: Trajectory) -> bool:
        if float(track.enu_m[:, 2].min()) < self.floor[g] - 1e-6:
            return False
        # a detour never takes a vehicle lower than min_agl_m above its pad (unless its own
        # track is lower there already)
        was = self.tracks[g].position_at(track.t_s)[:, 2]
        low = np.minimum(was, self.home_z[g] + self.min_agl) - 1e-6
        moved = np.abs(track.enu_m[:, 2] - was) > 1e-6
        if (moved & (track.enu_m[:, 2] < low)).any():
            return False
        sh, sv = self._speeds(track)
        cap_h = max(self.vmax_h[g], self.speed_cap[g][0]) + 1e-6
        cap_v = max(self.vmax_v[g], self.speed_cap[g][1]) + 1e-6
        return sh <= cap_h and sv <= cap_v

    def _better(self, g: int, k: int, old: dict[int, float], new: dict[int, float]) -> bool:
        """No new or longer conflict with a third vehicle, and less conflict with ``k``."""
        for o, dur in new.items():
            if o != k and dur > old.get(o, 0.0) + 1e-6:
                return False
        return new.get(k, 0.0) < old.get(k, 0.0) - 1e-3

    def resolve(self, g: int, k: int, t_m: float, t_in: float, t_out: float, t_cpa: float,
                miss: np.ndarray, c: np.ndarray, source: str, swapped: bool = False) -> bool:
        """Try a detour, then a delay, for ``g`` against ``k``; apply the first acceptable one."""
        track = self.tracks[g]
        old = self._durations(g, track)
        if old.get(k, 0.0) <= 0.0:
            return False
        for d in _candidates(miss, c, self.h, self.v, self.buffer):
            dh, dz = float(np.hypot(d[0], d[1])), abs(float(d[2]))
            ramp0 = max(dh / self.vmax_h[g], dz / self.vmax_v[g], 2 * TIME_GRID_S)
            for ramp in ramp0 * np.array([1.0, 1.5, 2.5, 4.0, 8.0]):
                got = detour(track, d, t_in, t_out, t_cpa, ramp)
                if got is None or not self._feasible(g, got[0]):
                    continue
                if self._better(g, k, old, self._durations(g, got[0])):
                    self.tracks[g] = got[0]
                    self.manoeuvres.append(Manoeuvre(
                        g, k, "detour", source, t_m, t_cpa, float(np.linalg.norm(miss)),
                        (t_in, t_out), tuple(float(x) for x in d), 0.0, swapped,  # type: ignore[arg-type]
                        tuple(got[1])))
                    return True
        # time-shift fallback: hover (or wait on the ground) just before the conflict
        t_hold = min(t_m, t_in - self.step)
        steps = int(self.max_delay / self.step)
        for n in range(1, steps + 1):
            delay = n * self.step
            cand = hover(track, t_hold, delay)
            if cand is track:
                break
            if self._better(g, k, old, self._durations(g, cand)):
                self.tracks[g] = cand
                t_h = max(on_grid_s(t_hold), track.start_s)
                self.manoeuvres.append(Manoeuvre(
                    g, k, "delay", source, t_m, t_cpa, float(np.linalg.norm(miss)),
                    (t_h, t_h + delay), (0.0, 0.0, 0.0), delay, swapped))
                return True
        return False

    def _whole_window(self, g: int, k: int, t_in: float, t_out: float) -> tuple[float, float]:
        """The predicted window grown to the exact one it belongs to.

        The prediction only sees the current segments, so its window ends where either segment
        ends; the conflict may go on. Clearing the whole window at once saves sweeps.
        """
        pair = np.array([(min(g, k), max(g, k))])
        det = detect(self.tracks, separation_h_m=self.h, separation_v_m=self.v, near_m=0.0,
                     pairs=pair)
        for p in det.conflicts:
            for w in p.windows:
                if w.start_s <= t_out + 1e-9 and w.end_s >= t_in - 1e-9:
                    t_in, t_out = min(t_in, w.start_s), max(t_out, w.end_s)
        return t_in, t_out

    # ---- step 9: the paper's pass over one pair ----------------------------------------------

    def paper_pass(self, g: int, k: int) -> int:
        """Steps 3-8 for one pair over all computation times t'_m; returns points added."""
        added = 0
        t0 = min(self.tracks[g].start_s, self.tracks[k].start_s)
        m_start = 0
        for _ in range(64):  # bound on re-predictions after changes to this pair
            t1 = max(self.tracks[g].end_s, self.tracks[k].end_s)
            t_m = t0 + self.step * np.arange(m_start, math.floor((t1 - t0) / self.step) + 1)
            if t_m.size == 0:
                break
            pg, vg, lg = _segment_states(self.tracks[g], t_m)
            pk, vk, lk = _segment_states(self.tracks[k], t_m)
            r, c, left = pk - pg, vk - vg, np.minimum(lg, lk)
            t2, miss, hit = predict(r, c, left, self.h, self.v)
            hits = np.flatnonzero(hit)
            if hits.size == 0:
                break
            m = int(hits[0])
            t_in, t_out = cylinder_window(r[m], c[m], self.h, self.v, 0.0, left[m])
            t_in, t_out = self._whole_window(g, k, float(t_m[m] + t_in), float(t_m[m] + t_out))
            t_cpa = float(t_m[m] + t2[m])
            if self.resolve(g, k, float(t_m[m]), t_in, t_out, t_cpa, miss[m], c[m],
                            "prediction"):
                added += 1
                m_start += m  # predict again from the same t'_m on the merged track (step 2)
            else:
                # nothing acceptable: move on past this predicted window
                m_start += max(m + 1, math.ceil((t_out - t0) / self.step) - m_start)
        return added

    def exact_pass(self, det: Detection) -> int:
        """Fallback on the exact windows for conflicts the segment-wise prediction missed."""
        added = 0
        for p in det.conflicts:
            g, k = (p.i, p.j) if self.rank[p.i] > self.rank[p.j] else (p.j, p.i)
            for w in p.windows:
                if self._try_window(g, k, w, swapped=False) or self._try_window(
                    k, g, w, swapped=True
                ):
                    added += 1
                    break  # the windows of this pair changed; the next sweep sees them anew
        return added

    def _try_window(self, g: int, k: int, w, *, swapped: bool) -> bool:
        tc = w.t_min_s
        pg, vg, _ = _segment_states(self.tracks[g], np.array([tc]))
        pk, vk, _ = _segment_states(self.tracks[k], np.array([tc]))
        return self.resolve(g, k, w.start_s - self.step, w.start_s, w.end_s, tc,
                            (pk - pg)[0], (vk - vg)[0], "exact", swapped)


def _inserted(original: Sequence[Trajectory], planned: Sequence[Trajectory],
              manoeuvres: Sequence[Manoeuvre]) -> list[AvoidanceState]:
    """Points of the planned tracks that the input did not have (time-shifted ones excluded)."""
    out = []
    for n, (a, b) in enumerate(zip(original, planned, strict=True)):
        if a is b or (len(a) == len(b) and np.array_equal(a.t_s, b.t_s)):
            continue
        made: dict[float, tuple[int, str]] = {}
        for m in manoeuvres:
            if m.vehicle == n:
                for t, role in m.points:
                    made[round(t, 6)] = (m.against, role)
                if m.kind == "delay":
                    made[round(m.window_s[1], 6)] = (m.against, "hover")
        new = ~np.isin(np.round(b.t_s, 6), np.round(a.t_s, 6))
        for t, p in zip(b.t_s[new], b.enu_m[new], strict=True):
            against, role = made.get(round(float(t), 6), (-1, "shifted"))
            out.append(AvoidanceState(n, against, float(t), tuple(float(x) for x in p), role))  # type: ignore[arg-type]
    return out


def _one_or_list(v: np.ndarray):
    return float(v[0]) if v.size and (v == v[0]).all() else [float(x) for x in v]


def plan(
    tracks: Sequence[Trajectory],
    *,
    separation_h_m: float = DEFAULT_SEPARATION.h_m,
    separation_v_m: float = DEFAULT_SEPARATION.v_m,
    step_s: float = 1.0,
    priority: Sequence[str | int] | None = None,
    max_speed_h_m_s: float | Sequence[float] = 10.0,
    max_speed_v_m_s: float | Sequence[float] = 3.0,
    buffer_m: float = 0.5,
    max_sweeps: int = 8,
    max_delay_s: float = 60.0,
    near_m: float | None = None,
    min_agl_m: float = 2.0,
) -> PlanResult:
    """Plan avoidance for ``tracks`` (the paper's stage 3) and verify the result exactly.

    Parameters
    ----------
    tracks : sequence of Trajectory
        Revised tracks on one clock (seconds) and in one ENU frame.
    separation_h_m, separation_v_m : float
        Protected cylinder: horizontal radius and half-height, metres.
    step_s : float
        Spacing of the computation times t'_m, seconds (the paper: 1 s).
    priority : sequence of str or int, optional
        Vehicle names (or indices), highest priority first: a vehicle keeps its path against the
        ones listed after it. Unlisted vehicles follow in input order. Default: input order
        (the lower index keeps its path).
    max_speed_h_m_s, max_speed_v_m_s : float or sequence of float
        What the vehicles can fly, m/s (one value for all, or one per vehicle); inserted points
        never need more (or more than the vehicle's own track already flies).
    buffer_m : float
        Extra clearance beyond the cylinder an avoidance aims for, metres.
    max_sweeps : int
        Iteration cap on sweeps over the conflicting pairs.
    max_delay_s : float
        Longest delay the time-shift fallback gives a vehicle at once, seconds.
    min_agl_m : float
        A detour never takes a vehicle lower than this above its first point (its pad), metres,
        unless its own track is lower there already.
    near_m : float, optional
        ``before``/``after`` list the exact separations of pairs within this distance (m) and
        of all conflicts. Default: every pair up to 100 vehicles, else pairs within 10 H.

    Returns
    -------
    PlanResult
        ``conflict_free`` is the verdict of the exact check on the planned tracks.
    """
    tracks = list(tracks)
    names = [tr.name for tr in tracks]
    if len(set(names)) != len(names):
        raise InputError(f"vehicle names must be unique, got {', '.join(names)}")
    if not step_s > 0:
        raise PlanError("step_s must be positive")
    vmax_h = np.broadcast_to(np.asarray(max_speed_h_m_s, dtype=float), (len(tracks),)).copy()
    vmax_v = np.broadcast_to(np.asarray(max_speed_v_m_s, dtype=float), (len(tracks),)).copy()
    if not ((vmax_h > 0).all() and (vmax_v > 0).all()):
        raise PlanError("maximum speeds must be positive")
    rank = vehicle_ranks(names, priority)
    h_m, v_m = float(separation_h_m), float(separation_v_m)
    if near_m is None:
        near_m = math.inf if len(tracks) <= 100 else 10.0 * h_m
    before = detect(tracks, separation_h_m=h_m, separation_v_m=v_m, near_m=near_m)
    pl = _Planner(tracks, rank, h_m, v_m, float(step_s), vmax_h, vmax_v, float(buffer_m),
                  float(max_delay_s), float(min_agl_m))
    det = before
    sweeps, hit_cap = 0, False
    while not det.conflict_free:
        if sweeps >= max_sweeps:
            hit_cap = True
            break
        sweeps += 1
        added = 0
        for g, k in _pairs_in_order([(p.i, p.j) for p in det.conflicts], rank):
            added += pl.paper_pass(g, k)
        det = detect(pl.tracks, separation_h_m=h_m, separation_v_m=v_m, near_m=0.0)
        if added == 0 and not det.conflict_free:
            added += pl.exact_pass(det)
            det = detect(pl.tracks, separation_h_m=h_m, separation_v_m=v_m, near_m=0.0)
        if added == 0:
            break
    after = detect(pl.tracks, separation_h_m=h_m, separation_v_m=v_m, near_m=near_m)
    params = {
        "separation_h_m": h_m, "separation_v_m": v_m, "step_s": float(step_s),
        "priority": [names[k] for k in sorted(range(len(names)), key=lambda n: rank[n])],
        "max_speed_h_m_s": _one_or_list(vmax_h), "max_speed_v_m_s": _one_or_list(vmax_v),
        "buffer_m": float(buffer_m), "max_sweeps": int(max_sweeps),
        "max_delay_s": float(max_delay_s), "min_agl_m": float(min_agl_m),
    }
    return PlanResult(
        original=tuple(tracks),
        tracks=tuple(pl.tracks),
        rank=tuple(rank),
        before=before,
        after=after,
        manoeuvres=tuple(pl.manoeuvres),
        inserted=tuple(_inserted(tracks, pl.tracks, pl.manoeuvres)),
        sweeps=sweeps,
        hit_cap=hit_cap,
        parameters=params,
    )
