"""Does a recording start or end in the air? (A log switched on in flight, or cut before landing.)

A recording normally starts on the ground at rest (``gcs record`` and the log readers start at
arming) and ends on the ground after landing. One that starts in the air holds no takeoff: its
first point is not the home the mission can take off from. :func:`airborne_ends` finds such ends
(the planning workflow warns about them), and :func:`with_ground_ends` adds the missing vertical
takeoff from the ground below the first point (and landing below the last), so every later stage
sees a flight from the ground: the mission takes off to the first recorded point's height, never
"flies" at 0 m above a home in the air. Pure: arrays in, arrays out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core.limits import AIRBORNE_FRACTION, DEFAULT_KINEMATICS, TAKEOFF_ALT_M
from gcs.core.trajectory import Trajectory

#: Horizontal speed over the first/last :data:`WINDOW_S` above which an end counts as moving,
#: m/s (GPS noise and spikes on a vehicle standing still give under 0.5 m/s, rarely 1.2, over
#: 2 s; takeoff and landing are vertical).
MOVING_M_S = 1.5
#: A start climbing (an end descending) faster than this, m/s, is a takeoff (landing) being
#: recorded, however fast it also moves horizontally.
CLIMB_M_S = 1.0
#: Time over which the speed at an end is measured, s.
WINDOW_S = 2.0


@dataclass(frozen=True)
class AirborneEnd:
    """One end of a recording that is in the air.

    Attributes
    ----------
    end : str
        ``"start"`` or ``"end"``.
    height_m : float
        Height of that end above the recording's lowest point, m.
    speed_m_s : float
        Mean horizontal speed over the :data:`WINDOW_S` at that end, m/s.
    ground_up_m : float
        Where the ground below that end is taken to be (ENU up, m, the track's frame): the
        recording's lowest point, but at least the takeoff height below that end.
    above_ground_m : float
        Height of that end above ``ground_up_m``, m.
    """

    end: str
    height_m: float
    speed_m_s: float
    ground_up_m: float
    above_ground_m: float

    def describe(self, name: str) -> str:
        """One line for the user, naming the vehicle."""
        what = ("starts in the air: it holds no takeoff" if self.end == "start"
                else "ends in the air: it holds no landing")
        added = "takeoff from" if self.end == "start" else "landing to"
        return (f"{name}: the recording {what} ({self.height_m:.1f} m above its lowest point, "
                f"moving {self.speed_m_s:.1f} m/s horizontally); planned with a vertical "
                f"{added} the ground taken {self.above_ground_m:.1f} m below")


#: Samples in the running median that takes single-sample spikes out before looking.
_MEDIAN_OF = 5


def _despiked(t_s: np.ndarray, enu_m: np.ndarray) -> np.ndarray:
    """Running median per axis over :data:`_MEDIAN_OF` samples (fewer at the edges, so a spike
    in the first or last sample is outvoted too). Sparse tracks (revised ones: points seconds
    apart, each exact) are left as they are."""
    if len(enu_m) < _MEDIAN_OF or np.median(np.diff(t_s)) > WINDOW_S / _MEDIAN_OF:
        return enu_m
    pad = np.full((_MEDIAN_OF // 2, 3), np.nan)
    padded = np.concatenate([pad, enu_m, pad])
    windows = np.lib.stride_tricks.sliding_window_view(padded, _MEDIAN_OF, axis=0)
    return np.nanmedian(windows, axis=-1)


def _velocity_m_s(t_s: np.ndarray, enu_m: np.ndarray, t0_s: float, t1_s: float) -> np.ndarray:
    """Least-squares velocity (ENU, m/s) over the samples in ``[t0_s, t1_s]``: robust to the
    noise of single samples."""
    inside = (t_s >= t0_s) & (t_s <= t1_s)
    if inside.sum() < 3 and t1_s > t0_s:
        # a sparse (revised) track: its points are exact, the straight line between them too
        ends = np.array([np.interp([t0_s, t1_s], t_s, enu_m[:, k]) for k in range(3)])
        return (ends[:, 1] - ends[:, 0]) / (t1_s - t0_s)
    if inside.sum() < 2:
        return np.zeros(3)
    t = t_s[inside] - t_s[inside].mean()
    p = enu_m[inside] - enu_m[inside].mean(axis=0)
    return np.asarray((t @ p) / (t @ t))


def airborne_ends(track: Trajectory, *, takeoff_alt_m: float = TAKEOFF_ALT_M,
                  moving_m_s: float = MOVING_M_S) -> tuple[AirborneEnd, ...]:
    """The ends of ``track`` that are in the air.

    An end is in the air when it is at least :data:`~gcs.core.limits.AIRBORNE_FRACTION` of the
    takeoff height above the recording's lowest point (the ground, for a flight that lands or
    takes off), or when the vehicle moves faster than ``moving_m_s`` horizontally there without
    climbing away from (descending to) the ground faster than :data:`CLIMB_M_S` -- which also
    catches a recording that never touches the ground. Not caught: a recording that only hovers,
    never near the ground, or one switched on low in a climb.

    Parameters
    ----------
    track : Trajectory
        The recording as read (before revision).
    takeoff_alt_m : float
        Takeoff height above home, m.
    moving_m_s : float
        Mean horizontal speed over the first/last :data:`WINDOW_S` above which an end is
        moving, m/s.

    Returns
    -------
    tuple of AirborneEnd
        Empty for a flight from the ground to the ground.
    """
    enu_m = _despiked(track.t_s, track.enu_m)
    ground_m = float(enu_m[:, 2].min())
    window_s = min(WINDOW_S, track.duration_s)

    def at(t_s: float) -> np.ndarray:
        """Despiked position at ``t_s``."""
        return np.array([np.interp(t_s, track.t_s, enu_m[:, k]) for k in range(3)])

    out = []
    for end, t_s, t0_s, t1_s in (
        ("start", track.start_s, track.start_s, track.start_s + window_s),
        ("end", track.end_s, track.end_s - window_s, track.end_s),
    ):
        height_m = float(at(t_s)[2]) - ground_m
        v = _velocity_m_s(track.t_s, enu_m, t0_s, t1_s)
        speed_m_s = float(np.hypot(v[0], v[1]))
        leaving_ground_m_s = float(v[2]) if end == "start" else -float(v[2])
        cruising = speed_m_s > moving_m_s and leaving_ground_m_s < CLIMB_M_S
        if height_m >= AIRBORNE_FRACTION * takeoff_alt_m or cruising:
            up_m = float(at(t_s)[2])
            ground_up_m = min(ground_m, up_m - takeoff_alt_m)
            out.append(AirborneEnd(end, height_m, speed_m_s, ground_up_m, up_m - ground_up_m))
    return tuple(out)


def with_ground_ends(track: Trajectory, ends: tuple[AirborneEnd, ...], *,
                     climb_m_s: float = DEFAULT_KINEMATICS.climb_m_s,
                     descent_m_s: float = DEFAULT_KINEMATICS.descent_m_s) -> Trajectory:
    """``track`` with a vertical takeoff before an airborne start and a landing after an
    airborne end.

    Parameters
    ----------
    track : Trajectory
        The flight (revised or not) whose ``ends`` were found by :func:`airborne_ends` on the
        recording.
    ends : tuple of AirborneEnd
    climb_m_s, descent_m_s : float
        Vertical speeds of the added takeoff and landing, m/s.

    Returns
    -------
    Trajectory
        A new track (the takeoff starts ``height / climb_m_s`` before the first point: times
        before it are shifted by the caller if it needs t = 0 at departure).
    """
    t_s, enu_m = track.t_s, track.enu_m
    for e in ends:
        if e.end == "start":
            p = enu_m[0]
            rise_m = max(float(p[2]) - e.ground_up_m, 0.0)
            t_s = np.concatenate([[t_s[0] - max(rise_m / climb_m_s, 0.1)], t_s])
            enu_m = np.vstack([[p[0], p[1], e.ground_up_m], enu_m])
        else:
            p = enu_m[-1]
            drop_m = max(float(p[2]) - e.ground_up_m, 0.0)
            t_s = np.concatenate([t_s, [t_s[-1] + max(drop_m / descent_m_s, 0.1)]])
            enu_m = np.vstack([enu_m, [p[0], p[1], e.ground_up_m]])
    return track if t_s is track.t_s else track.replace(t_s=t_s, enu_m=enu_m)
