"""Separation by ground truth: the simulator's true positions sampled while a flight flies."""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Sequence

import numpy as np

from gcs.core.limits import Separation
from gcs.link import VehicleLink


class TruthTracker:
    """Min separation per pair from a ground-truth sampler (the simulator), ENU metres, while
    at least one of the two is in the air (a vehicle on the ground is traffic too)."""

    def __init__(self, names, sampler: Callable[[], np.ndarray], separation: Separation):
        self.names, self.sampler, self.separation = list(names), sampler, separation
        n = len(self.names)
        self.iu = np.triu_indices(n, k=1)
        self.min_norm = np.full(len(self.iu[0]), np.inf)
        self.min_d = np.full(len(self.iu[0]), np.inf)
        self.min_h = np.full(len(self.iu[0]), np.inf)
        self.tracks: dict[str, list] = {nm: [] for nm in self.names}

    def sample(self, t_s: float, airborne: np.ndarray) -> None:
        p = np.asarray(self.sampler(), float)
        i, j = self.iu
        dp = p[j] - p[i]
        dh = np.hypot(dp[:, 0], dp[:, 1])
        dz = np.abs(dp[:, 2])
        # a vehicle standing on the ground is traffic for one in the air (the plan keeps its
        # cylinder clear of it too, gcs.deconflict.margins); two standing ones do not move
        counted = airborne[i] | airborne[j]
        norm = np.maximum(dh / self.separation.h_m, dz / self.separation.v_m)
        self.min_norm = np.where(counted, np.minimum(self.min_norm, norm), self.min_norm)
        self.min_d = np.where(counted, np.minimum(self.min_d, np.hypot(dh, dz)), self.min_d)
        self.min_h = np.where(counted, np.minimum(self.min_h, dh), self.min_h)
        for k, nm in enumerate(self.names):
            self.tracks[nm].append((t_s, *map(float, p[k])))

    def report(self) -> list[dict]:
        def fin(x):
            return None if not np.isfinite(x) else round(float(x), 3)

        return [{"pair": [self.names[a], self.names[b]], "min_distance_m": fin(self.min_d[k]),
                 "min_distance_h_m": fin(self.min_h[k]),
                 "min_normalised_separation": fin(self.min_norm[k])}
                for k, (a, b) in enumerate(zip(*self.iu, strict=True))]



async def sample_truth(tracker: TruthTracker, links: Sequence[VehicleLink],
                       clock_s: Callable[[], float],
                       sleep: Callable[[float], Awaitable[None]]) -> None:
    """Sample ``tracker`` every 0.05 vehicle s until cancelled."""
    while True:
        airborne = np.array([x.telemetry.state.in_air for x in links])
        tracker.sample(clock_s(), airborne)
        await sleep(0.05)
