"""Areas drawn in the tools: a QGroundControl ``.plan`` (its survey item's polygon, or
its geofence) and a KML document (Google Earth), against the same area sent as GeoJSON.

Truths: the GeoJSON reader (tested on its own in test_lanes.py) for the same rings; a
KML written by fastkml (an independent writer of OGC KML 2.2); the documents' key
layout as QGroundControl writes them (``SurveyComplexItem::_saveCommon``: ``polygon``
a list of ``[latitude, longitude]``, the ring open; ``GeoFenceController::save``:
``polygons`` of ``{"inclusion", "polygon", "version"}``)."""

from __future__ import annotations

from typing import Any

import pytest
from fastkml import kml as fastkml
from fastkml.features import Placemark
from pygeoif.geometry import Polygon as GeoPolygon

from missions.areas import area_from_geojson, area_from_kml, area_from_qgc_plan
from missions.lanes import LaneOptions, plan_lanes
from models.vehicle import ModelError
from tests.missions.test_lanes import CONCAVE, ORIGIN, lonlat_ring


def lat_lon_open(ring: list[tuple[float, float]]) -> list[list[float]]:
    """A ring in m as QGC writes a polygon: [lat, lon] pairs, not closed."""
    return [[lat, lon] for lon, lat in lonlat_ring(ring)[:-1]]


def qgc_survey_plan(ring: list[tuple[float, float]]) -> dict[str, Any]:
    survey = {
        "TransectStyleComplexItem": {
            "CameraCalc": {"AdjustedFootprintSide": 30, "CameraName": "Manual (no camera specs)"},
            "TurnAroundDistance": 10,
            "version": 2,
        },
        "angle": 90,
        "complexItemType": "survey",
        "entryLocation": 0,
        "flyAlternateTransects": False,
        "polygon": lat_lon_open(ring),
        "splitConcavePolygons": False,
        "type": "ComplexItem",
        "version": 5,
    }
    takeoff = {"type": "SimpleItem", "command": 22, "frame": 3, "autoContinue": True,
               "doJumpId": 1, "params": [0, 0, 0, None, 41.52, -70.67, 0]}  # fmt: skip
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": 3,
            "items": [takeoff, survey],
            "plannedHomePosition": [41.52, -70.67, 0],
        },  # fmt: skip
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }


def geojson_area(name: str) -> Any:
    outer, holes = CONCAVE[name]
    rings = [lonlat_ring(outer), *(lonlat_ring(h) for h in holes)]
    return area_from_geojson({"type": "Polygon", "coordinates": rings}, ORIGIN)


def same_lanes(a: Any, b: Any) -> None:
    pa = plan_lanes(a, LaneOptions(spacing_m=30.0, depth_m=10.0))
    pb = plan_lanes(b, LaneOptions(spacing_m=30.0, depth_m=10.0))
    assert pa.lane_count == pb.lane_count and pa.cells == pb.cells
    for la, lb in zip(pa.lanes, pb.lanes, strict=True):
        assert la.start == pytest.approx(lb.start, abs=1e-6)
        assert la.end == pytest.approx(lb.end, abs=1e-6)


def test_qgc_survey_polygon_is_the_area() -> None:
    area = area_from_qgc_plan(qgc_survey_plan(CONCAVE["L"][0]), ORIGIN)
    truth = geojson_area("L")
    assert area.polygon.symmetric_difference(truth.polygon).area < 1e-6
    assert area.field == "area"
    same_lanes(area, truth)
    # without an origin, the polygon's first vertex (as for GeoJSON)
    first = qgc_survey_plan(CONCAVE["L"][0])["mission"]["items"][1]["polygon"][0]
    own = area_from_qgc_plan(qgc_survey_plan(CONCAVE["L"][0]))
    assert (own.origin.latitude_deg, own.origin.longitude_deg) == (first[0], first[1])


def test_qgc_geofence_inclusion_with_an_exclusion_inside_is_an_area_with_a_hole() -> None:
    outer, holes = CONCAVE["hole"]
    plan = qgc_survey_plan(outer)
    plan["mission"]["items"].pop(1)  # no survey item: the fence
    plan["geoFence"]["polygons"] = [
        {"inclusion": True, "polygon": lat_lon_open(outer), "version": 1},
        {"inclusion": False, "polygon": lat_lon_open(holes[0]), "version": 1},
    ]
    area = area_from_qgc_plan(plan, ORIGIN)
    truth = geojson_area("hole")
    assert len(area.polygon.interiors) == 1
    assert area.polygon.symmetric_difference(truth.polygon).area < 1e-6
    same_lanes(area, truth)


def test_kml_written_by_fastkml_reads_as_the_same_area() -> None:
    outer, holes = CONCAVE["hole"]
    shape = GeoPolygon(
        [tuple(p) for p in lonlat_ring(outer)], [[tuple(p) for p in lonlat_ring(h)] for h in holes]
    )
    doc = fastkml.KML(features=[Placemark(name="survey area", geometry=shape)])
    text = doc.to_string(prettyprint=True)
    area = area_from_kml(text, ORIGIN)
    truth = geojson_area("hole")
    assert area.polygon.symmetric_difference(truth.polygon).area < 1e-6
    same_lanes(area, truth)


def google_earth_kml(ring: list[list[float]], *, altitude: bool = True) -> str:
    coords = " ".join(f"{lon},{lat}" + (",0" if altitude else "") for lon, lat in ring)
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2">
<Document><name>area.kml</name>
  <Placemark><name>Survey</name>
    <Polygon><tessellate>1</tessellate>
      <outerBoundaryIs><LinearRing><coordinates>
        {coords}
      </coordinates></LinearRing></outerBoundaryIs>
    </Polygon>
  </Placemark>
</Document></kml>"""


def test_google_earth_kml_with_altitudes_and_an_open_ring() -> None:
    ring = lonlat_ring(CONCAVE["L"][0])
    closed = area_from_kml(google_earth_kml(ring), ORIGIN)
    opened = area_from_kml(google_earth_kml(ring[:-1], altitude=False), ORIGIN)
    truth = geojson_area("L")
    for area in (closed, opened):
        assert area.polygon.symmetric_difference(truth.polygon).area < 1e-6


BAD_KML = [
    ("<kml", "area.kml", "not well-formed XML"),
    ("<gpx></gpx>", "area.kml", "not <kml>"),
    ('<?xml version="1.0"?><!DOCTYPE kml [<!ENTITY a "b">]><kml>&a;</kml>', "area.kml", "DTD"),
    ("<kml><Document/></kml>", "area.kml", "0 Polygons"),
    (
        "<kml><Polygon><outerBoundaryIs><LinearRing><coordinates>0,0 1,x 1,1 0,0"
        "</coordinates></LinearRing></outerBoundaryIs></Polygon></kml>",
        "area.kml.outerBoundaryIs[1]",
        "not lon,lat",
    ),
    (
        "<kml><Polygon><outerBoundaryIs><LinearRing><coordinates>0,0 0,95 1,1 0,0"
        "</coordinates></LinearRing></outerBoundaryIs></Polygon></kml>",
        "area.kml.outerBoundaryIs[1]",
        "latitude",
    ),
    (
        "<kml><Polygon><outerBoundaryIs><LinearRing><coordinates>0,0 0,0.001 0,0.002 0,0"
        "</coordinates></LinearRing></outerBoundaryIs></Polygon></kml>",
        "area.kml",
        "no area",
    ),
]


@pytest.mark.parametrize(("text", "field", "reason"), BAD_KML)
def test_bad_kml_names_the_field_and_the_reason(text: str, field: str, reason: str) -> None:
    with pytest.raises(ModelError) as caught:
        area_from_kml(text)
    assert caught.value.field == field and reason in caught.value.reason, caught.value


def test_bad_qgc_plans_name_the_field_and_the_reason() -> None:
    cases: list[tuple[Any, str, str]] = [
        ({"fileType": "Mission"}, "area.qgc_plan", "fileType"),
        (
            {"fileType": "Plan", "mission": {"items": []}, "geoFence": {"polygons": []}},
            "area.qgc_plan",
            "no survey item",
        ),
    ]
    plan = qgc_survey_plan(CONCAVE["L"][0])
    plan["mission"]["items"][1]["polygon"][2] = [41.5, "x"]
    cases.append((plan, "area.qgc_plan.mission.items[1].polygon[2]", "[latitude, longitude]"))
    two = qgc_survey_plan(CONCAVE["L"][0])
    two["mission"]["items"].append(two["mission"]["items"][1])
    cases.append((two, "area.qgc_plan.mission.items", "2 survey items"))
    crossing = qgc_survey_plan([(0, 0), (0, 100), (100, 0), (100, 100), (0, 0)])
    cases.append((crossing, "area.qgc_plan.mission.items[1].polygon", "not valid"))
    for doc, field, reason in cases:
        with pytest.raises(ModelError) as caught:
            area_from_qgc_plan(doc)
        assert caught.value.field == field and reason in caught.value.reason, caught.value
