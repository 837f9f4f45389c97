"""Dense samples of a modelled flight: chords at most ``sample_s`` apart inside every speed
change (PX4 / S-curves along the path, or ArduCopter's superposed legs), holds as repeated
points. :func:`gcs.core.motion.fly_laid` turns them into each path's trajectory.
"""

from __future__ import annotations

import numpy as np

from gcs.core import scurve
from gcs.core.arrays import ranks
from gcs.core.leglimits import LegLimits
from gcs.core.px4motion import envelope, envelope_at
from gcs.core.speedchange import change_distance_at_m, change_time_s


def samples(lim: LegLimits, w, peak, dur, hold, arrive, depart, s_node, starts,
             sample_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense (time, arc length, path) samples of every leg of every path at once: chords at most
    ``sample_s`` apart inside each speed change, one chord over the cruise, the holds as
    repeated points. ``s_node``: each path's own arc length at its nodes; the legs between
    paths (their ``starts``) have no samples."""
    n = lim.length_m.size
    real = np.ones(n, dtype=bool)
    real[starts[1:] - 1] = False
    a, j = lim.accel_m_s2, lim.jerk_m_s3
    up = a if lim.px4 is None else lim.px4.speedup_m_s2
    w0, w1 = w[:-1], w[1:]
    t_a = change_time_s(peak - w0, up, j)
    t_b = change_time_s(peak - w1, a, j)
    env = None
    if lim.px4 is not None:
        env = envelope(peak, w1, a, lim.px4)
        # a leg with an envelope slows on it or not at all, as the solver times it: a stop on
        # a leg too short to exceed the envelope's speed at the radius ends at its peak
        t_b = np.where(lim.px4.brake_delay_s > 0, env[1] + env[2], t_b)
    d_a = 0.5 * (w0 + peak) * t_a
    # PX4: a leg after a turn begins with K w0 seconds at w0 (the speed-up follows)
    lock = np.zeros(n) if lim.px4 is None else lim.px4.lock_s_per_m_s * w0
    t_c = dur - lock - t_a - t_b
    legs = np.arange(n)
    n_a = np.where(real & (t_a > 0), np.maximum(1, np.ceil(t_a / sample_s)), 0).astype(np.int64)
    n_b = np.where(real & (t_b > 0), np.maximum(1, np.ceil(t_b / sample_s)), 0).astype(np.int64)
    n_env = None
    if env is not None:
        # along the envelope, then one more sample: the waypoint after the tail
        n_env = np.where(real & env[0] & (env[1] > 0),
                         np.maximum(1, np.ceil(env[1] / sample_s)), 0).astype(np.int64)
        n_b = np.where(env[0], n_env + (env[2] > 0), n_b)
    has_c = real & (t_c > 1e-9)
    # speed-up samples
    ka, ia = _ranks(n_a)
    ua = t_a[ka] * ia / n_a[ka]
    ta = depart[ka] + lock[ka] + ua
    sa = (s_node[ka] + lock[ka] * w0[ka]
          + change_distance_at_m(ua, w0[ka], peak[ka] - w0[ka], up[ka], j[ka]))
    # end of the cruise
    kc = legs[has_c]
    tc = depart[kc] + lock[kc] + t_a[kc] + t_c[kc]
    sc = s_node[kc] + lock[kc] * w0[kc] + d_a[kc] + peak[kc] * t_c[kc]
    # slow-down samples
    kb, ib = _ranks(n_b)
    tb, sb = _slow_down(lim, kb, ib, n_b, n_env, env, peak, w0, w1, t_a, t_b, t_c, d_a, lock,
                        depart, s_node)
    # a leg with no sample gets one: its end
    ke = legs[real & (n_a == 0) & ~has_c & (n_b == 0)]
    leg = np.concatenate([ka, kc, kb, ke])
    phase = np.concatenate([np.zeros(ka.size), np.ones(kc.size), np.full(kb.size, 2),
                            np.full(ke.size, 3)])
    rank = np.concatenate([ia, np.zeros(kc.size), ib, np.zeros(ke.size)])
    tt = np.concatenate([ta, tc, tb, arrive[ke + 1]])
    ss = np.concatenate([sa, sc, sb, s_node[ke + 1]])
    order = np.lexsort((rank, phase, leg))
    leg, tt, ss = leg[order], tt[order], ss[order]
    last = np.flatnonzero(np.append(leg[1:] != leg[:-1], leg.size > 0))
    tt[last], ss[last] = arrive[leg[last] + 1], s_node[leg[last] + 1]  # exactly on the waypoint
    return _with_holds(leg, tt, ss, hold, arrive, depart, s_node, starts, real)


def _slow_down(lim, kb, ib, n_b, n_env, env, peak, w0, w1, t_a, t_b, t_c, d_a, lock, depart,
               s_node) -> tuple[np.ndarray, np.ndarray]:
    """(time s, arc length m) of the slow-down samples ``ib`` (rank 1..n_b) of legs ``kb``:
    along the S-curve, or PX4's envelope and its tail."""
    a, j = lim.accel_m_s2, lim.jerk_m_s3
    ub = t_b[kb] * ib / n_b[kb]
    tb = depart[kb] + lock[kb] + t_a[kb] + t_c[kb] + ub
    db = change_distance_at_m(ub, peak[kb], w1[kb] - peak[kb], a[kb], j[kb])
    if env is not None and n_env is not None and lim.px4 is not None:
        on = env[0][kb]
        ue, de = envelope_at(np.minimum(ib / np.maximum(n_env[kb], 1), 1.0), peak[kb],
                                  env[3][kb], a[kb], lim.px4.brake_delay_s[kb])
        # past the envelope's end: the tail at the waypoint speed (snapped to it below)
        past = on & (ib > n_env[kb])
        ue = np.where(past, t_b[kb], ue)
        de = np.where(past, de + env[3][kb] * env[2][kb], de)
        ub, db = np.where(on, ue, ub), np.where(on, de, db)
        tb = depart[kb] + lock[kb] + t_a[kb] + t_c[kb] + ub
    sb = (s_node[kb] + lock[kb] * w0[kb] + d_a[kb] + np.maximum(peak[kb] * t_c[kb], 0.0)
          + db)
    return tb, sb


def _with_holds(leg, tt, ss, hold, arrive, depart, s_node, starts, real
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The samples (time s, arc length m, per leg in order) with each hold's and each path's
    start inserted as repeated points, and the path of every sample."""
    # holds after each leg's arrival, and each path's start (with its hold there); where
    # several fall between the same samples, they go path by path
    held = np.flatnonzero((hold[1:] > 0) & real)
    h0 = starts[hold[starts] > 0]
    pos = np.concatenate([np.searchsorted(leg, held, side="right"),
                          np.searchsorted(leg, starts, side="left"),
                          np.searchsorted(leg, h0, side="left")])
    tie = np.concatenate([np.zeros(held.size), np.ones(starts.size), np.full(h0.size, 2)])
    node = np.concatenate([held + 1, starts, h0])
    val_t = np.concatenate([depart[held + 1], arrive[starts], depart[h0]])
    owner = np.searchsorted(starts, np.arange(hold.size), side="right") - 1  # path of each node
    ins = np.lexsort((tie, owner[node], pos))
    t = np.insert(tt, pos[ins], val_t[ins])
    s = np.insert(ss, pos[ins], s_node[node[ins]])
    path = np.insert(owner[leg], pos[ins], owner[node[ins]])
    ends = np.append(starts[1:], hold.size) - 1
    s = np.clip(s, 0.0, s_node[ends][path])
    return t, s, path


def samples_wpnav(lim: LegLimits, c: scurve.Curves, r: np.ndarray, nodes_enu_m: np.ndarray,
                   hold, arrive, depart, starts,
                   sample_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense (time, ENU, path) samples of ArduCopter's law: each leg's superposed motion
    (:func:`gcs.core.scurve.samples`, at half ``sample_s`` while the speed changes: a corner
    turns at up to twice the acceleration, chord error ``a dt² / 8``), each path's start and
    the holds as repeated points. The legs between paths have no samples."""
    n = lim.length_m.size
    real = np.ones(n, dtype=bool)
    real[starts[1:] - 1] = False
    legs = np.flatnonzero(real)
    leg_start = depart[:-1] - 0.5 * r[:-1]
    t, enu, leg = scurve.samples(c, r, lim.unit, nodes_enu_m, leg_start, depart, arrive, legs,
                                 0.5 * sample_s)
    _, rank = _ranks(np.bincount(leg, minlength=n) if n else np.zeros(0, dtype=np.int64))
    held = np.flatnonzero((hold[1:] > 0) & real) + 1
    h0 = starts[hold[starts] > 0]
    # sort key: the node a sample belongs after, then its order there (start, hold, legs)
    node = np.concatenate([leg, starts, h0, held])
    sub = np.concatenate([rank, np.full(starts.size, -2.0), np.full(h0.size, -1.0),
                          np.zeros(held.size)])
    tt = np.concatenate([t, arrive[starts], depart[h0], depart[held]])
    xyz = np.concatenate([enu, nodes_enu_m[starts], nodes_enu_m[h0], nodes_enu_m[held]])
    order = np.lexsort((sub, node))
    path = np.searchsorted(starts, node[order], side="right") - 1
    return tt[order], xyz[order], path


def _ranks(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For counts per leg: the leg of each of their sum, and its rank 1..count within it."""
    k = np.repeat(np.arange(counts.size), counts)
    r = ranks(counts) + 1
    return k, r.astype(float)
