"""Survey areas and their lanes: coverage at the spacing, cells, angles, corners, depth.

Truths: shapely's own geometry operations for coverage (independent of how the lanes
were made), Karney's geodesics (geographiclib) for the IMC rectangle's corners, and a
brute-force search over lane angles for the fewest lanes."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
import shapely
from geographiclib.geodesic import Geodesic
from shapely.geometry import LineString, Polygon

from missions.areas import Area, area_from_corner, area_from_geojson
from missions.geodesy import GeoOrigin, ned_to_geodetic
from missions.lanes import LaneOptions, fewest_lanes_angle_deg, lanes_geometry, plan_lanes
from models.vehicle import ModelError

ORIGIN = GeoOrigin(41.52, -70.67)


def lonlat_ring(ned_ring: list[tuple[float, float]]) -> list[list[float]]:
    geo = ned_to_geodetic([[n, e, 0.0] for n, e in ned_ring], ORIGIN)
    return [[float(lon), float(lat)] for lat, lon, _ in geo]


# a bay (concave) and an island (a hole), drawn in metres and sent as GeoJSON lon/lat
OUTER = [
    (0, 0),
    (0, 600),
    (400, 600),
    (400, 380),
    (160, 380),
    (160, 220),
    (400, 220),
    (400, 0),
    (0, 0),
]
ISLAND = [(40, 60), (40, 140), (110, 140), (110, 60), (40, 60)]


def bay_and_island() -> dict[str, Any]:
    return {
        "type": "Feature",
        "properties": {"name": "bay"},
        "geometry": {"type": "Polygon", "coordinates": [lonlat_ring(OUTER), lonlat_ring(ISLAND)]},
    }


def gaps_across(area: Polygon, lanes: list[LineString], angle_deg: float, spacing: float) -> float:
    """The widest stretch of a cross-line inside the area with no lane (m), over
    cross-lines perpendicular to the lanes every metre along them."""
    a = math.radians(angle_deg)
    along = np.array([math.cos(a), math.sin(a)])
    across = np.array([-along[1], along[0]])
    reach = 2 * max(abs(c) for c in area.bounds) + 1000
    widest = 0.0
    for s in np.arange(-reach, reach, 1.0):
        base = s * along
        line = LineString([tuple(base - reach * across), tuple(base + reach * across)])
        inside = area.intersection(line)
        if inside.is_empty:
            continue
        for piece in getattr(inside, "geoms", [inside]):
            if piece.length < 1e-9:
                continue
            p0 = np.array(piece.coords[0])
            cuts = sorted(
                float((np.array(x.coords[0]) - p0) @ across)
                for lane in lanes
                for x in [lane.intersection(piece)]
                if not x.is_empty and x.geom_type == "Point"
            )
            length = piece.length
            if np.array(piece.coords[-1]) @ across < p0 @ across:
                cuts = sorted(-c for c in cuts)
            stops = [0.0, *[min(max(c, 0.0), length) for c in cuts], length]
            widest = max(widest, max(b - a for a, b in zip(stops, stops[1:], strict=False)))
    return widest


def test_polygon_lanes_lie_inside_and_leave_no_gap_wider_than_the_spacing() -> None:
    area = area_from_geojson(bay_and_island(), ORIGIN)
    spacing = 20.0
    pattern = plan_lanes(area, LaneOptions(spacing_m=spacing, angle_deg=0.0, depth_m=15.0))
    lanes = [LineString([lane.start, lane.end]) for lane in pattern.lanes]
    union = lanes_geometry(pattern)
    assert area.polygon.buffer(1e-6).contains(union)  # inside the area, off the island
    assert not union.intersects(Polygon(ISLAND).buffer(-1e-6))
    # between neighbouring lanes, or a lane and the edge, at most the spacing
    # (measured: 20.0 m between lanes, 10.0 m at the edges)
    assert gaps_across(area.polygon, lanes, pattern.angle_deg, spacing) <= spacing + 1e-6
    # every point of the area within the spacing of a lane (measured: all of it)
    assert area.polygon.difference(union.buffer(spacing)).area == 0.0
    # and within half of it, but for slivers at corners (measured 0.0 of the area)
    assert area.polygon.difference(union.buffer(spacing / 2 + 1e-6)).area < 1e-3 * area.polygon.area
    assert pattern.lane_offset_m <= spacing + 1e-9


@pytest.mark.parametrize("angle_deg", [0.0, 33.0, 90.0, 147.5])
def test_lanes_cover_at_any_angle(angle_deg: float) -> None:
    area = area_from_geojson(bay_and_island(), ORIGIN)
    pattern = plan_lanes(area, LaneOptions(spacing_m=25.0, angle_deg=angle_deg, depth_m=5.0))
    lanes = [LineString([lane.start, lane.end]) for lane in pattern.lanes]
    for lane in pattern.lanes:  # every lane runs along the angle
        d = np.subtract(lane.end, lane.start)
        assert abs(math.sin(math.atan2(d[1], d[0]) - math.radians(angle_deg))) < 1e-9
    assert gaps_across(area.polygon, lanes, angle_deg, 25.0) <= 25.0 + 1e-6
    assert area.polygon.difference(lanes_geometry(pattern).buffer(25.0)).area == 0.0


def test_concave_area_and_hole_split_into_boustrophedon_cells() -> None:
    area = area_from_geojson(bay_and_island(), ORIGIN)
    pattern = plan_lanes(area, LaneOptions(spacing_m=20.0, angle_deg=0.0, depth_m=15.0))
    # lanes north-south: west of the island, the island's column, east of it to the
    # bay, then the two arms of the U and the part beyond the bay
    assert pattern.cells >= 4
    cells: dict[int, list[Any]] = {}
    for lane in pattern.lanes:
        cells.setdefault(lane.cell, []).append(lane)
    assert sorted(cells) == list(range(pattern.cells))  # flown cell after cell
    for members in cells.values():
        # within a cell, each lane line meets the cell once, and neighbours overlap
        # along the lanes, so the back-and-forth sweep stays in the cell
        e = [lane.start[1] for lane in members]
        offset = pattern.cell_offsets_m[members[0].cell]
        assert offset <= pattern.lane_offset_m <= 20.0 + 1e-9
        assert np.all(np.abs(np.diff(e)) == pytest.approx(offset))
        for a, b in zip(members, members[1:], strict=False):
            lo = max(min(a.start[0], a.end[0]), min(b.start[0], b.end[0]))
            hi = min(max(a.start[0], a.end[0]), max(b.start[0], b.end[0]))
            assert hi > lo
            assert a.end[0] == pytest.approx(b.start[0], abs=400)  # back and forth
            assert (a.end[0] - a.start[0]) * (b.end[0] - b.start[0]) < 0


def test_fewest_lanes_angle_beats_every_other_angle() -> None:
    # a long thin strip at 30 deg: its lanes should run along it
    strip = area_from_corner(41.5, -70.7, 30.0, 3000.0, 200.0)
    angle = fewest_lanes_angle_deg(strip.polygon)
    assert angle == pytest.approx(30.0, abs=1e-6)
    best = plan_lanes(strip, LaneOptions(spacing_m=20.0, depth_m=10.0))
    assert best.lane_count == 10  # 200 m / 20 m
    for trial in np.arange(0.0, 180.0, 7.5):
        other = plan_lanes(strip, LaneOptions(spacing_m=20.0, angle_deg=float(trial), depth_m=10.0))
        assert other.lane_count >= best.lane_count
    # the bay's narrowest direction is east-west (400 m against 600 m)
    bay = area_from_geojson(bay_and_island(), ORIGIN)
    assert fewest_lanes_angle_deg(bay.polygon) == pytest.approx(90.0, abs=1e-6)


def test_imc_rows_rectangle_matches_geodesics() -> None:
    area = area_from_corner(41.5, -70.7, 30.0, 2000.0, 500.0, "port")
    corners = np.array(area.polygon.exterior.coords)[:-1]
    geo = ned_to_geodetic(np.column_stack([corners, np.zeros(len(corners))]), area.origin)
    wgs = Geodesic.WGS84
    far = wgs.Direct(41.5, -70.7, 30.0, 2000.0)
    side = wgs.Direct(41.5, -70.7, 30.0 - 90.0, 500.0)  # port of a 30 deg bearing
    found = [(lat, lon) for lat, lon, _ in geo]
    for lat, lon in ((far["lat2"], far["lon2"]), (side["lat2"], side["lon2"])):
        # the tangent plane is 0.1 mm short of the geodesic at 2 km (s^3 / 6 R^2)
        d = min(wgs.Inverse(lat, lon, a, b)["s12"] for a, b in found)
        assert d < 1e-3  # measured 3e-5 m
    pattern = plan_lanes(area, LaneOptions(spacing_m=50.0, angle_deg=30.0, depth_m=10.0))
    assert pattern.lane_count == 10 and pattern.cells == 1
    assert all(lane.length_m == pytest.approx(2000.0) for lane in pattern.lanes)


def test_a_2_km_square_at_20_m_has_100_lanes_199_legs() -> None:
    area = area_from_corner(41.5, -70.7, 0.0, 2000.0, 2000.0)
    pattern = plan_lanes(area, LaneOptions(spacing_m=20.0, angle_deg=0.0, depth_m=10.0))
    assert pattern.lane_count == 100 and 2 * pattern.lane_count - 1 == 199


@pytest.mark.parametrize("corner", ["north-west", "north-east", "south-west", "south-east"])
def test_entry_corner(corner: str) -> None:
    area = area_from_corner(41.5, -70.7, 0.0, 1000.0, 600.0)  # north 0..1000, east 0..600
    pattern = plan_lanes(
        area, LaneOptions(spacing_m=50.0, angle_deg=0.0, depth_m=10.0, entry_corner=corner)
    )  # type: ignore[arg-type]
    target = {
        "north-west": (1000, 0),
        "north-east": (1000, 600),
        "south-west": (0, 0),
        "south-east": (0, 600),
    }[corner]
    ends = [p for lane in pattern.lanes for p in (lane.start, lane.end)]
    first = pattern.lanes[0].start
    assert math.dist(first, target) == pytest.approx(min(math.dist(p, target) for p in ends))


def test_turn_around_run_out_and_altitude_mode() -> None:
    area = area_from_corner(41.5, -70.7, 0.0, 500.0, 100.0)
    pattern = plan_lanes(
        area,
        LaneOptions(
            spacing_m=50.0,
            angle_deg=0.0,
            turn_around_distance_m=15.0,
            altitude_m=5.0,
            seafloor_depth_m=40.0,
        ),
    )
    assert pattern.depth_m == 35.0
    for lane, (a, b) in zip(pattern.lanes, pattern.lane_poses(), strict=True):
        assert math.dist(a[:2, 3], b[:2, 3]) == pytest.approx(lane.length_m + 30.0)
        assert a[2, 3] == b[2, 3] == 35.0
        heading = math.atan2(a[1, 0], a[0, 0])
        direction = math.atan2(b[1, 3] - a[1, 3], b[0, 3] - a[0, 3])
        assert math.cos(heading - direction) == pytest.approx(1.0)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"spacing_m": 0.0, "depth_m": 1.0}, "area.lane_spacing_m"),
        ({"spacing_m": 10.0}, "area.depth_m"),
        ({"spacing_m": 10.0, "altitude_m": 5.0}, "area.seafloor_depth_m"),
        ({"spacing_m": 10.0, "altitude_m": 50.0, "seafloor_depth_m": 20.0}, "area.altitude_m"),
        (
            {"spacing_m": 10.0, "depth_m": 1.0, "turn_around_distance_m": -1.0},
            "area.turn_around_distance_m",
        ),
        ({"spacing_m": 0.1, "depth_m": 1.0, "max_lanes": 100}, "area.lane_spacing_m"),
    ],
)
def test_bad_lane_options_name_the_field(kwargs: dict[str, Any], field: str) -> None:
    area = Area(Polygon([(0, 0), (0, 100), (100, 100), (100, 0)]), ORIGIN)
    with pytest.raises(ModelError) as err:
        plan_lanes(area, LaneOptions(**kwargs))
    assert err.value.field == field


@pytest.mark.parametrize(
    ("geojson", "field"),
    [
        ({"type": "Point", "coordinates": [0, 0]}, "area.geojson"),
        ({"type": "Feature", "geometry": {"type": "LineString"}}, "area.geojson.geometry"),
        ({"type": "Polygon", "coordinates": []}, "area.geojson.coordinates"),
        (
            {"type": "Polygon", "coordinates": [[[0, 0], [0, 0.01], [0.01, 0.01], [0.01, 0]]]},
            "area.geojson.coordinates[0]",
        ),
        (
            {
                "type": "Polygon",
                "coordinates": [[[0, 0], [0, 0.01], [0.01, 0.01], [200, 0], [0, 0]]],
            },
            "area.geojson.coordinates[0][3]",
        ),
        (  # a bow tie crosses itself
            {
                "type": "Polygon",
                "coordinates": [[[0, 0], [0.01, 0.01], [0.01, 0], [0, 0.01], [0, 0]]],
            },
            "area.geojson",
        ),
    ],
)
def test_bad_geojson_names_the_field(geojson: dict[str, Any], field: str) -> None:
    with pytest.raises(ModelError) as err:
        area_from_geojson(geojson)
    assert err.value.field == field


def test_a_polygon_on_one_line_has_no_area() -> None:
    # three positions on the parallel of 41.52 deg: on one line in latitude and
    # longitude, but the parallel bows by 1.9 mm in the tangent plane, so shapely saw
    # 0.32 m^2 and the service planned a survey of one lane
    lon, lat, d = -70.67, 41.52, 0.002
    line = {
        "type": "Polygon",
        "coordinates": [[[lon, lat], [lon + d, lat], [lon + 2 * d, lat], [lon, lat]]],
    }
    with pytest.raises(ModelError) as err:
        area_from_geojson(line)
    assert err.value.field == "area.geojson"
    assert "no area" in err.value.reason and "m wide" in err.value.reason
    # a corridor 1 m wide is an area
    corridor = {
        "type": "Polygon",
        "coordinates": [
            [[lon, lat], [lon + d, lat], [lon + d, lat + 1e-5], [lon, lat + 1e-5], [lon, lat]]
        ],
    }
    assert area_from_geojson(corridor).polygon.area > 100.0


# concave areas drawn in metres north and east of ORIGIN (sent as GeoJSON lon/lat)
CONCAVE = {
    "L": ([(0, 0), (0, 400), (100, 400), (100, 100), (300, 100), (300, 0), (0, 0)], []),
    "U": (
        [(0, 0), (0, 300), (250, 300), (250, 220), (60, 220), (60, 80), (250, 80), (250, 0),
         (0, 0)],
        [],
    ),
    "comb": (
        [(0, 0), (0, 410), (200, 410), (200, 350), (60, 350), (60, 290), (200, 290),
         (200, 230), (60, 230), (60, 170), (200, 170), (200, 110), (60, 110), (60, 50),
         (200, 50), (200, 0), (0, 0)],
        [],
    ),
    "hole": (
        [(0, 0), (0, 400), (300, 400), (300, 0), (0, 0)],
        [[(90, 120), (90, 260), (170, 260), (170, 120), (90, 120)]],
    ),
}  # fmt: skip


def concave_area(name: str) -> Area:
    outer, holes = CONCAVE[name]
    rings = [lonlat_ring(outer), *(lonlat_ring(h) for h in holes)]
    return area_from_geojson({"type": "Polygon", "coordinates": rings}, ORIGIN)


def distance_to_lanes(polygon: Polygon, lanes: list[tuple[Any, Any]], step: float) -> Any:
    """Distances (m) from the points of a ``step`` grid inside ``polygon`` to the nearest
    lane segment, by the point-to-segment formula in numpy (not shapely's buffers)."""
    minx, miny, maxx, maxy = polygon.bounds
    xs, ys = np.meshgrid(
        np.arange(minx + step / 2, maxx, step), np.arange(miny + step / 2, maxy, step)
    )
    inside = shapely.contains_xy(polygon, xs, ys)
    px, py = xs[inside], ys[inside]
    best = np.full(px.shape, np.inf)
    for (ax, ay), (bx, by) in lanes:
        dx, dy = bx - ax, by - ay
        t = np.clip(((px - ax) * dx + (py - ay) * dy) / max(dx * dx + dy * dy, 1e-300), 0, 1)
        best = np.minimum(best, np.hypot(px - (ax + t * dx), py - (ay + t * dy)))
    return best


@pytest.mark.parametrize("angle_deg", [None, 0.0, 90.0])
@pytest.mark.parametrize("name", list(CONCAVE))
def test_concave_areas_are_covered_within_half_a_spacing(
    name: str, angle_deg: float | None
) -> None:
    # before the cells' own lane extents (one set of lines for the whole area), the L at
    # 30 m lanes left 4.8 % of its area beyond half a spacing, 24.5 m from any lane; the
    # U 0.74 %, the comb 0.45 %, the square with a hole 1.1 % (fewest-lanes angle)
    area = concave_area(name)
    spacing = 30.0
    pattern = plan_lanes(area, LaneOptions(spacing_m=spacing, angle_deg=angle_deg, depth_m=10.0))
    d = distance_to_lanes(area.polygon, [(lane.start, lane.end) for lane in pattern.lanes], 1.0)
    far = float(np.mean(d > spacing / 2 + 1e-6))
    assert far < 1e-3, f"{100 * far:.2f} % of the area beyond half a spacing (max {d.max():.1f} m)"
    assert float(d.max()) <= spacing / 2 + 1.0  # measured 14.5 m at most (grid points)
    # the lanes stay inside the area, off the hole
    assert area.polygon.buffer(1e-6).contains(lanes_geometry(pattern))
    assert pattern.lane_offset_m <= spacing + 1e-9


def test_a_step_of_the_outline_starts_a_cell_with_its_own_lanes() -> None:
    # the case: lanes east-west across an L whose lower arm ends at a step
    area = concave_area("L")
    pattern = plan_lanes(area, LaneOptions(spacing_m=30.0, angle_deg=90.0, depth_m=10.0))
    assert pattern.cells == 2
    norths = sorted({round(lane.start[0], 6) for lane in pattern.lanes})
    below = [n for n in norths if n < 100.0]
    above = [n for n in norths if n > 100.0]
    # each side of the step (north 100 m) has a lane within half an offset of it
    assert 100.0 - max(below) <= pattern.lane_offset_m / 2 + 1e-6
    assert min(above) - 100.0 <= pattern.lane_offset_m / 2 + 1e-6
    wide = [lane for lane in pattern.lanes if lane.start[0] < 100.0]
    assert all(lane.length_m == pytest.approx(400.0, abs=1e-6) for lane in wide)


@pytest.mark.parametrize("angle_deg", [20.0, 55.0])
@pytest.mark.parametrize("name", list(CONCAVE))
def test_lanes_slanted_to_the_edges_cover_within_half_a_spacing(
    name: str, angle_deg: float
) -> None:
    # issue 27: with the lanes at 20 deg to the edges, the band of a lane reached past
    # its end along a slanted edge, and 0.6 % (the square with a hole) to 1.9 % (the L)
    # of the area was beyond half a spacing (farthest 20-22 m); the lanes now reach the
    # ends of their bands (measured: 0.00 % on the L, U and comb, farthest 15.0 m)
    area = concave_area(name)
    spacing = 30.0
    pattern = plan_lanes(area, LaneOptions(spacing_m=spacing, angle_deg=angle_deg, depth_m=10.0))
    d = distance_to_lanes(area.polygon, [(lane.start, lane.end) for lane in pattern.lanes], 1.0)
    far = float(np.mean(d > spacing / 2 + 1e-6))
    holes = [Polygon(ring) for ring in area.polygon.interiors]
    # beside an island's slanted edges a lane stops at the edge, and a sliver stays
    # (measured 0.13 % at 20 deg, 0.20 % at 55 deg)
    assert far < (3e-3 if holes else 1e-3), f"{100 * far:.2f} % beyond half a spacing"
    if not holes:
        assert float(d.max()) <= spacing / 2 + 1.0
    lanes = lanes_geometry(pattern)
    for hole in holes:  # never into the island
        assert lanes.intersection(hole.buffer(-1e-6)).length == 0.0
    # a lane reaches past the area by at most h cot(angle to the edge it crosses) at
    # each end (h half the offset; the edges run north and east)
    h = pattern.lane_offset_m / 2
    slant = math.radians(min(angle_deg % 90.0, 90.0 - angle_deg % 90.0))
    for lane in pattern.lanes:
        outside = LineString([lane.start, lane.end]).difference(area.polygon).length
        assert outside <= 2 * h / math.tan(slant) + 1e-6


def test_the_keep_in_region_holds_every_lane_and_its_run_outs() -> None:
    area = concave_area("L")
    options = LaneOptions(spacing_m=30.0, angle_deg=20.0, depth_m=10.0, turn_around_distance_m=10.0)
    pattern = plan_lanes(area, options)
    region = pattern.keep_in_region
    for a, b in pattern.lane_poses():
        run = LineString([tuple(a[:2, 3]), tuple(b[:2, 3])])
        # (the run-out's end is on the buffer's round corner, whose chords sag 3 mm)
        assert region.buffer(0.005).contains(run)
    # and it is the drawn area buffered by the run-out where the lanes stay inside
    square = plan_lanes(area, dataclasses.replace(options, angle_deg=0.0))
    exact = area.polygon.buffer(10.0, quad_segs=1024)  # round corners to 0.01 mm
    assert square.keep_in_region.hausdorff_distance(exact) < 0.005


def test_lanes_kept_inside_the_area_leave_the_slanted_edges_slivers() -> None:
    # stretch_lanes=False: every lane ends at the area's edge, as before (measured on
    # the L at 20 deg: 1.87 % beyond half a spacing, farthest 21.9 m)
    area = concave_area("L")
    options = LaneOptions(spacing_m=30.0, angle_deg=20.0, depth_m=10.0, stretch_lanes=False)
    pattern = plan_lanes(area, options)
    assert area.polygon.buffer(1e-6).contains(lanes_geometry(pattern))
    d = distance_to_lanes(area.polygon, [(lane.start, lane.end) for lane in pattern.lanes], 1.0)
    assert float(np.mean(d > 15.0 + 1e-6)) > 0.01
