"""The plan's view of a pair while flying: where each vehicle's own plan takes it from where it is.

:class:`PlanIntent` implements the monitor's :class:`~gcs.fly.monitor.Intent`. A vehicle
*conforms* while its latest conformance sample (timing error and cross-track error against its
plan, from :mod:`gcs.fly.conformance`) is within the bounds; for a conforming vehicle the
look-ahead follows its own plan from its real position along it (its plan time minus its timing
error); a vehicle that does not conform, or has no sample yet, gets no intent (the monitor's
straight-line look-ahead stands), and a held vehicle stays where it is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from gcs.core.trajectory import Trajectory
from gcs.fly.separation import Thresholds


class PlanIntent:
    """Plans, each vehicle's latest conformance, and the bounds that count as conforming.

    Parameters
    ----------
    plans : sequence of Trajectory
        Each vehicle's planned track, in the monitor's ENU frame, shared-clock times.
    plan_time_s : callable
        ``plan_time_s(k)``: where on its plan's clock vehicle ``k`` should be now.
    latest : callable
        ``latest(k)`` -> (timing_error_s, cross_track_m) of the latest sample, or None.
    position : callable
        ``position(k)`` -> live ENU position (3,), NaN if unknown.
    held : callable
        ``held(k)`` -> whether the monitor holds vehicle ``k``.
    thresholds : Thresholds
    cross_track_m, timing_s : float
        Conformance bounds, metres and seconds.
    margin : float
        The plans must keep the pair this many times the cylinder apart to clear an alert.
    """

    def __init__(self, plans: Sequence[Trajectory], *, plan_time_s: Callable[[int], float],
                 latest: Callable[[int], tuple[float, float] | None],
                 position: Callable[[int], np.ndarray], held: Callable[[int], bool],
                 thresholds: Thresholds, cross_track_m: float = 2.0, timing_s: float = 1.5,
                 margin: float = 1.2):
        self.plans = list(plans)
        self.plan_time_s, self.latest, self.position, self.held = (
            plan_time_s, latest, position, held)
        self.th = thresholds
        self.cross_track_m, self.timing_s, self.margin = cross_track_m, timing_s, margin

    def conforms(self, k: int) -> bool:
        got = self.latest(k)
        return got is not None and abs(got[0]) <= self.timing_s and got[1] <= self.cross_track_m

    def _along_plan(self, k: int, taus: np.ndarray) -> np.ndarray | None:
        got = self.latest(k)
        if got is None:
            return None
        # Where it really is along its plan: its plan time minus how late it is.
        t = self.plan_time_s(k) - got[0]
        return self.plans[k].position_at(t + taus)

    def _path(self, k: int, taus: np.ndarray, *, loose: bool) -> np.ndarray | None:
        got = self.latest(k)
        if self.held(k) or got is None:
            here = np.asarray(self.position(k), float)
            return None if not np.isfinite(here).all() else np.broadcast_to(here, (len(taus), 3))
        bound = 2.0 if loose else 1.0
        if got[1] > bound * self.cross_track_m or (not loose and abs(got[0]) > self.timing_s):
            return None
        return self._along_plan(k, taus)

    def path(self, k: int, taus_s: np.ndarray) -> np.ndarray | None:
        taus = np.asarray(taus_s, float)
        if self.held(k):  # it stays where it holds
            here = np.asarray(self.position(k), float)
            return None if not np.isfinite(here).all() else np.broadcast_to(here, (len(taus), 3))
        return self._along_plan(k, taus) if self.conforms(k) else None

    def keeps_apart(self, i: int, j: int) -> bool:
        taus = np.linspace(0.0, self.th.advisory_ttlos_s, 41)
        if not (self.conforms(i) and self.conforms(j)):
            return False
        pi, pj = self._along_plan(i, taus), self._along_plan(j, taus)
        if pi is None or pj is None:
            return False
        d = pj - pi
        norm = np.maximum(np.hypot(d[:, 0], d[:, 1]) / self.th.separation_h_m,
                          np.abs(d[:, 2]) / self.th.separation_v_m)
        return bool(norm.min() >= self.margin)

    def ttlos_s(self, i: int, j: int) -> float:
        taus = np.arange(0.0, self.th.advisory_ttlos_s + 1e-9, 0.25)
        pi, pj = self._path(i, taus, loose=True), self._path(j, taus, loose=True)
        if pi is None or pj is None:
            return math.inf
        d = pj - pi
        inside = (np.hypot(d[:, 0], d[:, 1]) < self.th.separation_h_m) & \
            (np.abs(d[:, 2]) < self.th.separation_v_m)
        return float(taus[np.argmax(inside)]) if inside.any() else math.inf
