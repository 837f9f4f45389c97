"""What a fleet flew, pair by pair: the closest approaches the monitor saw.

:class:`FlownPairs` keeps, for every pair of an :class:`~gcs.fly.separation.Assessment`, the
minimum distance (3D, horizontal, vertical) and normalised separation over the fresh telemetry
of the flight, when the closest approach was, and the pair's current and worst alert level;
:meth:`FlownPairs.report` is the ``pairs`` list of ``flight.json``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.core.limits import Separation
from gcs.fly.separation import Assessment, Level


@dataclass
class PairStats:
    """Flown statistics of one pair (telemetry)."""

    min_distance_m: float = math.inf
    min_distance_h_m: float = math.inf
    min_distance_v_m: float = math.inf
    #: min over time of max(d_h / separation.h_m, d_v / separation.v_m): >= 1 means the
    #: cylinder was never entered.
    min_normalised: float = math.inf
    t_min_s: float = math.nan
    worst_level: int = 0
    level: int = 0


class FlownPairs:
    """Per pair ``(i, j)``, ``i < j`` (the order of an Assessment's pairs), the flown minima.

    Parameters
    ----------
    names : sequence of str
        The vehicles, in the monitor's order.
    separation : Separation
        The protected cylinder the normalised separation is measured against.
    """

    def __init__(self, names: Sequence[str], separation: Separation):
        self.names = list(names)
        self.separation = separation
        self.pair_ij = np.triu_indices(len(self.names), k=1)
        m = len(self.pair_ij[0])
        self._stats = {name: np.full(m, math.inf) for name in (
            "min_distance_m", "min_distance_h_m", "min_distance_v_m", "min_normalised")}
        self._stats["t_min_s"] = np.full(m, math.nan)
        self._stats["level"] = np.zeros(m, np.int8)
        self._stats["worst_level"] = np.zeros(m, np.int8)

    def update(self, a: Assessment, now_s: float) -> list[tuple[int, int]]:
        """Take in one tick at ``now_s`` (shared-clock s); returns ``(k, old level)`` of every
        pair ``k`` whose level changed."""
        st = self._stats
        sep = self.separation
        fresh = ~(a.stale[a.i] | a.stale[a.j]) & np.isfinite(a.distance_m)
        closer = fresh & (a.distance_m < st["min_distance_m"])
        st["min_distance_m"][closer] = a.distance_m[closer]
        st["t_min_s"][closer] = now_s
        for name, now_m in (("min_distance_h_m", a.distance_h_m),
                            ("min_distance_v_m", a.distance_v_m),
                            ("min_normalised", np.maximum(a.distance_h_m / sep.h_m,
                                                          a.distance_v_m / sep.v_m))):
            st[name][fresh] = np.minimum(st[name][fresh], now_m[fresh])
        changed = [(k, int(st["level"][k]))
                   for k in np.flatnonzero(a.level != st["level"]).tolist()]
        st["level"][:] = a.level
        st["worst_level"][:] = np.maximum(st["worst_level"], a.level)
        return changed

    @property
    def pairs(self) -> dict[tuple[int, int], PairStats]:
        """Flown statistics per pair ``(i, j)``, ``i < j`` (a snapshot)."""
        st = self._stats
        out = {}
        for k, (i, j) in enumerate(zip(*self.pair_ij, strict=True)):
            out[(int(i), int(j))] = PairStats(
                min_distance_m=float(st["min_distance_m"][k]),
                min_distance_h_m=float(st["min_distance_h_m"][k]),
                min_distance_v_m=float(st["min_distance_v_m"][k]),
                min_normalised=float(st["min_normalised"][k]), t_min_s=float(st["t_min_s"][k]),
                worst_level=int(st["worst_level"][k]), level=int(st["level"][k]))
        return out

    def report(self) -> list[dict]:
        """One entry per pair: names, minima (m, rounded; None: never seen), worst level."""
        def fin(x: float) -> float | None:
            return None if not np.isfinite(x) else round(float(x), 3)

        return [{
            "pair": [self.names[i], self.names[j]],
            "min_distance_m": fin(ps.min_distance_m),
            "min_distance_h_m": fin(ps.min_distance_h_m),
            "min_distance_v_m": fin(ps.min_distance_v_m),
            "min_normalised_separation": fin(ps.min_normalised),
            "t_min_s": fin(ps.t_min_s),
            "worst_level": Level(ps.worst_level).name.lower(),
        } for (i, j), ps in self.pairs.items()]
