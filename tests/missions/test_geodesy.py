"""Geodesy against independent truths: Karney's geodesics (geographiclib) on WGS 84 and
the ellipsoid's radii of curvature written out from first principles."""

from __future__ import annotations

import math

import numpy as np
import pymap3d
import pytest
from geographiclib.geodesic import Geodesic

from missions.geodesy import GeoOrigin, geodetic_to_ned, ned_to_geodetic
from models.vehicle import ModelError

WGS84 = Geodesic.WGS84
A_M = 6_378_137.0
E2 = 6.69437999014e-3


def radii_of_curvature(latitude_deg: float) -> tuple[float, float]:
    """Meridian ``M`` and prime-vertical ``N`` radii of WGS 84 (m)."""
    s2 = math.sin(math.radians(latitude_deg)) ** 2
    return A_M * (1 - E2) / (1 - E2 * s2) ** 1.5, A_M / math.sqrt(1 - E2 * s2)


def destination(origin: GeoOrigin, azimuth_deg: float, distance_m: float) -> tuple[float, float]:
    g = WGS84.Direct(origin.latitude_deg, origin.longitude_deg, azimuth_deg, distance_m)
    return g["lat2"], g["lon2"]


ORIGINS = [
    GeoOrigin(0.0, 10.0),
    GeoOrigin(45.0, -70.0),
    GeoOrigin(-62.0, 179.9),
    GeoOrigin(80.0, 5.0),
]


@pytest.mark.parametrize("origin", ORIGINS, ids=lambda o: f"lat{o.latitude_deg:g}")
def test_round_trip_to_a_millimetre_over_10_km(origin: GeoOrigin) -> None:
    rng = np.random.default_rng(7)
    azimuths = rng.uniform(-180, 180, 40)
    distances = rng.uniform(0, 10_000, 40)
    points = [destination(origin, a, s) for a, s in zip(azimuths, distances, strict=True)]
    lat, lon = np.array(points).T
    depth = rng.uniform(0, 500, 40)
    ned = geodetic_to_ned(lat, lon, depth, origin)
    back = ned_to_geodetic(ned, origin)
    errors = [
        WGS84.Inverse(la, lo, b[0], b[1])["s12"] for la, lo, b in zip(lat, lon, back, strict=True)
    ]
    # the issue asks for 1 mm; measured under 2e-9 m (pymap3d's closed forms, 3 fixed-point steps)
    assert max(errors) < 2e-8
    assert np.array_equal(back[:, 2], depth)  # depth is carried, not converted
    # and the other way round, NED -> geodetic -> NED
    again = geodetic_to_ned(back[:, 0], back[:, 1], back[:, 2], origin)
    assert np.max(np.abs(again - ned)) < 1e-6


@pytest.mark.parametrize("latitude_deg", [0.0, 45.0, 80.0])
@pytest.mark.parametrize("azimuth_deg", [0.0, 90.0])
def test_tangent_plane_is_off_by_millimetres_at_10_km(
    latitude_deg: float, azimuth_deg: float
) -> None:
    origin = GeoOrigin(latitude_deg, 10.0)
    lat, lon = destination(origin, azimuth_deg, 10_000.0)
    north, east, _ = geodetic_to_ned(lat, lon, 0.0, origin)[0]
    shortfall = 10_000.0 - math.hypot(north, east)
    # the projection onto the plane shortens an arc s by s - R sin(s / R) ~ s^3 / (6 R^2),
    # with R the normal section's radius (Euler: 1/R = cos^2 a / M + sin^2 a / N)
    m, n = radii_of_curvature(latitude_deg)
    a = math.radians(azimuth_deg)
    r = 1.0 / (math.cos(a) ** 2 / m + math.sin(a) ** 2 / n)
    assert shortfall == pytest.approx(1e12 / (6 * r**2), rel=0.02)  # measured 4.07 to 4.15 mm
    assert 3e-3 < shortfall < 5e-3


def test_spherical_shortcuts_are_off_by_metres_to_tens_of_metres_at_10_km() -> None:
    errors = []
    for latitude_deg in (0.0, 45.0, 80.0):
        origin = GeoOrigin(latitude_deg, 10.0)
        for azimuth_deg in (0.0, 90.0):
            lat, lon = destination(origin, azimuth_deg, 10_000.0)
            north, east, _ = geodetic_to_ned(lat, lon, 0.0, origin)[0]
            r = 6_371_008.8  # the mean radius that spherical shortcuts use
            n_sphere = math.radians(lat - latitude_deg) * r
            e_sphere = math.radians(lon - 10.0) * r * math.cos(math.radians(latitude_deg))
            errors.append(math.hypot(n_sphere - north, e_sphere - east))
    # measured 5.6, 11.2, 29.0, 41.7, 56.1, 62.3 m: the ellipsoid's radii span 6335-6400 km
    assert 4.0 < min(errors) and max(errors) < 70.0 and max(errors) > 50.0


def test_constant_depth_falls_below_the_tangent_plane_by_the_curvature_drop() -> None:
    origin = GeoOrigin(45.0, -70.0)
    lat, lon = destination(origin, 0.0, 10_000.0)
    depth = 10.0
    # the service's NED: depth is carried as given, whatever the distance
    assert geodetic_to_ned(lat, lon, depth, origin)[0, 2] == depth
    # the true tangent-plane coordinate of that point (ellipsoidal height -depth)
    _, _, down = pymap3d.geodetic2ned(lat, lon, -depth, 45.0, -70.0, 0.0)
    m, _ = radii_of_curvature(45.0)
    drop = 10_000.0**2 / (2 * m)
    assert down - depth == pytest.approx(drop, rel=1e-3)  # measured 7.853 m
    assert 7.8 < down - depth < 7.9


def test_a_vertical_dive_keeps_north_and_east() -> None:
    origin = GeoOrigin(45.0, -70.0)
    lat, lon = destination(origin, 30.0, 8_000.0)
    ned = geodetic_to_ned([lat, lat], [lon, lon], [0.0, 3000.0], origin)
    assert np.array_equal(ned[0, :2], ned[1, :2])


def test_known_arc_and_the_antimeridian() -> None:
    # one degree of latitude at 45 deg is 111 132 m along the meridian; the plane point
    # 111 km out lies 5.6 m short of it (s^3 / 6 R^2), 5e-5 deg
    lat, lon, _ = ned_to_geodetic([[111_132.0, 0.0, 0.0]], GeoOrigin(45.0, 10.0))[0]
    assert lat == pytest.approx(46.0, abs=1e-4) and lon == pytest.approx(10.0)
    lat, lon, depth = ned_to_geodetic([[0.0, 1000.0, 25.0]], GeoOrigin(0.0, 179.995))[0]
    assert -180.0 <= lon < -179.99 and depth == 25.0  # wrapped across the antimeridian


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"latitude_deg": 90.0, "longitude_deg": 0.0}, "origin.latitude_deg"),
        ({"latitude_deg": math.nan, "longitude_deg": 0.0}, "origin.latitude_deg"),
        ({"latitude_deg": 0.0, "longitude_deg": 181.0}, "origin.longitude_deg"),
        (
            {"latitude_deg": 0.0, "longitude_deg": 0.0, "surface_altitude_m": 2e4},
            "origin.surface_altitude_m",
        ),
    ],
)
def test_bad_origins_name_the_field(kwargs: dict[str, float], field: str) -> None:
    with pytest.raises(ModelError) as err:
        GeoOrigin(**kwargs)  # type: ignore[arg-type]
    assert err.value.field == field
