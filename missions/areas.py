"""Survey areas as mission tools describe them, turned into polygons in local NED.

An area is a :class:`shapely.Polygon` in local horizontal coordinates ``(north,
east)`` (m) at a geodetic origin (:mod:`missions.geodesy`), holes allowed:

- :func:`area_from_geojson`: a GeoJSON ``Polygon``, or a ``Feature`` holding one, in
  longitude and latitude (RFC 7946; holes are the rings after the first), as
  QGroundControl's Survey and GIS tools draw it; the origin is the first vertex of the
  outer ring unless given;
- :func:`area_from_qgc_plan`: a QGroundControl ``.plan`` file (its JSON): the ``polygon``
  of its survey ``ComplexItem`` (``complexItemType`` ``survey``; ``[latitude,
  longitude]`` pairs, the ring not closed, as QGC's ``QGCMapPolygon::saveToJson``
  writes it), or, where it has none, its ``geoFence`` inclusion polygon (exclusion
  polygons inside it are holes);
- :func:`area_from_kml`: a KML document (its text, as Google Earth saves it): its one
  ``Polygon``, ``outerBoundaryIs`` and ``innerBoundaryIs`` ``LinearRing``
  ``coordinates`` (``lon,lat[,alt]``, the altitude ignored), read with the standard
  library's ``xml.etree`` (a document declaring a DTD or entities is refused);
- :func:`area_from_corner`: IMC/Neptus ``Rows``: a start corner in latitude and
  longitude, a bearing (deg, from north towards east) along which the rows run for
  ``length_m``, stacked across ``width_m`` to starboard (or port); the origin is the
  corner.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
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
    return _area_of_rings(lonlat, origin, where, field.removesuffix(".geojson") or "area")


def _area_of_rings(
    lonlat: list[list[tuple[float, float]]], origin: GeoOrigin | None, where: str, field: str
) -> Area:
    """The area of closed ``(lon, lat)`` rings (deg), the first the outer one; the origin
    its first vertex unless given.  ``where`` names the rings for errors, ``field`` the
    request's area (the lane options beside it)."""
    if origin is None:
        lon0, lat0 = lonlat[0][0]
        origin = GeoOrigin(lat0, lon0)

    def local(ring: list[tuple[float, float]]) -> list[tuple[float, float]]:
        lon, lat = np.array(ring).T
        ned = geodetic_to_ned(lat, lon, 0.0, origin)
        return [(float(n), float(e)) for n, e, _ in ned]

    polygon = Polygon(local(lonlat[0]), [local(r) for r in lonlat[1:]])
    return Area(_check(polygon, where), origin, field)


def _lat_lon_ring(points: Any, where: str) -> list[tuple[float, float]]:
    """A QGC polygon (``[[lat, lon], ...]``, deg, not closed) as a closed ``(lon, lat)``
    ring."""
    if not isinstance(points, list) or len(points) < 3:
        raise ModelError(where, "a polygon needs at least three [latitude, longitude] vertices")
    out = []
    for k, position in enumerate(points):
        if (
            not isinstance(position, list)
            or len(position) < 2
            or not all(
                isinstance(c, int | float) and not isinstance(c, bool) and math.isfinite(c)
                for c in position[:2]
            )
        ):
            raise ModelError(f"{where}[{k}]", "a vertex is [latitude, longitude] in degrees")
        lat, lon = float(position[0]), float(position[1])
        if not -90.0 < lat < 90.0 or not -180.0 <= lon <= 180.0:
            raise ModelError(f"{where}[{k}]", "latitude in (-90, 90), longitude in [-180, 180]")
        out.append((lon, lat))
    if out[0] != out[-1]:
        out.append(out[0])  # QGC writes the ring open
    if len(out) < 4:
        raise ModelError(where, "a polygon needs at least three distinct vertices")
    return out


def area_from_qgc_plan(
    plan: dict[str, Any], origin: GeoOrigin | None = None, *, field: str = "area.qgc_plan"
) -> Area:
    """The area of a QGroundControl ``.plan`` document: the ``polygon`` of its one survey
    ``ComplexItem``, or, with none, its one ``geoFence`` inclusion polygon (the exclusion
    polygons inside it as holes).  Keys as ``PlanMasterController::saveToJson``,
    ``SurveyComplexItem::_saveCommon`` and ``GeoFenceController::save`` write them."""
    if not isinstance(plan, dict) or plan.get("fileType") != "Plan":
        raise ModelError(field, 'must be a QGroundControl .plan document (fileType "Plan")')
    mission = plan.get("mission")
    items = mission.get("items") if isinstance(mission, dict) else None
    surveys = []
    if isinstance(items, list):
        surveys = [
            k
            for k, item in enumerate(items)
            if isinstance(item, dict)
            and item.get("type") == "ComplexItem"
            and str(item.get("complexItemType", "")).lower() == "survey"
        ]
    if len(surveys) > 1:
        raise ModelError(
            f"{field}.mission.items",
            f"the plan holds {len(surveys)} survey items (items {surveys}): send one",
        )
    if surveys:
        where = f"{field}.mission.items[{surveys[0]}].polygon"
        assert isinstance(items, list)
        ring = _lat_lon_ring(items[surveys[0]].get("polygon"), where)
        return _area_of_rings([ring], origin, where, field.removesuffix(".qgc_plan") or "area")
    fence = plan.get("geoFence")
    polygons = fence.get("polygons") if isinstance(fence, dict) else None
    if not isinstance(polygons, list):
        polygons = []
    inclusion = [
        k for k, p in enumerate(polygons) if isinstance(p, dict) and p.get("inclusion") is True
    ]
    if len(inclusion) != 1:
        raise ModelError(
            field,
            "the plan has no survey item (ComplexItem of complexItemType survey) and "
            f"{len(inclusion)} geofence inclusion polygons: give one of either",
        )
    where = f"{field}.geoFence.polygons[{inclusion[0]}].polygon"
    outer = _lat_lon_ring(polygons[inclusion[0]].get("polygon"), where)
    holes = []
    boundary = Polygon(outer)
    for k, p in enumerate(polygons):
        if isinstance(p, dict) and p.get("inclusion") is False:
            ring = _lat_lon_ring(p.get("polygon"), f"{field}.geoFence.polygons[{k}].polygon")
            zone = Polygon(ring)
            # an exclusion zone inside the inclusion polygon is a hole (one that crosses
            # it, or is not a valid ring, is not: the area's own check judges the rest)
            if boundary.is_valid and zone.is_valid and boundary.contains(zone):
                holes.append(ring)
    return _area_of_rings([outer, *holes], origin, where, field.removesuffix(".qgc_plan") or "area")


# the largest KML document read (characters): an area's outline, not a map's
MAX_KML_CHARS = 5_000_000


def _kml_ring(ring: ET.Element, where: str) -> list[tuple[float, float]]:
    coordinates = next((e for e in ring.iter() if _local(e.tag) == "coordinates"), None)
    if coordinates is None or not (coordinates.text or "").strip():
        raise ModelError(where, "a LinearRing needs its coordinates (lon,lat[,alt] ...)")
    out = []
    for k, tuple_text in enumerate((coordinates.text or "").split()):
        parts = tuple_text.split(",")
        try:
            lon, lat = float(parts[0]), float(parts[1])
        except (IndexError, ValueError):
            raise ModelError(
                f"{where}[{k}]", f"{tuple_text!r} is not lon,lat[,alt] in degrees"
            ) from None
        if not (math.isfinite(lon) and math.isfinite(lat)):
            raise ModelError(f"{where}[{k}]", "a position is finite lon,lat in degrees")
        if not -180.0 <= lon <= 180.0 or not -90.0 < lat < 90.0:
            raise ModelError(f"{where}[{k}]", "longitude in [-180, 180], latitude in (-90, 90)")
        out.append((lon, lat))
    if len(out) < 3:
        raise ModelError(where, "a LinearRing needs at least three positions")
    if out[0] != out[-1]:
        out.append(out[0])  # OGC KML asks for a closed ring; Google Earth closes it too
    if len(out) < 4:
        raise ModelError(where, "a LinearRing needs at least three distinct positions")
    return out


def _local(tag: str) -> str:
    # KML 2.2 (http://www.opengis.net/kml/2.2), Google's 2.1 or none: the local name
    return tag.rsplit("}", 1)[-1]


def area_from_kml(text: str, origin: GeoOrigin | None = None, *, field: str = "area.kml") -> Area:
    """The area of a KML document's one ``Polygon``: its ``outerBoundaryIs`` ring and
    ``innerBoundaryIs`` rings (holes), ``lon,lat[,alt]`` in degrees (OGC KML 2.2,
    section 10.8)."""
    if not isinstance(text, str) or not text.strip():
        raise ModelError(field, "must be the text of a KML document")
    if len(text) > MAX_KML_CHARS:
        raise ModelError(field, f"longer than {MAX_KML_CHARS} characters")
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        # KML has no DTD: refusing one keeps entity expansion out of the parser
        raise ModelError(field, "a KML document declares no DTD or entities")
    try:
        root = ET.fromstring(text.lstrip())
    except ET.ParseError as exc:
        raise ModelError(field, f"not well-formed XML: {exc}") from None
    if _local(root.tag) != "kml":
        raise ModelError(field, f"the document's root is <{_local(root.tag)}>, not <kml>")
    polygons = [e for e in root.iter() if _local(e.tag) == "Polygon"]
    if len(polygons) != 1:
        raise ModelError(field, f"the document holds {len(polygons)} Polygons: send one")
    polygon = polygons[0]
    outer = [e for e in polygon if _local(e.tag) == "outerBoundaryIs"]
    if len(outer) != 1:
        raise ModelError(field, "the Polygon needs one outerBoundaryIs")
    rings = [_kml_ring(outer[0], f"{field}.outerBoundaryIs")]
    inner = [e for e in polygon if _local(e.tag) == "innerBoundaryIs"]
    for k, boundary in enumerate(inner):
        rings.append(_kml_ring(boundary, f"{field}.innerBoundaryIs[{k}]"))
    return _area_of_rings(rings, origin, field, field.removesuffix(".kml") or "area")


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
