"""Does a recording start or end in the air? (A log switched on in flight, or cut before landing.)

A recording normally starts on the ground at rest (``gcs record`` and the log readers start at
arming) and ends on the ground after landing. One that starts in the air holds no takeoff: its
first point is not the home the mission can take off from. :func:`airborne_ends` names such ends
so the planning workflow can warn; the mission encoder is what must then take off to the first
point's height. Pure: arrays in, lines out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.core.limits import AIRBORNE_FRACTION, TAKEOFF_ALT_M
from gcs.core.trajectory import Trajectory

#: Horizontal speed over the first/last :data:`WINDOW_S` above which an end counts as moving,
#: m/s (GPS noise and spikes on a vehicle standing still give under 0.5 m/s, rarely 1.2, over
#: 2 s; takeoff and landing are vertical).
MOVING_M_S = 1.5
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
    """

    end: str
    height_m: float
    speed_m_s: float

    def describe(self, name: str) -> str:
        """One line for the user, naming the vehicle."""
        what = ("starts in the air: it holds no takeoff" if self.end == "start"
                else "ends in the air: it holds no landing")
        return (f"{name}: the recording {what} ({self.height_m:.1f} m above its lowest point, "
                f"moving {self.speed_m_s:.1f} m/s horizontally)")


#: Samples in the running median that takes single-sample spikes out before looking.
_MEDIAN_OF = 5


def _despiked(enu_m: np.ndarray) -> np.ndarray:
    """Running median per axis over :data:`_MEDIAN_OF` samples (fewer at the edges, so a spike
    in the first or last sample is outvoted too)."""
    if len(enu_m) < _MEDIAN_OF:
        return enu_m
    pad = np.full((_MEDIAN_OF // 2, 3), np.nan)
    padded = np.concatenate([pad, enu_m, pad])
    windows = np.lib.stride_tricks.sliding_window_view(padded, _MEDIAN_OF, axis=0)
    return np.nanmedian(windows, axis=-1)


def _horizontal_speed_m_s(t_s: np.ndarray, enu_m: np.ndarray, t0_s: float,
                          t1_s: float) -> float:
    """Least-squares horizontal velocity over the samples in ``[t0_s, t1_s]``: robust to the
    noise of single samples, m/s."""
    inside = (t_s >= t0_s) & (t_s <= t1_s)
    if inside.sum() < 2:
        return 0.0
    t = t_s[inside] - t_s[inside].mean()
    xy = enu_m[inside, :2] - enu_m[inside, :2].mean(axis=0)
    slope = (t @ xy) / (t @ t)
    return float(np.hypot(*slope))


def airborne_ends(track: Trajectory, *, takeoff_alt_m: float = TAKEOFF_ALT_M,
                  moving_m_s: float = MOVING_M_S) -> tuple[AirborneEnd, ...]:
    """The ends of ``track`` that are in the air.

    An end is in the air when it is at least :data:`~gcs.core.limits.AIRBORNE_FRACTION` of the
    takeoff height above the recording's lowest point (the ground, for a flight that lands or
    takes off), or when the vehicle moves faster than ``moving_m_s`` horizontally there (which
    also catches a recording that never touches the ground). Not caught: a recording that only
    hovers, never near the ground.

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
    enu_m = _despiked(track.enu_m)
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
        speed_m_s = _horizontal_speed_m_s(track.t_s, enu_m, t0_s, t1_s)
        if height_m >= AIRBORNE_FRACTION * takeoff_alt_m or speed_m_s > moving_m_s:
            out.append(AirborneEnd(end, height_m, speed_m_s))
    return tuple(out)
