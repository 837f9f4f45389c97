"""Closed-form WGS84 <-> ENU against pymap3d (the reference), scalars and arrays."""

import numpy as np
import pymap3d
import pytest

from gcs.core.geodesy import ecef_to_geodetic, frame_at, geodetic_to_ecef

ORIGINS = [(47.397742, 8.545594, 488.0), (-33.9, 151.2, 5.0), (0.0, -179.99, 0.0),
           (89.99, 45.0, 2500.0), (-60.0, 0.0, -50.0)]


@pytest.mark.parametrize("origin", ORIGINS)
def test_enu_to_geodetic_and_back_agrees_with_pymap3d_to_micrometres(origin):
    rng = np.random.default_rng(1)
    e, n = rng.uniform(-5000, 5000, (2, 2000))  # the few km a simulated fleet spans
    u = rng.uniform(-100, 1500, 2000)
    f = frame_at(*origin)
    lat, lon, alt = f.to_geodetic(e, n, u)
    ref = pymap3d.enu2geodetic(e, n, u, *origin)
    # degrees of latitude / longitude as metres on the ground
    m_per_deg = 111_320.0
    assert np.abs(lat - ref[0]).max() * m_per_deg < 1e-6
    assert np.abs((lon - ref[1] + 180) % 360 - 180).max() * m_per_deg < 1e-6
    assert np.abs(alt - ref[2]).max() < 1e-6
    back = f.to_enu(lat, lon, alt)
    for got, want in zip(back, (e, n, u), strict=True):
        assert np.abs(got - want).max() < 1e-6
    ref_enu = pymap3d.geodetic2enu(ref[0], ref[1], ref[2], *origin)
    for got, want in zip(f.to_enu(*ref), ref_enu, strict=True):
        assert np.abs(got - want).max() < 1e-6


def test_scalars_in_scalars_out_and_broadcast():
    f = frame_at(47.397742, 8.545594, 488.0)
    lat, lon, alt = f.to_geodetic(100.0, 200.0, 30.0)
    assert np.ndim(lat) == 0 and isinstance(float(lat), float)
    ref = pymap3d.enu2geodetic(100.0, 200.0, 30.0, 47.397742, 8.545594, 488.0)
    assert (lat, lon, alt) == pytest.approx(ref, abs=1e-8)
    e, n, u = f.to_enu([47.3978, 47.3979], 8.5456, 488.0)  # lists and broadcasting
    assert np.shape(n) == (2,)
    assert np.shape(e) == (2,) and np.shape(u) == (2,)
    assert f.to_enu(47.397742, 8.545594, 488.0) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)


def test_ecef_round_trip_at_heights_and_latitudes():
    lat = np.linspace(-89.999, 89.999, 301)
    lon = np.linspace(-180, 180, 301)
    alt = np.linspace(-400, 12_000, 301)
    back = ecef_to_geodetic(*geodetic_to_ecef(lat, lon, alt))
    np.testing.assert_allclose(back[0], lat, atol=1e-10)
    np.testing.assert_allclose((back[1] - lon + 180) % 360 - 180, 0, atol=1e-9)
    np.testing.assert_allclose(back[2], alt, atol=1e-6)
    ref = pymap3d.geodetic2ecef(lat, lon, alt)
    for got, want in zip(geodetic_to_ecef(lat, lon, alt), ref, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-6)


def test_frames_are_built_once_per_origin():
    assert frame_at(1.0, 2.0, 3.0) is frame_at(1.0, 2.0, 3.0)


def test_frame_to_frame_through_ecef_equals_the_geodetic_round_trip():
    a, b = frame_at(47.3977, 8.5456, 488.0), frame_at(47.4012, 8.5401, 520.0)
    rng = np.random.default_rng(3)
    e, n, u = rng.uniform(-3000, 3000, (3, 500))
    direct = b.from_ecef(*a.to_ecef(e, n, u))
    via = b.to_enu(*a.to_geodetic(e, n, u))
    ref = pymap3d.geodetic2enu(*pymap3d.enu2geodetic(e, n, u, 47.3977, 8.5456, 488.0),
                               47.4012, 8.5401, 520.0)
    for d, v, r in zip(direct, via, ref, strict=True):
        assert np.abs(d - v).max() < 1e-6 and np.abs(d - r).max() < 1e-6
