"""Horizontal margins per pair and moment: full in the air, reduced only where the ground forces.

The planner keeps the protected cylinder grown by margins (``H + margin_h``, ``V + margin_v``)
because flown vehicles drift from their plans. Two vehicles whose *ground points* (pad = first
point, landing spot = last point) are closer than ``H + margin_h`` (and vertically closer than
``V + margin_v``) cannot keep that margin while one of them stands there. The rule:

- A vehicle *stands* while it is still on its first point (before it moves: waiting on its pad,
  departure delays included) or already on its last point (after it has landed). Its position
  is then known exactly: only the other vehicle's flight error is left.
- For a pair (i, j) where i stands on a ground point G and some ground point of j is within
  ``H + margin_h`` of G, the horizontal margin is what the ground leaves:
  ``max(d - H - 2 cm, 0)`` with ``d`` the closest such distance (the centimetres keep the
  pair off the boundary of the final check).
- Everywhere else, including two vehicles both on their vertical take-off or landing legs, the
  full margin holds. So two vehicles on adjacent pads do not climb out side by side: the second
  waits (a departure delay is always available) until the first is ``V + margin_v`` above it.

A standing vehicle is traffic like any other (its cylinder counts in the planner, the exact
check, the live monitor and the flight benchmark's closest approach); only the *margin* over the
cylinder is reduced near it. Pure numpy, no I/O.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gcs.core.trajectory import Trajectory

#: The reduced margin stays this far (m) inside what the ground leaves (twice the planner's
#: query growth, :data:`gcs.deconflict.search.SAFETY_M`, so that two vehicles standing still
#: are clear of it by 1 cm).
GROUND_CLEARANCE_M = 0.02
#: Points closer than this (m) count as the same point (standing still).
_SAME_M = 1e-6


def standing_s(t_s: np.ndarray, enu_m: np.ndarray) -> tuple[float, float]:
    """``(t_dep, t_arr)``: the track stands on its first point until ``t_dep`` and on its last
    point from ``t_arr`` on (seconds; a track that never moves stands throughout)."""
    p = np.asarray(enu_m, float)
    t = np.asarray(t_s, float)
    moved0 = np.flatnonzero(np.linalg.norm(p - p[0], axis=1) > _SAME_M)
    moved1 = np.flatnonzero(np.linalg.norm(p - p[-1], axis=1) > _SAME_M)
    if moved0.size == 0:
        return float(t[-1]), float(t[0])
    return float(t[moved0[0] - 1]), float(t[moved1[-1] + 1])


def stand_end(t_dep_s, t_arr_s, t0_s, t1_s) -> np.ndarray:
    """Per span ``[t0, t1]`` (inside one phase of its track): 0 standing on the first point,
    1 on the last, -1 not standing."""
    eps = 1e-9
    first = np.asarray(t1_s) <= np.asarray(t_dep_s) + eps
    last = np.asarray(t0_s) >= np.asarray(t_arr_s) - eps
    return np.where(first, 0, np.where(last, 1, -1)).astype(np.int8)


@dataclass(frozen=True)
class GroundMargins:
    """Where the ground forces a smaller horizontal margin (see the module docstring).

    Attributes
    ----------
    h_m, margin_h_m : float
        The cylinder's radius and the full horizontal margin, metres.
    n : int
        Vehicles.
    keys : numpy.ndarray of int64
        Sorted codes ``(i * 2 + end) * n + j``: vehicle ``i`` standing on its ground point
        ``end`` (0 pad, 1 landing spot) against vehicle ``j``.
    margins_m : numpy.ndarray
        The reduced margin of each key, metres.
    partners : dict of int to frozenset of int
        The vehicles with a reduced margin against each vehicle (symmetric).
    """

    h_m: float
    margin_h_m: float
    n: int
    keys: np.ndarray
    margins_m: np.ndarray
    partners: dict[int, frozenset[int]]

    def near(self, g: int) -> bool:
        """Vehicle ``g`` has a reduced margin against someone."""
        return g in self.partners

    def margin_m(self, i, end, j) -> np.ndarray:
        """The margin of ``i`` standing on ``end`` (-1: not standing) against ``j``, m."""
        i, end, j = (np.asarray(x, np.int64) for x in np.broadcast_arrays(i, end, j))
        out = np.full(i.shape, self.margin_h_m)
        if self.keys.size == 0:
            return out
        code = (i * 2 + np.maximum(end, 0)) * self.n + j
        pos = np.minimum(np.searchsorted(self.keys, code), self.keys.size - 1)
        hit = (self.keys[pos] == code) & (end >= 0)
        out[hit] = self.margins_m[pos[hit]]
        return out

    def radius_m(self, i, end_i, j, end_j) -> np.ndarray:
        """Horizontal radius (H + margin) of pairs ``(i, j)`` with ``i`` on ``end_i`` and ``j``
        on ``end_j`` (-1: not standing), metres."""
        return self.h_m + np.minimum(self.margin_m(i, end_i, j), self.margin_m(j, end_j, i))

    def to_list(self, names: Sequence[str]) -> list[dict]:
        """The reduced margins, for the report."""
        out = []
        for code, m in zip(self.keys.tolist(), self.margins_m.tolist(), strict=True):
            ie, j = divmod(code, self.n)
            i, end = divmod(ie, 2)
            out.append({"standing": names[i], "on": "pad" if end == 0 else "landing spot",
                        "against": names[j], "margin_h_m": round(m, 3)})
        return out


def ground_margins(tracks: Sequence[Trajectory], separation_h_m: float, separation_v_m: float,
                   margin_h_m: float, margin_v_m: float) -> tuple[GroundMargins, list[str]]:
    """The reduced margins of ``tracks`` and one warning per pair they concern (naming both)."""
    n = len(tracks)
    h, full = float(separation_h_m), float(margin_h_m)
    codes: list[np.ndarray] = []
    vals: list[np.ndarray] = []
    # closest ground-point distance per pair, and which points (for the warning)
    best = np.full((n, n), np.inf)
    label = np.zeros((n, n), np.int8)
    if n >= 2:
        g = np.array([[tr.enu_m[0], tr.enu_m[-1]] for tr in tracks])  # (n, 2, 3)
        for e in (0, 1):
            for f in (0, 1):
                d = g[:, None, e] - g[None, :, f]
                dh = np.hypot(d[..., 0], d[..., 1])
                close = (dh < h + full) & (np.abs(d[..., 2]) < separation_v_m + margin_v_m)
                np.fill_diagonal(close, False)
                i, j = np.nonzero(close)
                codes.append((i * 2 + e) * n + j)
                vals.append(np.maximum(dh[i, j] - h - GROUND_CLEARANCE_M, 0.0))
                closer = close & (dh < best)
                best[closer] = dh[closer]
                label[closer] = 2 * e + f
    code = np.concatenate(codes) if codes else np.zeros(0, np.int64)
    val = np.concatenate(vals) if vals else np.zeros(0)
    # one entry per key: the smallest margin over the other's ground points
    order = np.lexsort((val, code))
    code, val = code[order], val[order]
    first = np.concatenate([[True], code[1:] != code[:-1]]) if code.size else np.zeros(0, bool)
    code, val = code[first].astype(np.int64), val[first]
    partners: dict[int, set[int]] = {}
    for c in code.tolist():
        ie, j = divmod(c, n)
        i = ie // 2
        partners.setdefault(i, set()).add(j)
        partners.setdefault(j, set()).add(i)
    gm = GroundMargins(h, full, n, code, val,
                       {k: frozenset(v) for k, v in partners.items()})
    words = ("pads", "pad and landing spot", "landing spot and pad", "landing spots")
    warnings = []
    for i, j in zip(*np.nonzero(np.triu(np.isfinite(best), 1)), strict=True):
        d = float(best[i, j])
        keep = max(d - h - GROUND_CLEARANCE_M, 0.0)
        warnings.append(f"{tracks[i].name} and {tracks[j].name}: {words[label[i, j]]} "
                        f"{d:.2f} m apart leave less than the horizontal margin: "
                        f"{keep:.2f} m while either stands there, {full:.2f} m in the air")
    return gm, warnings
