"""The plan's view of the fleet in flight: where each vehicle's own plan takes it from where it is.

:class:`PlanIntent` implements the monitor's :class:`~gcs.fly.monitor.Intent`. Every monitor
tick it fits each vehicle's live position and velocity to its plan
(:func:`gcs.fly.conformance.fit_plan`, against a :class:`~gcs.fly.conformance.ConformanceBound`).
A vehicle *conforms* while that fit is within the bound; for a conforming vehicle the look-ahead
follows its own plan from where it really is along it (its plan time minus its timing error,
however late: it is *judged* within the timing tolerance of its plan time, but a conforming
vehicle 3 s behind a slow leg flies the fast one after it 3 s late), carrying its present
offset from there along, so at look-ahead 0 the prediction is exactly
where the vehicle is and the pair is judged on the plain cylinder the plan was verified for.
Over its pad (plan still on the ground or climbing, the vehicle already at takeoff height) it
is predicted on the plan's clock and no lower than it is now.

Over its pad or its landing spot the autopilot holds a point: what it will be off that point
when it is down near its neighbours is the offset it *keeps*, not the one of the moment. So
there the horizontal offset carried along is split in two: the part it has kept for the last
:data:`KEPT_S` seconds or so (an exponential average, carried in full) and the rest (an
overshoot on arrival, a gust), which the autopilot's position loop removes with a time
constant of :data:`POSITION_LOOP_S` -- unless the rest has kept growing (the deviation
velocity, live minus plan, pointing away from the kept offset) for :data:`GROWING_S`: then the
vehicle is drifting and the offset of the moment is carried. The average of an offset growing
at 0.4 m/s trails it by ~1.2 m, and fading that pulled a vehicle drifting towards a standing
neighbour back to its spot (warned 0.4 s before the loss, instead of 1.2 s); carried in full
as soon as it grew, the wobble of gusts raised 3 alerts on pad fleet 10 (PX4 mission, below).
Pad fleet 10, PX4 mission (gcs sim, 3 m/s wind + 1 m/s gusts): a vehicle arriving over its
landing spot overshot it by 1.1 m towards its neighbour standing 5.98 m away (0.98 m of margin
there) and was back within 0.3 m of it 1.5 s later, 6 m up; the offset carried in full had it
land 4.9 m from the neighbour (a warning, ttlos 6.5 s), it landed 5.97 m from it. A vehicle
that does not conform gets no intent (the monitor's straight-line look-ahead stands), and a
held vehicle stays where it is; :meth:`PlanIntent.resume_ttlos_s` tells whether resuming its
plan now would meet another.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from gcs.core.trajectory import Trajectory
from gcs.fly.conformance import (
    ConformanceBound,
    FleetFit,
    PlanBank,
    PlanFit,
    fit_fleet,
    pad_window_s,
)
from gcs.fly.separation import Thresholds

#: Time constant (s) of the average that tells the offset a vehicle keeps over its pad or
#: landing spot (:mod:`gcs.fly.intent`).
KEPT_S = 3.0
#: Time constant (s) with which an autopilot holding a point removes the rest of the offset:
#: about 1 / its position gain (PX4 MPC_XY_P 0.95, ArduPilot PSC_POSXY_P 1.0, 1/s).
POSITION_LOOP_S = 1.0
#: A vehicle whose offset beyond the kept one has grown this long (s) is drifting, not pushed
#: by a gust its position loop takes back (pad fleet 10: a gust's push turned within ~1 s).
GROWING_S = 2.0


class PlanIntent:
    """Plans, the vehicles' live fit to them, and the bound that counts as conforming.

    Parameters
    ----------
    plans : sequence of Trajectory
        Each vehicle's planned track, in the monitor's ENU frame, shared-clock times.
    plan_time_s : callable
        ``plan_time_s(k)``: where on its plan's clock vehicle ``k`` should be now.
    held : callable
        ``held(k)`` -> whether the monitor holds vehicle ``k``.
    thresholds : Thresholds
    bound : ConformanceBound or callable, optional
        The bound, or ``bound()`` giving it at each :meth:`update` (per-vehicle fields follow
        each vehicle's reported position accuracy, :meth:`ConformanceBound.from_plan`).
        Default: :class:`ConformanceBound`'s defaults.
    clock_s : callable, optional
        ``clock_s()``: flight seconds now, for the offset a vehicle keeps over its pad or
        landing spot (see the module docstring). None: the offset of the moment is carried.
    """

    def __init__(self, plans: Sequence[Trajectory], *, plan_time_s: Callable[[int], float],
                 held: Callable[[int], bool], thresholds: Thresholds,
                 bound: ConformanceBound | Callable[[], ConformanceBound] | None = None,
                 clock_s: Callable[[], float] | None = None):
        self.plans = list(plans)
        self.plan_time_s, self.held = plan_time_s, held
        self.th = thresholds
        self._bound_of = bound if callable(bound) else None
        self.bound = bound if isinstance(bound, ConformanceBound) else ConformanceBound()
        self._bank = PlanBank(self.plans)
        self._pad = np.array([pad_window_s(p) for p in self.plans]).reshape(-1, 2)
        n = len(self.plans)
        self._pos = np.full((n, 3), np.nan)
        self._held = np.zeros(n, bool)
        self._fits: FleetFit | None = None
        self.clock_s = clock_s
        #: Per vehicle, the horizontal offset (m) it has kept (NaN: none yet), and when.
        self.kept_m = np.full((n, 2), np.nan)
        self._kept_t_s: float | None = None
        #: Per vehicle, since when (flight s) the offset beyond the kept one has grown (NaN:
        #: it does not), and whether for :data:`GROWING_S` or more.
        self._grows_since_s = np.full(n, np.nan)
        self.growing = np.zeros(n, bool)

    def update(self, pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray) -> None:
        """Fit every vehicle's live position (m) and velocity (m/s, ENU, (N, 3)) to its plan."""
        n = len(self.plans)
        self._pos = np.asarray(pos_enu_m, float).reshape(n, 3)
        t = np.array([self.plan_time_s(k) for k in range(n)])
        self._held = np.array([self.held(k) for k in range(n)], bool)
        if self._bound_of is not None:
            self.bound = self._bound_of()
        f = fit_fleet(self._bank, self._pos, vel_enu_m_s, t, self.bound, pad_s=self._pad)
        if self._held.any():
            # A held vehicle's intent is known: it stays where it holds (or escapes from there).
            h = self._held
            f.phase[h] = "held"
            f.along_t_s[h] = f.found_t_s[h] = t[h]
            f.offset_enu_m[h] = f.found_offset_enu_m[h] = \
                self._pos[h] - self._bank.positions_at(t)[h]
            f.timing_error_s[h] = 0.0
            f.conforms[h] = np.isfinite(self._pos[h]).all(axis=1)
            for k in np.flatnonzero(h).tolist():
                f.reason[k] = "" if f.conforms[k] else "no position"
        self._fits = f
        dt = 0.2
        ahead, behind = np.moveaxis(self._bank.positions_at(
            f.found_t_s[:, None] + np.array([dt, -dt])), 1, 0)
        dev = np.asarray(vel_enu_m_s, float).reshape(n, 3)[:, :2] - \
            (ahead - behind)[:, :2] / (2 * dt)
        dev = np.where(np.isfinite(dev), dev, 0.0)
        rest = np.nan_to_num(f.found_offset_enu_m[:, :2] - self.kept_m)
        grows = np.einsum("ij,ij->i", rest, dev) > 0.0
        if self.clock_s is not None:
            now = float(self.clock_s())
            self._grows_since_s = np.where(
                grows, np.where(np.isnan(self._grows_since_s), now, self._grows_since_s), np.nan)
            self.growing = now - self._grows_since_s >= GROWING_S
        self._keep(f.found_offset_enu_m[:, :2])

    def _keep(self, off_h_m: np.ndarray) -> None:
        """Fold this tick's horizontal offsets into the kept ones (exponential average)."""
        if self.clock_s is None:
            self.kept_m = off_h_m.copy()
            return
        t = float(self.clock_s())
        dt = 0.0 if self._kept_t_s is None else max(t - self._kept_t_s, 0.0)
        self._kept_t_s = t
        w = 1.0 - math.exp(-dt / KEPT_S)
        ok = np.isfinite(off_h_m).all(axis=1)
        new = ok & ~np.isfinite(self.kept_m).all(axis=1)
        self.kept_m[new] = off_h_m[new]
        old = ok & ~new
        self.kept_m[old] += w * (off_h_m[old] - self.kept_m[old])
        self.kept_m[~ok] = np.nan

    def fit(self, k: int) -> PlanFit | None:
        """Vehicle ``k``'s latest fit (None before the first :meth:`update`)."""
        return None if self._fits is None else self._fits.row(k)

    def conforms(self, k: int) -> bool:
        return self._fits is not None and bool(self._fits.conforms[k])

    def reason(self, k: int) -> str:
        return "no fit yet" if self._fits is None else self._fits.reason[k]

    def paths(self, taus_s: np.ndarray) -> np.ndarray:
        """Every vehicle's :meth:`path` at once, shape (N, T, 3); NaN rows where its plan
        cannot tell."""
        taus = np.asarray(taus_s, float)
        n = len(self.plans)
        out = np.full((n, len(taus), 3), np.nan)
        f = self._fits
        if f is None:
            return out
        go = f.conforms & ~self._held
        if go.any():
            along = self._along_all(taus, f)
            out[go] = along[go]
        out[self._held] = self._pos[self._held][:, None, :]
        return out

    def _along_all(self, taus: np.ndarray, f: FleetFit) -> np.ndarray:
        """Along each plan from where the vehicle really is, carrying its offset from there
        (the fit's ``found_t_s``, not the time it is judged at), (N, T, 3)."""
        plan = self._bank.positions_at(f.found_t_s[:, None] + taus[None, :])
        z_end = self._bank.positions_at(self._bank.t_last)[:, 2]
        return _shape(plan, f.found_offset_enu_m, f.phase, self._pos[:, 2], z_end, self.kept_m,
                      self.growing, taus)

    def _along(self, k: int, taus: np.ndarray, f: PlanFit) -> np.ndarray:
        p = self.plans[k]
        plan = p.position_at(f.found_t_s + taus)[None]
        return _shape(plan, f.found_offset_enu_m[None], np.array([f.phase]), self._pos[k:k + 1, 2],
                      np.array([p.enu_m[-1, 2]]), self.kept_m[k:k + 1],
                      self.growing[k:k + 1], taus)[0]

    def _here(self, k: int, n_taus: int) -> np.ndarray | None:
        here = self._pos[k]
        return None if not np.isfinite(here).all() else np.broadcast_to(here, (n_taus, 3))

    def path(self, k: int, taus_s: np.ndarray) -> np.ndarray | None:
        taus = np.asarray(taus_s, float)
        if self.held(k):  # it stays where it holds
            return self._here(k, len(taus))
        f = self.fit(k)
        return self._along(k, taus, f) if f is not None and f.conforms else None

    def _loose_path(self, k: int, taus: np.ndarray) -> np.ndarray | None:
        f = self.fit(k)
        if self.held(k) or f is None:
            return self._here(k, len(taus))
        bound_h = np.broadcast_to(np.asarray(self.bound.cross_track_h_m, float),
                                  (len(self.plans),))[k]
        if not np.isfinite(f.found_offset_enu_m).all() or \
                math.hypot(*f.found_offset_enu_m[:2]) > 2.0 * bound_h:
            return None
        return self._along(k, taus, f)

    def resume_ttlos_s(self, v: int, other: int) -> float:
        """Seconds until ``v``, resuming its plan now from where its plan had it when it was
        held (an escape offset ends when it resumes), would lose separation with ``other``
        flying on as predicted (inf: not within the look-ahead, or ``other`` cannot be told)."""
        taus = np.arange(0.0, self.th.advisory_ttlos_s + 1e-9, 0.25)
        pv = self.plans[v].position_at(self.plan_time_s(v) + taus)
        po = self.path(other, taus)
        if po is None:
            po = self._loose_path(other, taus)
        if po is None:
            return math.inf
        return self._first_inside(po - pv, taus)

    def _first_inside(self, d: np.ndarray, taus: np.ndarray) -> float:
        inside = (np.hypot(d[:, 0], d[:, 1]) < self.th.separation.h_m) & \
            (np.abs(d[:, 2]) < self.th.separation.v_m)
        return float(taus[np.argmax(inside)]) if inside.any() else math.inf

    def ttlos_s(self, i: int, j: int) -> float:
        """Seconds until the pair loses separation flying on along their plans, also for
        vehicles a little outside their bound (up to twice its horizontal offset, any timing);
        inf when not within the look-ahead or a vehicle is too far off to tell."""
        taus = np.arange(0.0, self.th.advisory_ttlos_s + 1e-9, 0.25)
        pi, pj = self._loose_path(i, taus), self._loose_path(j, taus)
        if pi is None or pj is None:
            return math.inf
        return self._first_inside(pj - pi, taus)


def _shape(plan: np.ndarray, offset: np.ndarray, phase: np.ndarray, z_now: np.ndarray,
           z_end: np.ndarray, kept_h: np.ndarray, growing: np.ndarray,
           taus: np.ndarray) -> np.ndarray:
    """Predicted positions (N, T, 3) from the plans' positions ``plan`` (N, T, 3) along them
    at look-ahead times ``taus`` (T,), each vehicle's offset (N, 3), phase (N,), altitude now
    (N,), its plan's last altitude (N,) and the horizontal offset it has kept (N, 2).

    Over its pad or landing spot the horizontal offset beyond the kept one fades with
    :data:`POSITION_LOOP_S` (the kept one, where known, stays), unless it has been ``growing``
    (N,) for :data:`GROWING_S`; then, and elsewhere, the offset of the moment is carried.

    Over its pad, already up while the plan still climbs, a vehicle stays at least as high as
    it is until the plan passes it; below the plan (slow to climb) it climbs at the plan's rate
    from where it is. Over its landing spot it is never predicted below the spot.
    """
    out = plan + offset[:, None, :]
    hold = np.isin(phase, ("takeoff", "landing")) & np.isfinite(kept_h).all(axis=1) & ~growing
    if hold.any():
        fade = np.exp(-np.asarray(taus, float) / POSITION_LOOP_S)[None, :, None]
        kept = kept_h[hold][:, None, :]
        out[hold, :, :2] = plan[hold, :, :2] + kept + (offset[hold, None, :2] - kept) * fade
    z_plan, z0 = plan[..., 2], z_now[:, None]
    up = np.where(z0 >= z_plan[:, :1], np.maximum(z_plan, z0), z0 + (z_plan - z_plan[:, :1]))
    out[..., 2] = np.where((phase == "takeoff")[:, None], up, out[..., 2])
    out[..., 2] = np.where((phase == "landing")[:, None],
                           np.maximum(out[..., 2], z_end[:, None]), out[..., 2])
    return out
