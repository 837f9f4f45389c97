"""The trajectory type: invariants, geodesy round trips, interpolation."""

import numpy as np
import pytest

from gcs.core.trajectory import (
    GeodeticOrigin,
    Trajectory,
    common_origin,
    enu_to_geodetic,
    geodetic_to_enu,
)
from gcs.errors import TrajectoryError

ORIGIN = GeodeticOrigin(47.397742, 8.545594, 488.0)


@pytest.mark.parametrize(
    "enu",
    [np.array([10.0, -20.0, 5.0]), np.random.default_rng(1).uniform(-2000, 2000, (50, 3))],
)
def test_enu_geodetic_round_trip_scalar_and_array(enu):
    lat, lon, alt = enu_to_geodetic(enu, ORIGIN)
    back = geodetic_to_enu(lat, lon, alt, ORIGIN)
    assert back.shape == enu.shape
    np.testing.assert_allclose(back, enu, atol=1e-6)


def test_one_microdegree_of_latitude_is_about_eleven_centimetres():
    enu = geodetic_to_enu(ORIGIN.lat_deg + 1e-6, ORIGIN.lon_deg, ORIGIN.alt_m, ORIGIN)
    assert enu[1] == pytest.approx(0.1112, abs=2e-4)
    assert abs(enu[0]) < 1e-9


def test_from_geodetic_uses_first_point_as_origin_and_round_trips():
    lat = ORIGIN.lat_deg + np.array([0, 1e-4, 2e-4])
    lon = ORIGIN.lon_deg + np.array([0, 0, 1e-4])
    alt = np.array([488.0, 498.0, 508.0])
    tr = Trajectory.from_geodetic([0, 1, 2], lat, lon, alt, name="a")
    assert tr.origin == GeodeticOrigin(lat[0], lon[0], alt[0])
    np.testing.assert_allclose(tr.enu_m[0], 0, atol=1e-9)
    la, lo, al = tr.geodetic()
    np.testing.assert_allclose(la, lat, atol=1e-10)
    np.testing.assert_allclose(lo, lon, atol=1e-10)
    np.testing.assert_allclose(al, alt, atol=1e-6)


def test_arrays_are_private_and_read_only():
    t = np.array([0.0, 1.0])
    p = np.zeros((2, 3))
    tr = Trajectory(t, p, ORIGIN)
    t[1] = 5.0
    assert tr.t_s[1] == 1.0
    with pytest.raises(ValueError):
        tr.enu_m[0, 0] = 1.0


@pytest.mark.parametrize(
    ("t", "message"),
    [([0, 1, 1], "repeats at point 2"), ([0, 2, 1], "backwards at point 2"),
     ([0, np.nan, 2], "not finite")],
)
def test_time_must_increase_strictly(t, message):
    with pytest.raises(TrajectoryError, match=message):
        Trajectory(t, np.zeros((3, 3)), ORIGIN, "x")


def test_bad_geodetic_values_are_named():
    with pytest.raises(TrajectoryError, match="lat_deg = 91 at point 1"):
        Trajectory.from_geodetic([0, 1], [45, 91], [8, 8], [400, 400])
    with pytest.raises(TrajectoryError, match=r"alt_m .* metres AMSL"):
        Trajectory.from_geodetic([0, 1], [45, 45], [8, 8], [400, 400_000])
    with pytest.raises(TrajectoryError, match="shape"):
        Trajectory([0, 1], np.zeros((3, 3)), ORIGIN)


def test_position_at_interpolates_and_holds_ends():
    tr = Trajectory([10, 20], [[0, 0, 0], [10, 20, 30]], ORIGIN)
    np.testing.assert_allclose(tr.position_at(15), [5, 10, 15])
    np.testing.assert_allclose(tr.position_at([0, 25]), [[0, 0, 0], [10, 20, 30]])
    np.testing.assert_allclose(tr.segment_velocity_m_s(), [[1, 2, 3]])
    assert tr.shifted(5).start_s == 15


def test_common_origin_keeps_geodetic_positions():
    a = Trajectory([0, 1], [[0, 0, 0], [1, 1, 1]], ORIGIN, "a")
    other = GeodeticOrigin(47.398, 8.546, 480.0)
    b = Trajectory([0, 1], [[5, 5, 5], [6, 6, 6]], other, "b")
    a2, b2 = common_origin([a, b])
    assert a2 is a and b2.origin == ORIGIN
    np.testing.assert_allclose(np.column_stack(b2.geodetic()), np.column_stack(b.geodetic()),
                               atol=1e-9)
