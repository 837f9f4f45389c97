"""The plan's view of the fleet in flight: where each vehicle's own plan takes it from where it is.

:class:`PlanIntent` implements the monitor's :class:`~gcs.fly.monitor.Intent`. Every monitor
tick it fits each vehicle's live position and velocity to its plan
(:func:`gcs.fly.conformance.fit_plan`, against a :class:`~gcs.fly.conformance.ConformanceBound`).
A vehicle *conforms* while that fit is within the bound; for a conforming vehicle the look-ahead
follows its own plan from where it really is along it (its plan time minus its timing error),
carrying its present offset from the plan along, so at look-ahead 0 the prediction is exactly
where the vehicle is and the pair is judged on the plain cylinder the plan was verified for.
Over its pad (plan still on the ground or climbing, the vehicle already at takeoff height) it
is predicted on the plan's clock and no lower than it is now. A vehicle that does not conform
gets no intent (the monitor's straight-line look-ahead stands), and a held vehicle stays where it
is; :meth:`PlanIntent.resume_ttlos_s` tells whether resuming its plan now would meet another.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from gcs.core.trajectory import Trajectory
from gcs.fly.conformance import ConformanceBound, PlanFit, fit_plan, pad_window_s
from gcs.fly.separation import Thresholds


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
    bound : ConformanceBound, optional
        Default: :class:`ConformanceBound`'s defaults.
    """

    def __init__(self, plans: Sequence[Trajectory], *, plan_time_s: Callable[[int], float],
                 held: Callable[[int], bool], thresholds: Thresholds,
                 bound: ConformanceBound | None = None):
        self.plans = list(plans)
        self.plan_time_s, self.held = plan_time_s, held
        self.th = thresholds
        self.bound = bound if bound is not None else ConformanceBound()
        self._pad = [pad_window_s(p) for p in self.plans]
        n = len(self.plans)
        self._pos = np.full((n, 3), np.nan)
        self._fits: list[PlanFit | None] = [None] * n

    def update(self, pos_enu_m: np.ndarray, vel_enu_m_s: np.ndarray) -> None:
        """Fit every vehicle's live position (m) and velocity (m/s, ENU, (N, 3)) to its plan."""
        self._pos = np.asarray(pos_enu_m, float).reshape(-1, 3)
        vel = np.asarray(vel_enu_m_s, float).reshape(-1, 3)
        fits: list[PlanFit | None] = []
        for k, p in enumerate(self.plans):
            t = self.plan_time_s(k)
            if self.held(k):
                # Its intent is known: it stays where it holds (or escapes from there).
                fits.append(PlanFit("held", t, self._pos[k] - p.position_at(t), 0.0,
                                    bool(np.isfinite(self._pos[k]).all()), ""))
            else:
                fits.append(fit_plan(p, self._pos[k], vel[k], t, self.bound,
                                     pad_s=self._pad[k]))
        self._fits = fits

    def fit(self, k: int) -> PlanFit | None:
        """Vehicle ``k``'s latest fit (None before the first :meth:`update`)."""
        return self._fits[k]

    def conforms(self, k: int) -> bool:
        f = self._fits[k]
        return f is not None and f.conforms

    def reason(self, k: int) -> str:
        f = self._fits[k]
        return "no fit yet" if f is None else f.reason

    def _along(self, k: int, taus: np.ndarray, f: PlanFit) -> np.ndarray:
        plan = self.plans[k]
        out = plan.position_at(f.along_t_s + taus) + f.offset_enu_m
        if f.phase == "takeoff":
            # Over its pad, already up while the plan still climbs: it stays at least as high
            # as it is until the plan passes it; below the plan (slow to climb) it climbs at
            # the plan's rate from where it is.
            z_plan = out[:, 2] - f.offset_enu_m[2]
            z_now = self._pos[k, 2]
            out[:, 2] = np.maximum(z_plan, z_now) if z_now >= z_plan[0] else \
                z_now + (z_plan - z_plan[0])
        elif f.phase == "landing":
            out[:, 2] = np.maximum(out[:, 2], plan.enu_m[-1, 2])
        return out

    def _here(self, k: int, n_taus: int) -> np.ndarray | None:
        here = self._pos[k]
        return None if not np.isfinite(here).all() else np.broadcast_to(here, (n_taus, 3))

    def path(self, k: int, taus_s: np.ndarray) -> np.ndarray | None:
        taus = np.asarray(taus_s, float)
        if self.held(k):  # it stays where it holds
            return self._here(k, len(taus))
        f = self._fits[k]
        return self._along(k, taus, f) if f is not None and f.conforms else None

    def _loose_path(self, k: int, taus: np.ndarray) -> np.ndarray | None:
        f = self._fits[k]
        if self.held(k) or f is None:
            return self._here(k, len(taus))
        if not np.isfinite(f.offset_enu_m).all() or \
                math.hypot(*f.offset_enu_m[:2]) > 2.0 * self.bound.cross_track_h_m:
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
        inside = (np.hypot(d[:, 0], d[:, 1]) < self.th.separation_h_m) & \
            (np.abs(d[:, 2]) < self.th.separation_v_m)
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
