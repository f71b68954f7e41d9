"""Survey lanes over an area: angle, spacing, cells, entry corner, run-out, depth.

The lanes of an :class:`~missions.areas.Area` run along a bearing ``angle_deg`` (from
north towards east), or, if none is given, along the direction that needs the fewest
lanes: the area's width across the lanes is least along an edge of its convex hull
(the rotating-calipers argument), so the hull's edge directions are the candidates.

**Cells (boustrophedon decomposition).**  The area is cut across the lanes at the offset
of every vertex (vertices within :data:`STEP_TOLERANCE_M` of one another count as one
event): between two events each piece of the area is a trapezoid.  A cell is a run of
trapezoids that join edge to edge, the top edge of one the bottom edge of the next; it
ends where the sweep's intervals split or merge (a hole or a bay begins or ends:
Choset's boustrophedon decomposition) and also where an interval's end jumps, at a
step of the outline along the lanes (the inner corner of an L).  A cell is met by every
lane line in one interval, so it is swept back and forth without leaving it; cells are
monotone across the lanes, not always convex (cutting them further into convex pieces
would add transits and no coverage).

**Spacing.**  Across the lanes a cell spans ``[v_low, v_high]``; ``n = ceil((v_high -
v_low) / spacing)`` lane lines are spread evenly at ``offset = (v_high - v_low) / n <=
spacing``, the first and last half an offset inside the cell's edges, so no strip wider
than the spacing is left between two lanes or between a lane and the cell's edge, and
a cell's boundary never leaves its neighbour's side without a lane (one set of lines
for the whole area, as before, left the lower arm of an L beyond the step up to a whole
offset from any lane: 4.8 % of a 400 m by 300 m L at 30 m, 24.5 m off).  Each lane is
the area's own interval on its line (clipped with shapely).  Where an edge of the area
is slanted to the lanes, the band of a lane reaches past the lane's end along that
edge: the points there are up to ``h / sin(angle)`` from the lane end (``h`` half the
offset), the sliver the coverage figures in ``docs/missions.md`` measure.

Cells are flown one after the other, each entered at the end of its lanes nearest to
where the last one ended; the first at the lane end nearest the requested entry corner
of the area's bounding box.

Each lane is extended by ``turn_around_distance_m`` at both ends, a run-out past the
edge in which the vehicle steadies before the turn (QGroundControl's turn-around
distance).  All lanes lie at one depth: ``depth_m``, or in altitude mode
``seafloor_depth_m - altitude_m`` over a sea floor of constant depth (the only sea
floor accepted: a bathymetric grid is not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.affinity import affine_transform
from shapely.geometry import LineString, Polygon

from missions.areas import Area
from models.se3 import euler_zyx_to_rotation, se3_from_parts
from models.vehicle import ModelError

Array = NDArray[np.float64]
EntryCorner = Literal["north-west", "north-east", "south-west", "south-east"]
Row = tuple[float, tuple[float, float]]  # a lane line's v and its interval (u_a, u_b)
# lanes shorter than this (m) are left out: a line grazing a vertex
MIN_LANE_M = 1e-3
# more lanes than any survey could fly: a bound that keeps the lane count an integer
MAX_COUNTABLE_LANES = 1e9


@dataclass(frozen=True)
class Lane:
    """One lane, as flown: ``start`` and ``end`` ``(north, east)`` (m) of the part over the
    area (run-outs excluded), and the cell it belongs to."""

    start: tuple[float, float]
    end: tuple[float, float]
    cell: int

    @property
    def length_m(self) -> float:
        return math.dist(self.start, self.end)


@dataclass(frozen=True)
class LanePattern:
    """The lanes of an area in the order flown (see the module docstring)."""

    area: Area
    angle_deg: float
    spacing_m: float
    lane_offset_m: float  # the widest of the cells' offsets (m)
    turn_around_distance_m: float
    depth_m: float
    altitude_m: float | None
    lanes: tuple[Lane, ...]
    cells: int
    cell_offsets_m: tuple[float, ...] = ()

    @property
    def lane_count(self) -> int:
        return len(self.lanes)

    @property
    def summary(self) -> str:
        lengths = [lane.length_m for lane in self.lanes]
        return (
            f"{self.lane_count} lanes of {min(lengths):.1f} to {max(lengths):.1f} m at "
            f"{self.angle_deg:.2f} deg, {self.lane_offset_m:g} m apart, in {self.cells} "
            f"cell{'s' if self.cells != 1 else ''}, run-out {self.turn_around_distance_m:g} m"
        )

    @property
    def keep_in_region(self) -> Polygon:
        """The area with the lanes stretched past its slanted edges, buffered by the
        run-out (local NED ``(north, east)``, m): where the survey's turn-arounds keep
        (``missions.survey``, ``missions.refined_survey``).  Between two neighbouring
        lanes of a cell one of which ends outside the area, the trapezoid they span
        joins the area (the strip the vehicle sweeps there)."""
        polygon = self.area.polygon
        pieces = [polygon]
        for one, two in zip(self.lanes[:-1], self.lanes[1:], strict=True):
            ends = shapely.points([one.start, one.end, two.start, two.end])
            if one.cell == two.cell and float(np.max(shapely.distance(polygon, ends))) > 0:
                pieces.append(
                    shapely.MultiPoint([one.start, one.end, two.start, two.end]).convex_hull
                )
        # 64 segments a quarter circle: a round corner's chords sag 3 mm inside the
        # circle (16, shapely's default, 48 mm: most of the keep-in's 5 cm tolerance)
        region = shapely.union_all(pieces).buffer(self.turn_around_distance_m, quad_segs=64)
        assert isinstance(region, Polygon)
        return region

    def lane_poses(self) -> list[tuple[Array, Array]]:
        """``(start, end)`` 4x4 configurations of each lane with its run-outs, heading
        along the lane, at the lane depth."""
        out = []
        for lane in self.lanes:
            a = np.array([*lane.start, self.depth_m])
            b = np.array([*lane.end, self.depth_m])
            d = (b - a) / max(np.linalg.norm(b - a), 1e-12)
            a = a - self.turn_around_distance_m * d
            b = b + self.turn_around_distance_m * d
            R = euler_zyx_to_rotation(0.0, 0.0, math.atan2(d[1], d[0]))
            out.append((se3_from_parts(R, a), se3_from_parts(R, b)))
        return out


def _to_lane_frame(polygon: Polygon, angle_rad: float) -> Polygon:
    # u along the lanes, v across (to starboard of the lane direction)
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return affine_transform(polygon, [c, s, -s, c, 0.0, 0.0])


def _from_lane_frame(u: float, v: float, angle_rad: float) -> tuple[float, float]:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return (c * u - s * v, s * u + c * v)


def fewest_lanes_angle_deg(polygon: Polygon) -> float:
    """The bearing (deg, in [0, 180)) along a hull edge across which the area is
    narrowest."""
    hull = np.asarray(polygon.convex_hull.exterior.coords)
    best = (math.inf, 0.0)
    for p, q in zip(hull[:-1], hull[1:], strict=True):
        if np.allclose(p, q):
            continue
        angle = math.atan2(q[1] - p[1], q[0] - p[0]) % math.pi
        _, vmin, _, vmax = _to_lane_frame(polygon, angle).bounds
        width = vmax - vmin
        if width < best[0] - 1e-9:
            best = (width, angle)
    return math.degrees(best[1]) % 180.0


def _intervals(frame: Polygon, v: float, umin: float, umax: float) -> list[tuple[float, float]]:
    cut = frame.intersection(LineString([(umin - 1.0, v), (umax + 1.0, v)]))
    parts = [g for g in getattr(cut, "geoms", [cut]) if isinstance(g, LineString)]
    out = []
    for g in parts:
        xs = [x for x, _ in g.coords]
        a, b = min(xs), max(xs)
        if b - a > MIN_LANE_M:
            out.append((a, b))
    return sorted(out)


# vertices whose offsets across the lanes differ by less than this (m) are taken as one
# event of the sweep: an edge that rises less than 1 cm over its length runs along the
# lanes (a step of the area's outline), as an edge drawn along a parallel of latitude
# does to within millimetres in the tangent plane
STEP_TOLERANCE_M = 0.01


def _snap_across(frame: Polygon, tolerance: float) -> tuple[Polygon, list[float]]:
    """The polygon with the ``v`` of its vertices snapped to clusters ``tolerance`` wide,
    and the clusters' ``v`` in increasing order (the events of the sweep)."""
    rings = [frame.exterior, *frame.interiors]
    vs = np.sort(np.concatenate([np.asarray(r.coords)[:, 1] for r in rings]))
    events: list[float] = []
    group = [float(vs[0])]
    for v in vs[1:]:
        if float(v) - group[-1] <= tolerance:
            group.append(float(v))
        else:
            events.append(float(np.mean(group)))
            group = [float(v)]
    events.append(float(np.mean(group)))
    grid = np.asarray(events)

    def snap(ring: Any) -> list[tuple[float, float]]:
        xy = np.asarray(ring.coords)
        k = np.clip(np.searchsorted(grid, xy[:, 1]), 1, len(grid) - 1) if len(grid) > 1 else 0
        if len(grid) > 1:
            lower, upper = grid[k - 1], grid[k]
            v = np.where(np.abs(xy[:, 1] - lower) <= np.abs(xy[:, 1] - upper), lower, upper)
        else:
            v = np.full(len(xy), grid[0])
        return [(float(u), float(w)) for u, w in zip(xy[:, 0], v, strict=True)]

    snapped = Polygon(snap(frame.exterior), [snap(r) for r in frame.interiors])
    if not snapped.is_valid or abs(snapped.area - frame.area) > 1e-3 * frame.area:
        return frame, events  # snapping broke the outline: sweep the polygon as drawn
    return snapped, events


def _edge_interval(piece: Polygon, v: float, tolerance: float) -> tuple[float, float]:
    """The ``u`` extent of the vertices of ``piece`` (a slab's trapezoid) on ``v``."""
    xy = np.asarray(piece.exterior.coords)
    on = np.abs(xy[:, 1] - v) <= tolerance
    if not np.any(on):
        return (math.nan, math.nan)
    return (float(xy[on, 0].min()), float(xy[on, 0].max()))


def _decompose(frame: Polygon) -> list[tuple[Polygon, float, float]]:
    """Cells ``(polygon, v_low, v_high)`` in the lane frame: a cell of slabs whose
    trapezoids join edge to edge, cut where the sweep's intervals split or merge (a
    hole, a bay) *and* where an interval's end jumps (a step of the outline along the
    lanes), so that each cell's lanes can be spread over its own extent across them."""
    snapped, events = _snap_across(frame, STEP_TOLERANCE_M)
    umin, _, umax, _ = snapped.bounds
    eps = 1e-9 * max(1.0, umax - umin, events[-1] - events[0])
    # the slabs between consecutive events hold no vertex inside: each of their pieces
    # is a trapezoid, bottom edge on the lower event, top edge on the upper
    slabs: list[list[tuple[Polygon, tuple[float, float], tuple[float, float]]]] = []
    for lo, hi in zip(events[:-1], events[1:], strict=True):
        cut = snapped.intersection(shapely.box(umin - 1.0, lo, umax + 1.0, hi))
        pieces = [g for g in getattr(cut, "geoms", [cut]) if isinstance(g, Polygon) and g.area > 0]
        slabs.append(
            [
                (g, _edge_interval(g, lo, 1e3 * eps), _edge_interval(g, hi, 1e3 * eps))
                for g in pieces
            ]
        )
    cells: list[tuple[list[Polygon], float, float]] = []
    open_: dict[int, int] = {}  # piece of the previous slab -> its cell
    for s, pieces in enumerate(slabs):
        lo, hi = events[s], events[s + 1]
        now: dict[int, int] = {}
        previous = slabs[s - 1] if s > 0 else []
        for j, (piece, bottom, _) in enumerate(pieces):
            joined = [
                i
                for i, (_, _, top) in enumerate(previous)
                if i in open_
                and abs(top[0] - bottom[0]) <= 1e3 * eps
                and abs(top[1] - bottom[1]) <= 1e3 * eps
            ]
            if len(joined) == 1:
                c = open_.pop(joined[0])
                members, low, _ = cells[c]
                cells[c] = ([*members, piece], low, hi)
            else:
                cells.append(([piece], lo, hi))
                c = len(cells) - 1
            now[j] = c
        open_ = now
    return [(shapely.union_all(members), low, high) for members, low, high in cells]


def _sweep(
    cell: list[Row], reverse_order: bool, first_forward: bool
) -> list[tuple[tuple[float, float], tuple[float, float]]]:
    """The lanes of a cell as ``((u, v) start, (u, v) end)``, back and forth."""
    rows = cell[::-1] if reverse_order else cell
    out = []
    for k, (v, (a, b)) in enumerate(rows):
        forward = (k % 2 == 0) == first_forward
        out.append(((a, v), (b, v)) if forward else ((b, v), (a, v)))
    return out


@dataclass(frozen=True)
class LaneOptions:
    """How to lay the lanes of an area (see the module docstring).

    Attributes
    ----------
    spacing_m : float
        The largest distance between neighbouring lanes (m).
    angle_deg : float or None
        The lanes' bearing (deg, from north towards east); ``None``: the fewest lanes.
    turn_around_distance_m : float
        The run-out past the area's edge at both ends of every lane (m).
    entry_corner : {"north-west", "north-east", "south-west", "south-east"} or None
        The corner of the area's bounding box nearest to the first lane's start.
    depth_m : float or None
        The lanes' depth (m, down); or ``altitude_m`` (m above the sea floor) with
        ``seafloor_depth_m`` (m, a constant depth: the only sea floor accepted).
    max_lanes : int or None
        A bound on the number of lanes before any is clipped (the caller's bound on
        the work).
    stretch_lanes : bool
        Stretch each lane along a slanted edge to the ends of its band
        (:func:`_band_interval`: every point within half a spacing of a lane, lane ends
        outside the drawn area by up to ``h cot(angle)``); ``False``: every lane ends
        at the area's edge, and slivers along slanted edges stay beyond half a spacing.
    """

    spacing_m: float
    angle_deg: float | None = None
    turn_around_distance_m: float = 0.0
    entry_corner: EntryCorner | None = None
    depth_m: float | None = None
    altitude_m: float | None = None
    seafloor_depth_m: float | None = None
    max_lanes: int | None = None
    stretch_lanes: bool = True


def _lane_depth(field: str, options: LaneOptions) -> float:
    """The lanes' depth (m) from ``depth_m``, or ``altitude_m`` over ``seafloor_depth_m``."""
    depth_m, altitude_m, seafloor_depth_m = (
        options.depth_m,
        options.altitude_m,
        options.seafloor_depth_m,
    )
    if altitude_m is None:
        if depth_m is None or not math.isfinite(depth_m) or depth_m < 0:
            raise ModelError(
                f"{field}.depth_m", "give the lane depth (m, at least 0) or altitude_m"
            )
        if seafloor_depth_m is not None:
            raise ModelError(f"{field}.seafloor_depth_m", "only with altitude_m (altitude mode)")
        return float(depth_m)
    if depth_m is not None:
        raise ModelError(f"{field}.depth_m", "give depth_m or altitude_m, not both")
    if not math.isfinite(altitude_m) or altitude_m <= 0:
        raise ModelError(f"{field}.altitude_m", "must be a positive finite number")
    if seafloor_depth_m is None or not math.isfinite(seafloor_depth_m):
        raise ModelError(
            f"{field}.seafloor_depth_m",
            "altitude mode needs the sea floor: a constant depth (m) is accepted",
        )
    depth = float(seafloor_depth_m) - float(altitude_m)
    if depth < 0:
        raise ModelError(f"{field}.altitude_m", "puts the lanes above the sea surface")
    return depth


def plan_lanes(area: Area, options: LaneOptions) -> LanePattern:
    """The lanes of ``area`` laid as ``options`` say (see the module docstring); lengths
    in m, angles in deg."""
    f = area.field
    spacing_m, turn_around_distance_m = options.spacing_m, options.turn_around_distance_m
    if not math.isfinite(spacing_m) or spacing_m <= 0:
        raise ModelError(f"{f}.lane_spacing_m", "must be a positive finite number")
    if not math.isfinite(turn_around_distance_m) or turn_around_distance_m < 0:
        raise ModelError(f"{f}.turn_around_distance_m", "must be a finite number, at least 0")
    depth = _lane_depth(f, options)
    if options.angle_deg is not None and not math.isfinite(options.angle_deg):
        raise ModelError(f"{f}.lane_angle_deg", "must be finite")
    polygon = area.polygon
    angle = (
        fewest_lanes_angle_deg(polygon)
        if options.angle_deg is None
        else float(options.angle_deg) % 360.0
    )
    rad = math.radians(angle)
    frame = _to_lane_frame(polygon, rad)
    _, vmin, _, vmax = frame.bounds
    ratio = (vmax - vmin) / spacing_m
    if not math.isfinite(ratio) or ratio > MAX_COUNTABLE_LANES:
        # a spacing of 5e-324 m (schema-valid) made the ratio infinite, whose ceiling
        # raised OverflowError
        raise ModelError(
            f"{f}.lane_spacing_m",
            f"too small for the area: over {MAX_COUNTABLE_LANES:.0e} lanes",
        )
    n = max(1, math.ceil(ratio - 1e-9))
    if options.max_lanes is not None and n > options.max_lanes:
        raise ModelError(
            f"{f}.lane_spacing_m",
            f"{n} lanes exceed the limit of {options.max_lanes}: widen the spacing or split "
            "the area",
        )
    cells, offsets = _cell_rows(frame, spacing_m, options, f)
    lanes, flown = _fly_cells(cells, polygon, rad, options.entry_corner)
    return LanePattern(
        area=area,
        angle_deg=angle,
        spacing_m=float(spacing_m),
        lane_offset_m=max(offsets),
        turn_around_distance_m=float(turn_around_distance_m),
        depth_m=depth,
        altitude_m=None if options.altitude_m is None else float(options.altitude_m),
        lanes=tuple(lanes),
        cells=len(cells),
        cell_offsets_m=tuple(offsets[order] for order in flown),
    )


def _cell_rows(
    frame: Polygon, spacing_m: float, options: LaneOptions, field: str
) -> tuple[list[list[Row]], list[float]]:
    """The lane lines of each cell (in the lane frame) and each cell's offset (m).

    Each cell's lanes are spread over its own extent across them, half an offset inside
    its edges: one set of lines for the whole area left the cell beyond a step (the
    lower arm of an L) up to a whole offset from its nearest lane."""
    umin, _, umax, _ = frame.bounds
    max_lanes = options.max_lanes
    cells: list[list[Row]] = []
    offsets: list[float] = []
    total = 0
    for cell, low, high in sorted(_decompose(frame), key=lambda c: (c[1], c[0].bounds[0])):
        count = max(1, math.ceil((high - low) / spacing_m - 1e-9))
        total += count
        if max_lanes is not None and total > max_lanes:
            raise ModelError(
                f"{field}.lane_spacing_m",
                f"over {max_lanes} lanes (the limit) in the area's cells: widen the spacing "
                "or split the area",
            )
        step = (high - low) / count
        rows = []
        for k in range(count):
            v = low + (k + 0.5) * step
            # the lane is the area's own interval on the line (the cell was found on the
            # outline snapped by STEP_TOLERANCE_M), the one that overlaps the cell's
            mine = _intervals(cell, v, umin, umax)
            if not mine:
                continue
            a, b = mine[0][0], mine[-1][1]
            found = [i for i in _intervals(frame, v, umin, umax) if min(i[1], b) - max(i[0], a) > 0]
            if found:
                own = max(found, key=lambda i: min(i[1], b) - max(i[0], a))
                if options.stretch_lanes:
                    own = _band_interval(frame, cell, own, v, (low, high, step))
                rows.append((v, own))
        if rows:
            cells.append(rows)
            offsets.append(step)
    if not cells:
        raise ModelError(f"{field}.lane_spacing_m", "no lane crosses the area")
    return cells, offsets


def _band_interval(
    frame: Polygon,
    cell: Polygon,
    own: tuple[float, float],
    v: float,
    extent: tuple[float, float, float],
) -> tuple[float, float]:
    """The lane on line ``v`` stretched along it to the ends of its band (the strip of
    the cell within half an offset of the line), but never into a hole.

    Where an edge is slanted to the lanes, the band reaches past the area's own interval
    on the line by up to ``h cot(angle)`` (``h`` half the offset), and the points there
    were up to ``h / sin(angle)`` from the lane's end: at 20 deg, 0.6 to 1.9 % of the
    concave test areas beyond half a spacing.  Reaching the band's ends puts every
    point of the band within ``h`` of the lane, at the price of lane ends outside the
    drawn area over a slanted outer edge (as the run-outs are).  Not into a hole (an
    island): there the lane stops at the hole's edge.  Stretches under
    :data:`STEP_TOLERANCE_M` are left out (an edge drawn square in latitude and
    longitude is off square by a fraction of a millimetre in the tangent plane)."""
    low, high, step = extent
    band = shapely.box(
        frame.bounds[0] - 1.0,
        max(low, v - 0.5 * step),
        frame.bounds[2] + 1.0,
        min(high, v + 0.5 * step),
    )
    piece = cell.intersection(band)
    if piece.is_empty:
        return own
    a, b = own
    reach_a, _, reach_b, _ = piece.bounds
    holes = [Polygon(ring) for ring in frame.interiors]
    if reach_b - b > STEP_TOLERANCE_M:
        stretch = LineString([(b, v), (reach_b, v)])
        for hole in holes:
            met = stretch.intersection(hole)
            if not met.is_empty:
                reach_b = min(reach_b, met.bounds[0])
        b = max(b, reach_b)
    if a - reach_a > STEP_TOLERANCE_M:
        stretch = LineString([(reach_a, v), (a, v)])
        for hole in holes:
            met = stretch.intersection(hole)
            if not met.is_empty:
                reach_a = max(reach_a, met.bounds[2])
        a = min(a, reach_a)
    return (a, b)


def _fly_cells(
    cells: list[list[Row]], polygon: Polygon, rad: float, entry_corner: EntryCorner | None
) -> tuple[list[Lane], list[int]]:
    """The lanes in the order flown (NED), and the cells' indices in that order: each
    cell entered at the lane end nearest to where the last one ended, the first at the
    one nearest the entry corner (or the first cell's low-u end)."""
    minx, miny, maxx, maxy = polygon.bounds
    corner_ne = {
        "north-west": (maxx, miny),
        "north-east": (maxx, maxy),
        "south-west": (minx, miny),
        "south-east": (minx, maxy),
    }[entry_corner or "south-west"]
    here = np.array(_to_lane_frame_point(corner_ne, rad))
    if entry_corner is None:
        here = np.array([cells[0][0][1][0], cells[0][0][0]])
    lanes: list[Lane] = []
    flown: list[int] = []
    todo = list(range(len(cells)))
    while todo:
        best = None
        for c in todo:
            for reverse_order in (False, True):
                for first_forward in (True, False):
                    sweep = _sweep(cells[c], reverse_order, first_forward)
                    d = float(np.linalg.norm(np.array(sweep[0][0]) - here))
                    if best is None or d < best[0] - 1e-9:
                        best = (d, c, sweep)
        assert best is not None
        _, c, sweep = best
        todo.remove(c)
        flown.append(c)
        cell_index = len(flown) - 1
        for (ua, va), (ub, vb) in sweep:
            lanes.append(
                Lane(_from_lane_frame(ua, va, rad), _from_lane_frame(ub, vb, rad), cell_index)
            )
        here = np.array(sweep[-1][1])
    return lanes, flown


def _to_lane_frame_point(p: tuple[float, float], angle_rad: float) -> tuple[float, float]:
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return (c * p[0] + s * p[1], -s * p[0] + c * p[1])


def lanes_geometry(pattern: LanePattern) -> shapely.MultiLineString:
    """The lanes over the area (run-outs excluded) as one shapely geometry."""
    return shapely.MultiLineString([[lane.start, lane.end] for lane in pattern.lanes])
