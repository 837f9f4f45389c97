"""Live separation monitor maths: all-pairs distance and look-ahead on live telemetry.

Given every vehicle's latest position and velocity (ENU metres, m/s, one shared frame) this
computes, in one numpy broadcast over all N x N pairs, the current horizontal/vertical distance,
the closest point of approach (CPA) over a look-ahead window on straight-line extrapolation of
the live velocities, and the time to loss of separation (TTLOS): when the pair would enter the
protected cylinder (horizontal radius H, half-height V) of the plan. Each pair gets one of three
alert levels (advisory < warning < critical) from thresholds on TTLOS and on distance.

Telemetry that is too old is *unknown*, never safe: a pair with a stale vehicle is raised to at
least :attr:`Level.WARNING` and flagged, whatever its last known geometry says.

Pure numpy, no I/O: the flying code feeds it at every telemetry tick (see
:mod:`gcs.fly.monitor`), tests and the benchmark call it directly.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from gcs.core.limits import DEFAULT_SEPARATION, Separation
from gcs.deconflict.geometry import cpa, cylinder_window


class Level(enum.IntEnum):
    """Alert level of a pair; ordered, so ``max`` gives the worst."""

    NONE = 0
    ADVISORY = 1
    WARNING = 2
    CRITICAL = 3


@dataclass(frozen=True)
class Thresholds:
    """When a pair reaches each alert level.

    A pair is at a level when its time to loss of separation is at most that level's
    ``*_ttlos_s`` seconds, or when it is already inside the protected cylinder grown by that
    level's margins (``*_margin_h_m`` horizontally, ``*_margin_v_m`` vertically, metres).
    Loss of separation itself (inside the plain cylinder) is always critical.

    Parameters
    ----------
    separation : Separation
        The plan's protected cylinder: horizontal radius and half-height, metres.
    advisory_ttlos_s, warning_ttlos_s, critical_ttlos_s : float
        Look-ahead thresholds, seconds; the advisory one is also the look-ahead horizon.
    advisory_margin_h_m, advisory_margin_v_m, warning_margin_h_m, warning_margin_v_m : float
        Distance margins around the cylinder, metres.
    stale_after_s : float
        Telemetry older than this is unknown, seconds.
    """

    separation: Separation = DEFAULT_SEPARATION
    advisory_ttlos_s: float = 20.0
    warning_ttlos_s: float = 10.0
    critical_ttlos_s: float = 4.0
    advisory_margin_h_m: float = 10.0
    advisory_margin_v_m: float = 2.0
    warning_margin_h_m: float = 4.0
    warning_margin_v_m: float = 0.5
    stale_after_s: float = 2.0

    def __post_init__(self) -> None:
        if not (0 <= self.critical_ttlos_s <= self.warning_ttlos_s <= self.advisory_ttlos_s):
            raise ValueError("0 <= critical_ttlos_s <= warning_ttlos_s <= advisory_ttlos_s")
        if not (0 <= self.warning_margin_h_m <= self.advisory_margin_h_m):
            raise ValueError("0 <= warning_margin_h_m <= advisory_margin_h_m")
        if not (0 <= self.warning_margin_v_m <= self.advisory_margin_v_m):
            raise ValueError("0 <= warning_margin_v_m <= advisory_margin_v_m")


@dataclass(frozen=True)
class Alert:
    """One pair at an alert level at one instant.

    ``i < j`` index vehicles in the order given to :func:`assess`; ``give_way`` is the one with
    the lower priority (the later one in plan order unless priorities say otherwise).
    """

    level: Level
    i: int
    j: int
    give_way: int
    distance_m: float
    distance_h_m: float
    distance_v_m: float
    ttlos_s: float
    t_cpa_s: float
    d_cpa_m: float
    stale: bool

    def as_dict(self, names: list[str] | None = None) -> dict:
        def nm(k):
            return names[k] if names is not None else k

        def fin(x):
            return None if not np.isfinite(x) else round(float(x), 3)

        return {
            "level": self.level.name.lower(),
            "pair": [nm(self.i), nm(self.j)],
            "give_way": nm(self.give_way),
            "distance_m": fin(self.distance_m),
            "distance_h_m": fin(self.distance_h_m),
            "distance_v_m": fin(self.distance_v_m),
            "ttlos_s": fin(self.ttlos_s),
            "t_cpa_s": fin(self.t_cpa_s),
            "d_cpa_m": fin(self.d_cpa_m),
            "stale": self.stale,
        }


@dataclass(frozen=True, eq=False)
class Assessment:
    """Result of one monitor tick, per unordered pair ``(i[k], j[k])`` with ``i < j``.

    Attributes
    ----------
    n : int
        Number of vehicles.
    i, j : numpy.ndarray of int, shape (M,)
        The pairs, M = n (n - 1) / 2, in ``numpy.triu_indices`` order.
    distance_m, distance_h_m, distance_v_m : numpy.ndarray, shape (M,)
        Current 3D, horizontal and vertical distances, metres (``inf`` for inactive pairs).
    ttlos_s : numpy.ndarray, shape (M,)
        Time to loss of separation, seconds: 0 when already lost, ``inf`` when not predicted
        within the look-ahead (or not a candidate of the broad phase).
    t_cpa_s, d_cpa_m : numpy.ndarray, shape (M,)
        Time (s, in [0, look-ahead]) and 3D distance (m) of closest approach; for pairs the
        broad phase proved far apart, ``t_cpa_s`` is NaN and ``d_cpa_m`` a lower bound.
    level : numpy.ndarray of int8, shape (M,)
        :class:`Level` per pair.
    stale : numpy.ndarray of bool, shape (n,)
        Vehicles whose telemetry is unknown.
    rank : numpy.ndarray of int, shape (n,)
        Priority rank used for give-way (0 = highest priority).
    """

    n: int
    i: np.ndarray
    j: np.ndarray
    distance_m: np.ndarray
    distance_h_m: np.ndarray
    distance_v_m: np.ndarray
    ttlos_s: np.ndarray
    t_cpa_s: np.ndarray
    d_cpa_m: np.ndarray
    level: np.ndarray
    stale: np.ndarray
    rank: np.ndarray

    @property
    def worst(self) -> Level:
        return Level(int(self.level.max(initial=0)))

    def matrix(self, values, fill=np.inf) -> np.ndarray:
        """A per-pair array as a symmetric (n, n) matrix with ``fill`` on the diagonal."""
        m = np.full((self.n, self.n), fill, dtype=np.asarray(values).dtype)
        m[self.i, self.j] = values
        m[self.j, self.i] = values
        return m

    def nearest(self) -> tuple[np.ndarray, np.ndarray]:
        """Per vehicle: index of its closest neighbour (-1 if none) and that distance, m."""
        if self.n < 2:
            return np.full(self.n, -1), np.full(self.n, np.inf)
        d = self.matrix(self.distance_m)
        k = np.argmin(d, axis=1)
        dist = d[np.arange(self.n), k]
        return np.where(np.isfinite(dist), k, -1), dist

    def alerts(self, min_level: Level = Level.ADVISORY) -> list[Alert]:
        """Pairs at ``min_level`` or worse, worst first."""
        out = []
        for k in np.flatnonzero(self.level >= min_level).tolist():
            i, j = int(self.i[k]), int(self.j[k])
            out.append(
                Alert(
                    level=Level(int(self.level[k])),
                    i=i,
                    j=j,
                    give_way=j if self.rank[j] >= self.rank[i] else i,
                    distance_m=float(self.distance_m[k]),
                    distance_h_m=float(self.distance_h_m[k]),
                    distance_v_m=float(self.distance_v_m[k]),
                    ttlos_s=float(self.ttlos_s[k]),
                    t_cpa_s=float(self.t_cpa_s[k]),
                    d_cpa_m=float(self.d_cpa_m[k]),
                    stale=bool(self.stale[i] or self.stale[j]),
                )
            )
        out.sort(key=lambda a: (-a.level, a.ttlos_s, a.distance_m))
        return out


_PAIRS: dict[int, tuple[np.ndarray, np.ndarray]] = {}


def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    if n not in _PAIRS:
        _PAIRS[n] = np.triu_indices(n, k=1)
    return _PAIRS[n]


def _look_ahead(dp: np.ndarray, dv: np.ndarray, dh: np.ndarray, dz: np.ndarray,
                th: Thresholds) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per pair (relative position ``dp`` m, velocity ``dv`` m/s, distances ``dh``, ``dz`` m):
    time to loss of separation (s, inf: not within the horizon), time of closest approach (s,
    NaN: not computed) and the distance then (m; for pairs the broad phase drops, a lower
    bound)."""
    h_m, v_m = th.separation.h_m, th.separation.v_m
    horizon = th.advisory_ttlos_s
    # Broad phase: the pair cannot get closer than this within the horizon.
    reach_h = np.hypot(dv[:, 0], dv[:, 1]) * horizon
    reach_v = np.abs(dv[:, 2]) * horizon
    near = ((dh - reach_h < h_m + th.advisory_margin_h_m)
            & (dz - reach_v < v_m + th.advisory_margin_v_m))
    ttlos = np.full(dh.shape, np.inf)
    t_cpa = np.full(dh.shape, np.nan)
    d_cpa = np.maximum(np.hypot(dh - reach_h, dz - reach_v), 0.0)
    if near.any():
        dpn, dvn = dp[near], dv[near]
        t_in, t_out = cylinder_window(dpn, dvn, h_m, v_m, 0.0, horizon)
        ttlos[near] = np.where(t_in < t_out, np.maximum(t_in, 0.0), np.inf)
        tc, _ = cpa(dpn, dvn)
        tc = np.clip(tc, 0.0, horizon)
        t_cpa[near] = tc
        d_cpa[near] = np.linalg.norm(dpn + dvn * tc[:, None], axis=-1)
    return ttlos, t_cpa, d_cpa


def _levels(dh: np.ndarray, dz: np.ndarray, ttlos: np.ndarray, th: Thresholds) -> np.ndarray:
    """Per pair, the alert level (int8) from its distances (m) and time to loss (s)."""
    h_m, v_m = th.separation.h_m, th.separation.v_m
    lost = (dh < h_m) & (dz < v_m)
    critical = lost | (ttlos <= th.critical_ttlos_s)
    warning = (ttlos <= th.warning_ttlos_s) | (
        (dh < h_m + th.warning_margin_h_m) & (dz < v_m + th.warning_margin_v_m)
    )
    advisory = (ttlos <= th.advisory_ttlos_s) | (
        (dh < h_m + th.advisory_margin_h_m) & (dz < v_m + th.advisory_margin_v_m)
    )
    # The levels nest (critical implies warning implies advisory: thresholds are validated to
    # be ordered), so the level is the count of conditions met.
    return advisory.astype(np.int8) + warning + critical


def assess(
    pos_enu_m,
    vel_enu_m_s,
    age_s,
    thresholds: Thresholds = Thresholds(),
    *,
    rank=None,
    active=None,
    present=None,
) -> Assessment:
    """Assess every pair of vehicles at one instant.

    A cheap broad phase (current distance minus the furthest the pair can close within the
    look-ahead) keeps the exact cylinder/CPA geometry for pairs that could matter.

    Parameters
    ----------
    pos_enu_m : array_like, shape (N, 3)
        Latest positions, ENU metres in one shared frame. NaN means never seen.
    vel_enu_m_s : array_like, shape (N, 3)
        Latest velocities, ENU m/s (NaN is taken as unknown, i.e. stale).
    age_s : array_like, shape (N,)
        Age of each vehicle's latest telemetry, seconds (``inf`` = none yet).
    thresholds : Thresholds
    rank : array_like of int, shape (N,), optional
        Priority rank, 0 = highest priority (keeps its path); default: the index order.
    active : array_like of bool, shape (N,), optional
        Vehicles that take part (e.g. airborne ones); pairs with an inactive vehicle get
        level NONE and infinite distances. Default: all.
    present : array_like of bool, shape (N,), optional
        Vehicles that count as traffic although not active (e.g. standing on the ground with a
        fresh position): with it a pair is judged when one of the two is active and both are
        active or present.

    Returns
    -------
    Assessment
    """
    th = thresholds
    p = np.asarray(pos_enu_m, dtype=float).reshape(-1, 3)
    v = np.asarray(vel_enu_m_s, dtype=float).reshape(-1, 3)
    n = p.shape[0]
    age = np.broadcast_to(np.asarray(age_s, dtype=float), (n,))
    rank_a = np.arange(n) if rank is None else np.asarray(rank)
    act = np.ones(n, bool) if active is None else np.asarray(active, bool)

    stale = ~(age <= th.stale_after_s) | ~np.isfinite(v).all(axis=1) | ~np.isfinite(p).all(axis=1)
    # A stale vehicle's last known position is still the best guess for distance; it just
    # doesn't move in the extrapolation (its velocity is unknown, so no look-ahead claim).
    v = np.where(stale[:, None], 0.0, v)
    pi, pj = _pairs(n)
    # np.take is markedly faster than fancy indexing on (N, 3) rows.
    dp = np.take(p, pj, axis=0) - np.take(p, pi, axis=0)
    dv = np.take(v, pj, axis=0) - np.take(v, pi, axis=0)
    dh = np.hypot(dp[:, 0], dp[:, 1])
    dz = np.abs(dp[:, 2])
    d3 = np.sqrt(dh * dh + dz * dz)
    ttlos, t_cpa, d_cpa = _look_ahead(dp, dv, dh, dz, th)
    level = _levels(dh, dz, ttlos, th)
    # Unknown is never safe: at least a warning; critical if the last known geometry says so.
    unknown = stale[pi] | stale[pj]
    level[unknown] = np.maximum(level[unknown], int(Level.WARNING))
    if present is None:
        off = ~(act[pi] & act[pj])
    else:
        pres = np.asarray(present, bool) | act
        off = ~((act[pi] | act[pj]) & pres[pi] & pres[pj])
    if off.any():
        level[off] = 0
        for a in (d3, dh, dz, ttlos, d_cpa):
            a[off] = np.inf
        t_cpa[off] = np.nan
    return Assessment(
        n=n,
        i=pi,
        j=pj,
        distance_m=d3,
        distance_h_m=dh,
        distance_v_m=dz,
        ttlos_s=ttlos,
        t_cpa_s=t_cpa,
        d_cpa_m=d_cpa,
        level=level,
        stale=stale & act,
        rank=rank_a,
    )
