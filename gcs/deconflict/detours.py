"""The paper's avoidance states merged into a track (its steps 7, 8 and 2, see
:mod:`gcs.deconflict.paper`): a detour that displaces a stretch of the track, reached and left
on ramps, and a hover that delays the rest of it. Inserted points sit on the
:data:`TIME_GRID_S` grid. The dense planner's lateral candidates use the same detour.
Pure numpy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs.core.trajectory import Trajectory

#: Inserted points are put on this time grid (s) and never closer than it to another point, so
#: the track survives the CSV (0.1 ms) and mission encodings.
TIME_GRID_S = 0.01


def on_grid_s(t_s: float) -> float:
    return round(t_s / TIME_GRID_S) * TIME_GRID_S


def _merge_times(old_t: np.ndarray, new_t: Sequence[float]) -> tuple[np.ndarray, list[float]]:
    """Union of breakpoint times, dropping new ones within the grid of an existing one."""
    added = []  # type: ignore[var-annotated]
    for t in new_t:
        near = np.abs(old_t - t).min() if old_t.size else np.inf
        if near >= TIME_GRID_S * 0.999 and all(abs(t - a) >= TIME_GRID_S * 0.999 for a in added):
            added.append(t)
    return np.sort(np.concatenate([old_t, np.array(added, dtype=float)])), added


def detour(track: Trajectory, d_m: np.ndarray, t_in_s: float, t_out_s: float, t_cpa_s: float,
            ramp_s: float) -> tuple[Trajectory, list[tuple[float, str]]] | None:
    """Steps 2, 7, 8: the track displaced by ``d_m`` over the window, with ramps either side.

    Between ``t_in`` and ``t_out`` every point moves by ``d_m``; the paper's avoidance point P
    (at the CPA time t'_m + t'') lies on that plateau. The ramps are straight lines from the
    track's point at ``t_in - ramp`` to the displaced one at ``t_in`` (and back after ``t_out``):
    breakpoints inside a ramp are dropped, so a detour that follows another one bridges from it
    instead of stacking a second dip on its way back. Returns None when a ramp would move the
    first or last point (a vehicle on the ground).
    """
    a, b = on_grid_s(t_in_s - ramp_s), on_grid_s(t_in_s)
    e, f = on_grid_s(t_out_s), on_grid_s(t_out_s + ramp_s)
    c = on_grid_s(min(max(t_cpa_s, b), e))
    if e - b < TIME_GRID_S:
        b, e = on_grid_s(c - TIME_GRID_S), on_grid_s(c + TIME_GRID_S)
        a, f = min(a, on_grid_s(b - ramp_s)), max(f, on_grid_s(e + ramp_s))
    if a <= track.start_s or f >= track.end_s:
        return None
    ts = track.t_s
    keep = ~(((ts > a) & (ts < b)) | ((ts > e) & (ts < f)))
    kept = ts[keep]
    new_t = [t for t in (a, b, c, e, f) if not np.any(np.abs(kept - t) < TIME_GRID_S * 0.999)]
    times = np.unique(np.concatenate([kept, new_t]))
    times = times[np.concatenate([[True], np.diff(times) >= TIME_GRID_S * 0.999])]
    pos = track.position_at(times)
    on_plateau = (times >= b - 1e-9) & (times <= e + 1e-9)
    pos[on_plateau] += d_m
    roles = {a: "ramp", f: "ramp", b: "plateau", e: "plateau", c: "avoidance"}
    added = [(float(t), roles[t]) for t in new_t if np.any(np.abs(times - t) < 1e-9)]
    return track.replace(t_s=times, enu_m=pos), added


def hover(track: Trajectory, t_hold_s: float, delay_s: float) -> Trajectory:
    """The track with a hover (or a longer wait on the ground) of ``delay_s`` at ``t_hold_s``."""
    t_h = on_grid_s(max(t_hold_s, track.start_s))
    if t_h >= track.end_s:
        return track
    times, _ = _merge_times(track.t_s, [t_h])
    pos = track.position_at(times)
    k = int(np.searchsorted(times, t_h - TIME_GRID_S / 2))
    t_h = float(times[k])  # the breakpoint the hover starts at
    new_t = np.concatenate([times[: k + 1], [t_h + delay_s], times[k + 1:] + delay_s])
    new_p = np.concatenate([pos[: k + 1], pos[k : k + 1], pos[k + 1:]], axis=0)
    return track.replace(t_s=new_t, enu_m=new_p)
