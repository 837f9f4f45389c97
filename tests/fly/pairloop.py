"""A plain per-pair Python version of :func:`gcs.fly.separation.assess`'s levels.

The baseline the vectorised monitor maths is checked against (tests) and timed against
(``benchmarks/bench_monitor.py``): same maths, one pair at a time with scalar ``math``.
"""

import math

from gcs.fly.separation import Thresholds


def _window_1d(a: float, b: float, limit: float) -> tuple[float, float]:
    if b == 0.0:
        return (-math.inf, math.inf) if abs(a) < limit else (math.inf, -math.inf)
    r1, r2 = (-limit - a) / b, (limit - a) / b
    return min(r1, r2), max(r1, r2)


def _window_disc(ax: float, ay: float, bx: float, by: float, r: float) -> tuple[float, float]:
    bb = bx * bx + by * by
    ab = ax * bx + ay * by
    c = ax * ax + ay * ay - r * r
    if bb == 0.0:
        return (-math.inf, math.inf) if c < 0 else (math.inf, -math.inf)
    disc = ab * ab - bb * c
    if disc <= 0:
        return math.inf, -math.inf
    root = math.sqrt(disc)
    return (-ab - root) / bb, (-ab + root) / bb


def assess_loop(pos_enu_m, vel_enu_m_s, age_s, thresholds: Thresholds | None = None) -> list:
    """Plain per-pair Python version of :func:`assess`'s levels (benchmark baseline, tests).

    Same maths, one pair at a time with scalar ``math``. Returns ``(i, j, level)`` for pairs
    ``i < j`` with a level above NONE.
    """
    th = thresholds or Thresholds()
    H, V = th.separation.h_m, th.separation.v_m
    n = len(pos_enu_m)
    fresh = [a <= th.stale_after_s for a in age_s]
    out = []
    for i in range(n):
        for j in range(i + 1, n):
            pi, pj = pos_enu_m[i], pos_enu_m[j]
            vi = vel_enu_m_s[i] if fresh[i] else (0.0, 0.0, 0.0)
            vj = vel_enu_m_s[j] if fresh[j] else (0.0, 0.0, 0.0)
            dx, dy, dz_ = (float(pj[k] - pi[k]) for k in range(3))
            ux, uy, uz = (float(vj[k] - vi[k]) for k in range(3))
            dh = math.hypot(dx, dy)
            dz = abs(dz_)
            h_lo, h_hi = _window_disc(dx, dy, ux, uy, H)
            v_lo, v_hi = _window_1d(dz_, uz, V)
            t_in = max(h_lo, v_lo, 0.0)
            t_out = min(h_hi, v_hi, th.advisory_ttlos_s)
            ttlos = t_in if t_in < t_out else math.inf
            if (dh < H and dz < V) or ttlos <= th.critical_ttlos_s:
                lv = 3
            elif ttlos <= th.warning_ttlos_s or (
                dh < H + th.warning_margin_h_m and dz < V + th.warning_margin_v_m
            ):
                lv = 2
            elif ttlos <= th.advisory_ttlos_s or (
                dh < H + th.advisory_margin_h_m and dz < V + th.advisory_margin_v_m
            ):
                lv = 1
            else:
                lv = 0
            if not (fresh[i] and fresh[j]):
                lv = max(lv, 2)
            if lv:
                out.append((i, j, lv))
    return out
