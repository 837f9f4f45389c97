"""Synthetic flights: noise-free truth tracks and noisy "recordings" of them.

Tests, benchmarks and examples need flights whose truth is known. The truth generators sample a
path at a fixed rate (Hz) in a local ENU frame about :data:`DEFAULT_ORIGIN`;
:func:`noisy_recording` then adds what a GPS log really contains: white position noise, a slowly
wandering offset (GPS bias and wind-blown drift, correlated over tens of seconds) and single-sample
spikes of 10 m or more. Everything random comes from the ``rng`` the caller passes.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gcs.core.trajectory import GeodeticOrigin, Trajectory

#: A field near Zurich, 488 m AMSL: the default origin of every synthetic track.
DEFAULT_ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


def _times(duration_s: float, rate_hz: float) -> np.ndarray:
    if not (rate_hz > 0 and duration_s > 0):
        raise ValueError(f"rate_hz and duration_s must be > 0, got {rate_hz}, {duration_s}")
    n = int(np.floor(duration_s * rate_hz + 1e-9)) + 1
    return np.arange(n) / rate_hz


def waypoint_track(
    waypoints_enu_m: Sequence[Sequence[float]] | np.ndarray,
    *,
    speed_m_s: float = 5.0,
    hold_s: Sequence[float] | None = None,
    rate_hz: float = 10.0,
    origin: GeodeticOrigin = DEFAULT_ORIGIN,
    name: str = "waypoints",
) -> Trajectory:
    """Straight legs between waypoints at constant speed, optionally holding at each.

    Parameters
    ----------
    waypoints_enu_m : array_like, shape (K, 3)
        East, north, up in metres about ``origin``; K >= 2.
    speed_m_s : float
        Ground speed on every leg, m/s.
    hold_s : sequence of float, optional
        Seconds to hover at each waypoint (length K); default no holds.
    rate_hz : float
        Sample rate, Hz.

    Returns
    -------
    Trajectory
        Sampled every ``1 / rate_hz`` s from t = 0 s to the end of the last leg.
    """
    wp = np.asarray(waypoints_enu_m, dtype=float)
    if wp.ndim != 2 or wp.shape[1] != 3 or len(wp) < 2:
        raise ValueError(f"waypoints_enu_m must have shape (K >= 2, 3), got {wp.shape}")
    holds = np.zeros(len(wp)) if hold_s is None else np.asarray(hold_s, dtype=float)
    leg_s = np.linalg.norm(np.diff(wp, axis=0), axis=1) / speed_m_s
    # knot times: arrive at waypoint k, leave it after its hold
    knots_t = [0.0]
    knots_p = [wp[0]]
    t = 0.0
    for k in range(len(wp)):
        if holds[k] > 0:
            t += holds[k]
            knots_t.append(t)
            knots_p.append(wp[k])
        if k < len(wp) - 1:
            t += leg_s[k]
            knots_t.append(t)
            knots_p.append(wp[k + 1])
    kt = np.asarray(knots_t)
    kp = np.asarray(knots_p)
    ts = _times(kt[-1], rate_hz)
    enu = np.column_stack([np.interp(ts, kt, kp[:, i]) for i in range(3)])
    return Trajectory(ts, enu, origin, name)


def straight_track(
    *,
    duration_s: float = 60.0,
    speed_m_s: float = 5.0,
    heading_deg: float = 30.0,
    climb_m_s: float = 0.0,
    alt_m: float = 20.0,
    rate_hz: float = 10.0,
    origin: GeodeticOrigin = DEFAULT_ORIGIN,
    name: str = "straight",
) -> Trajectory:
    """A straight line at constant speed.

    Parameters
    ----------
    duration_s : float
        Flight time, s.
    speed_m_s : float
        Horizontal speed, m/s.
    heading_deg : float
        Course, degrees clockwise from north.
    climb_m_s : float
        Vertical speed, m/s (positive up).
    alt_m : float
        Starting height above the origin, m.
    rate_hz : float
        Sample rate, Hz.
    """
    t = _times(duration_s, rate_hz)
    h = np.radians(heading_deg)
    enu = np.column_stack(
        [speed_m_s * t * np.sin(h), speed_m_s * t * np.cos(h), alt_m + climb_m_s * t]
    )
    return Trajectory(t, enu, origin, name)


def turning_track(
    *,
    duration_s: float = 60.0,
    speed_m_s: float = 5.0,
    turn_rate_deg_s: float = 6.0,
    climb_m_s: float = 0.2,
    alt_m: float = 20.0,
    rate_hz: float = 10.0,
    origin: GeodeticOrigin = DEFAULT_ORIGIN,
    name: str = "turning",
) -> Trajectory:
    """A constant-rate turn (a helix when ``climb_m_s`` is not zero).

    Parameters
    ----------
    duration_s : float
        Flight time, s.
    speed_m_s : float
        Horizontal speed, m/s.
    turn_rate_deg_s : float
        Heading change, degrees per second (positive: to the right).
    climb_m_s : float
        Vertical speed, m/s.
    alt_m : float
        Starting height above the origin, m.
    rate_hz : float
        Sample rate, Hz.
    """
    t = _times(duration_s, rate_hz)
    w = np.radians(turn_rate_deg_s)
    if w == 0:
        return straight_track(
            duration_s=duration_s, speed_m_s=speed_m_s, heading_deg=0.0, climb_m_s=climb_m_s,
            alt_m=alt_m, rate_hz=rate_hz, origin=origin, name=name,
        )
    r = speed_m_s / w
    heading = w * t  # starts northbound
    enu = np.column_stack(
        [r * (1 - np.cos(heading)), r * np.sin(heading), alt_m + climb_m_s * t]
    )
    return Trajectory(t, enu, origin, name)


def hover_track(
    *,
    hover_s: float = 20.0,
    leg_m: float = 100.0,
    speed_m_s: float = 5.0,
    alt_m: float = 20.0,
    rate_hz: float = 10.0,
    origin: GeodeticOrigin = DEFAULT_ORIGIN,
    name: str = "hover",
) -> Trajectory:
    """Fly east ``leg_m`` metres, hover ``hover_s`` seconds, fly north ``leg_m`` metres.

    The hover starts at ``leg_m / speed_m_s`` s and ends ``hover_s`` s later.
    """
    wp = [[0, 0, alt_m], [leg_m, 0, alt_m], [leg_m, leg_m, alt_m]]
    return waypoint_track(
        wp, speed_m_s=speed_m_s, hold_s=[0, hover_s, 0], rate_hz=rate_hz, origin=origin, name=name
    )


def noisy_recording(
    truth: Trajectory,
    *,
    gps_noise_m: float = 0.6,
    spike_fraction: float = 0.01,
    rng: np.random.Generator | int,
    spike_m: tuple[float, float] = (10.0, 30.0),
    drift_m: float = 0.3,
    drift_tau_s: float = 30.0,
) -> Trajectory:
    """What a position log of the ``truth`` flight looks like, sampled at the same times.

    Parameters
    ----------
    truth : Trajectory
        The noise-free flight.
    gps_noise_m : float
        Standard deviation of white position noise on each axis (east, north, up), m.
    spike_fraction : float
        Fraction of samples (0..1) replaced by single-sample spikes.
    rng : numpy.random.Generator or int
        Source of randomness (an int seeds a new generator).
    spike_m : (float, float)
        Spike size range, m: each spike is displaced this far in a random 3D direction.
    drift_m : float
        Standard deviation of the slowly wandering offset on each axis, m (GPS bias, wind).
    drift_tau_s : float
        Correlation time of that offset, s.

    Returns
    -------
    Trajectory
        Same times, origin and name as ``truth``; positions with the errors added.
    """
    rng = np.random.default_rng(rng)
    n = len(truth)
    noise = rng.normal(0.0, gps_noise_m, (n, 3))
    if drift_m > 0 and n > 1:
        # first-order Gauss-Markov offset: x_k = a x_{k-1} + w_k, stationary std drift_m
        dt = float(np.median(np.diff(truth.t_s)))
        a = float(np.exp(-dt / drift_tau_s))
        w = rng.normal(0.0, drift_m * np.sqrt(1 - a * a), (n, 3))
        w[0] = rng.normal(0.0, drift_m, 3)
        from scipy.signal import lfilter  # heavy: loaded on first use

        noise += lfilter([1.0], [1.0, -a], w, axis=0)
    n_spikes = round(spike_fraction * n)
    if n_spikes:
        where = rng.choice(n, size=min(n_spikes, n), replace=False)
        direction = rng.normal(size=(len(where), 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        size = rng.uniform(*spike_m, size=len(where))
        noise[where] += direction * size[:, None]
    return truth.replace(enu_m=truth.enu_m + noise)
