"""WGS84 <-> local ENU in closed form, scalars or arrays: the geodesy every stage uses.

A :class:`LocalFrame` is the east-north-up tangent frame at a geodetic origin. Going to it is
exact and cheap (geodetic -> ECEF -> a fixed rotation); coming back is the same rotation and
Heikkinen's closed-form ECEF -> geodetic (no iteration), exact to well under a micrometre
near the Earth's surface. Every function takes floats or numpy arrays (broadcast together) and
returns the same; units are in the names (degrees, metres).

Why not pymap3d here: its scalar ``enu2geodetic`` iterates in numpy and costs ~0.5 ms a call,
which the simulator and the flight loop pay per vehicle per step (it was most of an in-process
flight's CPU); these functions cost a few microseconds on scalars and agree with pymap3d to
micrometres (tests/core/test_geodesy.py checks the round trip against it). Pure, no I/O.
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

#: WGS84 semi-major axis, m.
A_M = 6378137.0
#: WGS84 flattening.
F = 1.0 / 298.257223563
#: Semi-minor axis, m.
B_M = A_M * (1.0 - F)
#: First eccentricity squared.
E2 = F * (2.0 - F)
#: Second eccentricity squared.
EP2 = E2 / (1.0 - E2)


def _num(v: npt.ArrayLike):
    """Floats and arrays as they are (numpy scalars stay fast); anything else as an array."""
    return v if isinstance(v, float | np.ndarray) else np.asarray(v, float)


def geodetic_to_ecef(lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike,
                     alt_m: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """WGS84 latitude, longitude (degrees) and ellipsoidal height (m) to ECEF x, y, z (m)."""
    lat, lon, alt = np.radians(_num(lat_deg)), np.radians(_num(lon_deg)), _num(alt_m)
    slat, clat = np.sin(lat), np.cos(lat)
    n = A_M / np.sqrt(1.0 - E2 * slat * slat)
    r = (n + alt) * clat
    return r * np.cos(lon), r * np.sin(lon), (n * (1.0 - E2) + alt) * slat


def ecef_to_geodetic(x_m: npt.ArrayLike, y_m: npt.ArrayLike,
                     z_m: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ECEF x, y, z (m) to WGS84 latitude, longitude (degrees) and height (m).

    Heikkinen (1982), closed form; valid away from the Earth's centre (any height a vehicle
    flies at), the poles included.
    """
    x, y, z = _num(x_m), _num(y_m), _num(z_m)
    p2 = x * x + y * y
    p = np.sqrt(p2)
    z2 = z * z
    f = 54.0 * B_M * B_M * z2
    g = p2 + (1.0 - E2) * z2 - E2 * (A_M * A_M - B_M * B_M)
    c = E2 * E2 * f * p2 / (g * g * g)
    s = np.cbrt(1.0 + c + np.sqrt(c * c + 2.0 * c))
    k = s + 1.0 + 1.0 / s
    pp = f / (3.0 * k * k * g * g)
    q = np.sqrt(1.0 + 2.0 * E2 * E2 * pp)
    r0 = (-pp * E2 * p / (1.0 + q)
          + np.sqrt(0.5 * A_M * A_M * (1.0 + 1.0 / q) - pp * (1.0 - E2) * z2 / (q * (1.0 + q))
                    - 0.5 * pp * p2))
    t = p - E2 * r0
    u = np.sqrt(t * t + z2)
    v = np.sqrt(t * t + (1.0 - E2) * z2)
    z0 = B_M * B_M * z / (A_M * v)
    alt = u * (1.0 - B_M * B_M / (A_M * v))
    lat = np.degrees(np.arctan2(z + EP2 * z0, p))
    lon = np.degrees(np.arctan2(y, x))
    return lat, lon, alt


class LocalFrame:
    """The ENU tangent frame at a geodetic origin (degrees, degrees, metres).

    Build it once per origin (:func:`frame_at` caches them); its methods take scalars or
    arrays. Between two frames go through ECEF (``b.from_ecef(*a.to_ecef(e, n, u))``): exact,
    no geodetic step.
    """

    __slots__ = ("_rot", "_x0", "_y0", "_z0", "alt_m", "lat_deg", "lon_deg")

    def __init__(self, lat_deg: float, lon_deg: float, alt_m: float):
        self.lat_deg, self.lon_deg, self.alt_m = float(lat_deg), float(lon_deg), float(alt_m)
        x0, y0, z0 = geodetic_to_ecef(self.lat_deg, self.lon_deg, self.alt_m)
        self._x0, self._y0, self._z0 = float(x0), float(y0), float(z0)
        lat, lon = np.radians(self.lat_deg), np.radians(self.lon_deg)
        sl, cl, so, co = np.sin(lat), np.cos(lat), np.sin(lon), np.cos(lon)
        # rows: east, north, up in ECEF
        self._rot = ((float(-so), float(co), 0.0),
                     (float(-sl * co), float(-sl * so), float(cl)),
                     (float(cl * co), float(cl * so), float(sl)))

    def to_enu(self, lat_deg: npt.ArrayLike, lon_deg: npt.ArrayLike,
               alt_m: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Geodetic (degrees, degrees, metres) to east, north, up metres in this frame."""
        return self.from_ecef(*geodetic_to_ecef(lat_deg, lon_deg, alt_m))

    def to_geodetic(self, east_m: npt.ArrayLike, north_m: npt.ArrayLike,
                    up_m: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """East, north, up metres in this frame to geodetic (degrees, degrees, metres)."""
        return ecef_to_geodetic(*self.to_ecef(east_m, north_m, up_m))

    def from_ecef(self, x_m: npt.ArrayLike, y_m: npt.ArrayLike,
                  z_m: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ECEF metres to east, north, up metres in this frame."""
        dx, dy, dz = _num(x_m) - self._x0, _num(y_m) - self._y0, _num(z_m) - self._z0
        (ex, ey, _), (nx, ny, nz), (ux, uy, uz) = self._rot
        return ex * dx + ey * dy, nx * dx + ny * dy + nz * dz, ux * dx + uy * dy + uz * dz

    def to_ecef(self, east_m: npt.ArrayLike, north_m: npt.ArrayLike,
                up_m: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """East, north, up metres in this frame to ECEF metres (exact: a rotation)."""
        (ex, ey, _), (nx, ny, nz), (ux, uy, uz) = self._rot
        e, n, u = _num(east_m), _num(north_m), _num(up_m)
        x = self._x0 + ex * e + nx * n + ux * u  # the rotation's transpose
        y = self._y0 + ey * e + ny * n + uy * u
        z = self._z0 + nz * n + uz * u
        return x, y, z


@functools.lru_cache(maxsize=256)
def frame_at(lat_deg: float, lon_deg: float, alt_m: float) -> LocalFrame:
    """The :class:`LocalFrame` at an origin, built once (a fleet uses a handful of origins)."""
    return LocalFrame(lat_deg, lon_deg, alt_m)
