"""The one 4D trajectory type that flows through every stage, and its geodesy.

A :class:`Trajectory` is a vehicle's path as piecewise-linear motion: strictly increasing times
``t_s`` (seconds since that vehicle's departure, or on a plan's shared clock) and positions
``enu_m`` (east, north, up metres) in a local tangent frame whose :class:`GeodeticOrigin` travels
with it. Conversions to and from WGS84 are exact, closed form (:mod:`gcs.core.geodesy`, checked
against pymap3d), once at the edge; nothing in gcs uses flat-earth degree factors.

Before its first time a vehicle holds its first point, after its last time its last point: that
is how :meth:`Trajectory.position_at` answers and how conflict detection treats the ground.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from gcs.core.geodesy import LocalFrame, frame_at
from gcs.errors import TrajectoryError

#: Altitudes AMSL outside this range are taken as wrong units (mm, cm, feet*1000) or garbage.
ALT_RANGE_M = (-500.0, 12_000.0)


def _check_geodetic(lat_deg: np.ndarray, lon_deg: np.ndarray, alt_m: np.ndarray) -> None:
    for name, values, lo, hi in (
        ("lat_deg", lat_deg, -90.0, 90.0),
        ("lon_deg", lon_deg, -180.0, 180.0),
        ("alt_m", alt_m, *ALT_RANGE_M),
    ):
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise TrajectoryError(f"{name} is not a finite number at point {i}: {values[i]!r}")
        out = (values < lo) | (values > hi)
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise TrajectoryError(
                f"{name} = {values[i]:g} at point {i} is outside [{lo:g}, {hi:g}]"
                + (" (altitude must be metres AMSL)" if name == "alt_m" else "")
            )


@dataclass(frozen=True)
class GeodeticOrigin:
    """WGS84 origin of a local ENU frame.

    Parameters
    ----------
    lat_deg : float
        Geodetic latitude, degrees, in [-90, 90].
    lon_deg : float
        Longitude, degrees, in [-180, 180].
    alt_m : float
        Ellipsoidal-or-AMSL altitude in metres, the same datum as the tracks using it
        (gcs carries AMSL throughout and never mixes datums).
    """

    lat_deg: float
    lon_deg: float
    alt_m: float

    def __post_init__(self) -> None:
        vals = [float(v) for v in (self.lat_deg, self.lon_deg, self.alt_m)]
        _check_geodetic(*(np.array([v]) for v in vals))
        for field, v in zip(("lat_deg", "lon_deg", "alt_m"), vals, strict=True):
            object.__setattr__(self, field, v)

    @property
    def frame(self) -> LocalFrame:
        """The ENU tangent frame at this origin (built once per origin)."""
        return frame_at(self.lat_deg, self.lon_deg, self.alt_m)


def geodetic_to_enu(lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike, alt_m: npt.ArrayLike,
                    origin: GeodeticOrigin) -> np.ndarray:
    """WGS84 latitude/longitude/altitude to local ENU metres about ``origin``.

    Parameters
    ----------
    lat_deg, lon_deg : float or array_like
        Degrees.
    alt_m : float or array_like
        Metres, same datum as ``origin.alt_m``.
    origin : GeodeticOrigin

    Returns
    -------
    numpy.ndarray
        Shape ``(..., 3)``: east, north, up in metres.
    """
    e, n, u = origin.frame.to_enu(np.asarray(lat_deg, float), np.asarray(lon_deg, float),
                                  np.asarray(alt_m, float))
    return np.stack(np.broadcast_arrays(e, n, u), axis=-1).astype(float)


def enu_to_geodetic(enu_m: npt.ArrayLike,
                    origin: GeodeticOrigin) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Local ENU metres about ``origin`` to WGS84.

    Parameters
    ----------
    enu_m : array_like
        Shape ``(..., 3)``: east, north, up in metres.
    origin : GeodeticOrigin

    Returns
    -------
    lat_deg, lon_deg, alt_m : numpy.ndarray
        Degrees, degrees, metres (datum of ``origin.alt_m``), each of shape ``enu_m.shape[:-1]``.
    """
    enu = np.asarray(enu_m, dtype=float)
    lat, lon, alt = origin.frame.to_geodetic(enu[..., 0], enu[..., 1], enu[..., 2])
    return np.asarray(lat, float), np.asarray(lon, float), np.asarray(alt, float)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)  # always a private copy
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """A vehicle's 4D path: piecewise-linear between timed points in a local ENU frame.

    Parameters
    ----------
    t_s : array_like, shape (N,)
        Strictly increasing times, seconds. N >= 1.
    enu_m : array_like, shape (N, 3)
        East, north, up positions in metres about ``origin``.
    origin : GeodeticOrigin
        WGS84 origin of the ENU frame.
    name : str
        Vehicle name, used for file names and messages.

    The arrays are copied and made read-only: no stage can change another's data.
    """

    t_s: np.ndarray
    enu_m: np.ndarray
    origin: GeodeticOrigin
    name: str = "vehicle"

    def __post_init__(self) -> None:
        t = _frozen(self.t_s)
        p = _frozen(self.enu_m)
        if t.ndim != 1 or t.size < 1:
            raise TrajectoryError(f"t_s must be a non-empty 1-D array, got {t.shape}",
                                  vehicle=self.name)
        if p.shape != (t.size, 3):
            raise TrajectoryError(f"enu_m must have shape ({t.size}, 3), got {p.shape}",
                                  vehicle=self.name)
        if not np.isfinite(t).all():
            i = int(np.flatnonzero(~np.isfinite(t))[0])
            raise TrajectoryError(f"t_s is not finite at point {i}", vehicle=self.name)
        if not np.isfinite(p).all():
            i = int(np.flatnonzero(~np.isfinite(p).all(axis=1))[0])
            raise TrajectoryError(f"position is not finite at point {i}", vehicle=self.name)
        dt = np.diff(t)
        if (dt <= 0).any():
            i = int(np.flatnonzero(dt <= 0)[0]) + 1
            how = "repeats" if dt[i - 1] == 0 else "goes backwards"
            raise TrajectoryError(f"time {how} at point {i} ({t[i]:g} s after {t[i - 1]:g} s)",
                                  vehicle=self.name)
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "enu_m", p)

    # construction ---------------------------------------------------------------------------

    @classmethod
    def from_geodetic(
        cls,
        t_s: npt.ArrayLike,
        lat_deg: npt.ArrayLike,
        lon_deg: npt.ArrayLike,
        alt_m: npt.ArrayLike,
        *,
        name: str = "vehicle",
        origin: GeodeticOrigin | None = None,
    ) -> Trajectory:
        """Build from WGS84 samples (degrees, degrees, metres AMSL) at times ``t_s`` (s).

        ``origin`` defaults to the first sample.
        """
        lat = np.atleast_1d(np.asarray(lat_deg, dtype=float))
        lon = np.atleast_1d(np.asarray(lon_deg, dtype=float))
        alt = np.atleast_1d(np.asarray(alt_m, dtype=float))
        if not (lat.shape == lon.shape == alt.shape) or lat.ndim != 1:
            raise TrajectoryError("lat/lon/alt must be 1-D arrays of equal length", vehicle=name)
        if lat.size == 0:
            raise TrajectoryError("no samples", vehicle=name)
        try:
            _check_geodetic(lat, lon, alt)
        except TrajectoryError as e:
            raise TrajectoryError(e.problem, vehicle=name) from None
        if origin is None:
            origin = GeodeticOrigin(lat[0], lon[0], alt[0])
        enu_m = geodetic_to_enu(lat, lon, alt, origin)
        return cls(np.asarray(t_s, dtype=float), enu_m, origin, name)

    def replace(self, **changes: Any) -> Trajectory:
        """A new trajectory with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # views -----------------------------------------------------------------------------------

    def __len__(self) -> int:
        return int(self.t_s.size)

    def __repr__(self) -> str:
        return (
            f"Trajectory({self.name!r}, {len(self)} points, "
            f"t={self.start_s:g}..{self.end_s:g} s)"
        )

    @property
    def start_s(self) -> float:
        return float(self.t_s[0])

    @property
    def end_s(self) -> float:
        return float(self.t_s[-1])

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def geodetic(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(lat_deg, lon_deg, alt_m)`` arrays of the points."""
        return enu_to_geodetic(self.enu_m, self.origin)

    def in_frame(self, origin: GeodeticOrigin) -> Trajectory:
        """The same path expressed about another origin (exact WGS84 round trip)."""
        if origin == self.origin:
            return self
        lat, lon, alt = self.geodetic()
        return Trajectory(self.t_s, geodetic_to_enu(lat, lon, alt, origin), origin, self.name)

    def position_at(self, t_s: npt.ArrayLike) -> np.ndarray:
        """Position (m, ENU) at time(s) ``t_s`` (s), holding the end points outside the track.

        Returns shape ``(3,)`` for a scalar time and ``(M, 3)`` for M times.
        """
        t = np.asarray(t_s, dtype=float)
        out = np.stack([np.interp(t, self.t_s, self.enu_m[:, k]) for k in range(3)], axis=-1)
        return out

    def segment_velocity_m_s(self) -> np.ndarray:
        """Velocity (m/s, ENU) of each of the ``N - 1`` segments, shape ``(N - 1, 3)``."""
        return np.diff(self.enu_m, axis=0) / np.diff(self.t_s)[:, None]

    def shifted(self, dt_s: float) -> Trajectory:
        """The same path ``dt_s`` seconds later."""
        return self.replace(t_s=self.t_s + float(dt_s))


def common_origin(
    trajectories: Iterable[Trajectory], origin: GeodeticOrigin | None = None
) -> list[Trajectory]:
    """Express all trajectories in one frame (default: the first one's origin)."""
    tracks: Sequence[Trajectory] = list(trajectories)
    if not tracks:
        return []
    ref = origin if origin is not None else tracks[0].origin
    return [tr.in_frame(ref) for tr in tracks]
