"""Track builders shared by the tests: one origin, a few flight shapes, files to read them from.

Use these instead of building ``Trajectory`` objects by hand in each test folder::

    from tests.tracks import ORIGIN, flight, track, write_csv

- :func:`track` -- from ``(t_s, east_m, north_m, up_m)`` rows;
- :func:`flight` -- a vehicle that takes off from its pad, flies waypoints and lands;
- :func:`write_csv` -- a track CSV (what ``gcs record`` writes) of a track, for CLI tests;
- :func:`pad_fleet` -- noisy recordings of a fleet taking off from pads close together.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gcs.core.limits import TAKEOFF_ALT_M
from gcs.core.trackcsv import write_track_csv
from gcs.core.trajectory import GeodeticOrigin, Trajectory

#: Where every test flight is, unless it says otherwise (PX4 SITL's default home).
ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


def track(points, name: str = "v", origin: GeodeticOrigin = ORIGIN) -> Trajectory:
    """Trajectory from ``(t_s, east_m, north_m, up_m)`` rows."""
    a = np.asarray(points, dtype=float)
    return Trajectory(a[:, 0], a[:, 1:], origin, name)


def flight(waypoints_enu_m: Sequence[Sequence[float]], name: str = "v", *,
           pad_enu_m: Sequence[float] | None = None, speed_m_s: float = 5.0,
           climb_m_s: float = 2.0, rate_hz: float = 0.0, start_s: float = 0.0,
           origin: GeodeticOrigin = ORIGIN) -> Trajectory:
    """A flight from the ground to the ground: take off on the pad, fly the waypoints, land.

    Parameters
    ----------
    waypoints_enu_m : sequence of (east, north, up), metres
        Flown at ``speed_m_s``; the first is reached by climbing from the pad below it (or
        ``pad_enu_m``) and the last is left by descending to the ground below it.
    pad_enu_m : (east, north, up), optional
        Where the vehicle stands before takeoff; default under the first waypoint.
    speed_m_s, climb_m_s : float
        Horizontal and vertical speed, m/s.
    rate_hz : float
        0: one point per corner; else points resampled at this rate (a "recording").
    start_s : float
        Time of the takeoff, s.
    """
    wps = np.asarray(waypoints_enu_m, dtype=float).reshape(-1, 3)
    pad = np.asarray(pad_enu_m if pad_enu_m is not None else (*wps[0, :2], 0.0), dtype=float)
    land = np.array([*wps[-1, :2], pad[2]])
    pts = np.vstack([pad, wps, land])
    legs = np.diff(pts, axis=0)
    dur = np.maximum(np.hypot(legs[:, 0], legs[:, 1]) / speed_m_s, np.abs(legs[:, 2]) / climb_m_s)
    t = start_s + np.concatenate([[0.0], np.cumsum(np.maximum(dur, 0.1))])
    tr = Trajectory(t, pts, origin, name)
    if rate_hz > 0:
        ts = np.arange(t[0], t[-1], 1.0 / rate_hz)
        tr = Trajectory(ts, tr.position_at(ts), origin, name)
    return tr


def cruise(name: str = "v", *, length_m: float = 60.0, alt_m: float = 2 * TAKEOFF_ALT_M,
           heading: str = "east", **kw) -> Trajectory:
    """A straight :func:`flight` of ``length_m`` at ``alt_m`` towards ``heading``."""
    direction = {"east": (1, 0), "north": (0, 1), "west": (-1, 0), "south": (0, -1)}[heading]
    start = np.array(kw.pop("pad_enu_m", (0.0, 0.0, 0.0)), dtype=float)
    end = start[:2] + np.array(direction) * length_m
    return flight([(*start[:2], alt_m), (*end, alt_m)], name, pad_enu_m=start, **kw)


def write_csv(folder: Path, tr: Trajectory, name: str | None = None) -> Path:
    """``folder/NAME.csv`` (t_s,lat_deg,lon_deg,alt_m) holding ``tr``."""
    return write_track_csv(Path(folder) / f"{name or tr.name}.csv", tr)


def pad_fleet(n: int, rng: np.random.Generator, *, pad_spacing_m: float = 8.0,
              rate_hz: float = 10.0) -> list[Trajectory]:
    """Noisy 10 Hz recordings (GPS noise, drift, spikes) of ``n`` vehicles named ``d00``, ...
    on a grid of pads ``pad_spacing_m`` apart, as pilots fly them: each waits on its pad,
    climbs, moves sideways before it is up, may hover, flies to a landing spot of its own (a
    10 m grid around the pads) and descends."""
    from gcs.record.synthetic import noisy_recording

    side = int(np.ceil(np.sqrt(n)))
    cells = np.array([(i, j) for i in range(-side, 2 * side) for j in range(-side, 2 * side)])
    dests = cells[rng.permutation(len(cells))[:n]] * 10.0 + 4.0
    out = []
    for k in range(n):
        pad = np.array([(k % side) * pad_spacing_m, (k // side) * pad_spacing_m, 0.0])
        alt, wait, climb = rng.uniform(8, 30), rng.uniform(0, 20), rng.uniform(1.0, 3.0)
        sideways_from = rng.uniform(0.2, 1.0) * alt
        speed = rng.uniform(3, 10)
        kt = [0.0, wait, wait + sideways_from / climb]
        kp = [pad, pad, np.array([*pad[:2], sideways_from])]
        mid = pad[:2] + 0.3 * (dests[k] - pad[:2])
        t = kt[-1] + max(float(np.linalg.norm(mid - pad[:2])) / speed,
                         (alt - sideways_from) / climb)
        kt.append(t)
        kp.append(np.array([*mid, alt]))
        if rng.uniform() < 0.5:
            t += rng.uniform(2, 15)
            kt.append(t)
            kp.append(np.array([*mid, alt]))
        t += float(np.linalg.norm(dests[k] - mid)) / speed
        kt.append(t)
        kp.append(np.array([*dests[k], alt]))
        t += alt / rng.uniform(0.7, 1.5)
        kt.append(t)
        kp.append(np.array([*dests[k], 0.0]))
        t += rng.uniform(0, 5)
        kt.append(t)
        kp.append(np.array([*dests[k], 0.0]))
        ts = np.arange(0.0, t, 1.0 / rate_hz)
        knots = np.array(kp)
        enu = np.column_stack([np.interp(ts, kt, knots[:, i]) for i in range(3)])
        out.append(noisy_recording(Trajectory(ts, enu, ORIGIN, f"d{k:02d}"), rng=rng,
                                   gps_noise_m=0.3, spike_fraction=0.005))
    return out


def write_plan_on(folder: Path, homes: Sequence[Sequence[float]],
                  names: Sequence[str] | None = None) -> Path:
    """A real plan folder (``gcs plan``'s writer) whose vehicles take off from ``homes``
    ((lat_deg, lon_deg, alt_m AMSL) each): a climb to 8 m, 20 m east, a landing."""
    from gcs.core.limits import Margins
    from gcs.core.trajectory import geodetic_to_enu
    from gcs.deconflict import plan
    from gcs.export import write_plan_dir

    origin = GeodeticOrigin(*homes[0])
    names = names or [f"v{i}" for i in range(len(homes))]
    tracks = []
    for name, home in zip(names, homes, strict=True):
        pad = geodetic_to_enu(*home, origin)
        legs = pad + np.array([(0, 0, 0), (0, 0, 8), (20, 0, 8), (20, 0, 0)])
        tracks.append(Trajectory(np.array([0.0, 4.0, 12.0, 16.0]), legs, origin, name))
    write_plan_dir(folder, plan(tracks), margins=Margins(2.0, 1.0), timing_tolerance_s=1.0)
    return Path(folder)
