"""Survey areas as mission tools describe them, turned into polygons in local NED.

An area is a :class:`shapely.Polygon` in local horizontal coordinates ``(north,
east)`` (m) at a geodetic origin (:mod:`missions.geodesy`), holes allowed:

- :func:`area_from_geojson`: a GeoJSON ``Polygon``, or a ``Feature`` holding one, in
  longitude and latitude (RFC 7946; holes are the rings after the first), as
  QGroundControl's Survey and GIS tools draw it; the origin is the first vertex of the
  outer ring unless given;
- :func:`area_from_corner`: IMC/Neptus ``Rows``: a start corner in latitude and
  longitude, a bearing (deg, from north towards east) along which the rows run for
  ``length_m``, stacked across ``width_m`` to starboard (or port); the origin is the
  corner.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.validation import explain_validity

from missions.geodesy import GeoOrigin, geodetic_to_ned
from models.vehicle import ModelError

Side = Literal["starboard", "port"]

# an area wider than this (m) is not local any more: the tangent plane's error grows as
# s^3 / (6 R^2) (4 mm at 10 km, 0.5 m at 50 km) and the vehicles' missions are smaller
MAX_AREA_EXTENT_M = 50_000.0


@dataclass(frozen=True)
class Area:
    """A polygon in local ``(north, east)`` (m) at ``origin``; ``field`` names the request
    field for errors."""

    polygon: Polygon
    origin: GeoOrigin
    field: str = "area"


# an area narrower than this (m) has no area: positions on one line of latitude and
# longitude are not on one line in the tangent plane (the parallel of 41.5 deg over
# 330 m bows by 1.9 mm), so a collinear polygon got a sliver of 0.3 m^2 and a survey of
# one lane; a real corridor is metres wide
MIN_AREA_WIDTH_M = 0.1


def narrowest_width(polygon: Polygon) -> float:
    """The shorter side of the polygon's minimum rotated rectangle (m)."""
    rectangle = shapely.minimum_rotated_rectangle(polygon)
    if rectangle.geom_type != "Polygon":  # a line or a point
        return 0.0
    x, y = np.array(rectangle.exterior.coords).T
    return float(np.min(np.hypot(np.diff(x), np.diff(y))))


def _check(polygon: Polygon, field: str) -> Polygon:
    if polygon.is_empty or polygon.area <= 0:
        raise ModelError(field, "the polygon has no area")
    width = narrowest_width(polygon)
    if width < MIN_AREA_WIDTH_M:
        raise ModelError(
            field,
            f"the polygon has no area: it is {width:.2g} m wide at most (its positions lie "
            "on one line)",
        )
    if not polygon.is_valid:
        raise ModelError(field, f"the polygon is not valid: {explain_validity(polygon)}")
    minx, miny, maxx, maxy = polygon.bounds
    if max(maxx - minx, maxy - miny) > MAX_AREA_EXTENT_M:
        raise ModelError(field, f"the area spans more than {MAX_AREA_EXTENT_M / 1000:g} km")
    return shapely.normalize(polygon)


def _ring(coords: Any, field: str) -> list[tuple[float, float]]:
    if not isinstance(coords, list) or len(coords) < 4:
        raise ModelError(field, "a linear ring needs at least four positions, the last the first")
    out = []
    for k, position in enumerate(coords):
        if (
            not isinstance(position, list | tuple)
            or len(position) < 2
            or not all(isinstance(c, int | float) and math.isfinite(c) for c in position[:2])
        ):
            raise ModelError(f"{field}[{k}]", "a position is [longitude, latitude] in degrees")
        lon, lat = float(position[0]), float(position[1])
        if not -180.0 <= lon <= 180.0 or not -90.0 < lat < 90.0:
            raise ModelError(f"{field}[{k}]", "longitude in [-180, 180], latitude in (-90, 90)")
        out.append((lon, lat))
    if out[0] != out[-1]:
        raise ModelError(field, "a linear ring must end at its first position (RFC 7946)")
    return out


def area_from_geojson(
    geojson: dict[str, Any], origin: GeoOrigin | None = None, *, field: str = "area.geojson"
) -> Area:
    """The area of a GeoJSON ``Polygon`` or ``Feature`` holding one (lon, lat in deg)."""
    geometry = geojson
    where = field
    if isinstance(geojson, dict) and geojson.get("type") == "Feature":
        geometry = geojson.get("geometry")  # type: ignore[assignment]
        where = f"{field}.geometry"
    if not isinstance(geometry, dict) or geometry.get("type") != "Polygon":
        raise ModelError(where, "must be a GeoJSON Polygon, or a Feature holding one")
    rings = geometry.get("coordinates")
    if not isinstance(rings, list) or not rings:
        raise ModelError(f"{where}.coordinates", "a Polygon is a list of linear rings")
    lonlat = [_ring(r, f"{where}.coordinates[{k}]") for k, r in enumerate(rings)]
    if origin is None:
        lon0, lat0 = lonlat[0][0]
        origin = GeoOrigin(lat0, lon0)

    def local(ring: list[tuple[float, float]]) -> list[tuple[float, float]]:
        lon, lat = np.array(ring).T
        ned = geodetic_to_ned(lat, lon, 0.0, origin)
        return [(float(n), float(e)) for n, e, _ in ned]

    polygon = Polygon(local(lonlat[0]), [local(r) for r in lonlat[1:]])
    # the lane options sit beside the GeoJSON in the request: "area.geojson" -> "area"
    return Area(_check(polygon, where), origin, field.removesuffix(".geojson") or "area")


def area_from_corner(
    latitude_deg: float,
    longitude_deg: float,
    bearing_deg: float,
    length_m: float,
    width_m: float,
    side: Side = "starboard",
    *,
    field: str = "area",
) -> Area:
    """IMC ``Rows``: the rectangle from a corner, along ``bearing_deg`` for ``length_m``
    and across ``width_m`` to ``side``."""
    origin = GeoOrigin(latitude_deg, longitude_deg, field=field)
    if not math.isfinite(bearing_deg):
        raise ModelError(f"{field}.bearing_deg", "must be finite")
    for name, value in (("length_m", length_m), ("width_m", width_m)):
        if not math.isfinite(value) or value <= 0:
            raise ModelError(f"{field}.{name}", "must be a positive finite number")
    b = math.radians(bearing_deg)
    along = np.array([math.cos(b), math.sin(b)])
    across = np.array([-along[1], along[0]]) * (1.0 if side == "starboard" else -1.0)
    corners = [np.zeros(2), length_m * along, length_m * along + width_m * across, width_m * across]
    polygon = Polygon([tuple(c) for c in corners])
    return Area(_check(polygon, field), origin, field)
