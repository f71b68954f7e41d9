"""Routes through waypoints, as mission tools send them (issue 25, item 5).

A route is a list of waypoints, each a position in local NED (m; the third coordinate
the depth, positive down) and, optionally, the heading (rad, from north towards east)
to pass it with.  The route is the flyable path through them, one planned *leg* from
each waypoint to the next:

- **physical actuators** (a propeller and fins, :mod:`planning.maneuvers`): each leg is
  :func:`~planning.maneuvers.planner.plan_physical` from the waypoint's pose to the
  next one's, both on the cruise trim, so the vehicle passes every waypoint at cruise
  speed without stopping and the legs join on the straight trim exactly.  A heading
  not given is chosen along the bisector of the incoming and outgoing legs' horizontal
  directions, so the vehicle passes the waypoint turning as much before it as after;
  at a corner gentler than twice :func:`least_turn_rad`, at a straight-through
  waypoint and at the ends, that room outside the corner instead (a turn block turns
  no less than its two maneuvers do, and a goal on the line ahead at another heading
  is reached by no word of turn blocks without a loop: :func:`chosen_courses`).  The
  chosen heading is the
  straight run's *course*: its yaw is the course less the straight run's drift (the
  propeller's torque rolls it, 0.011 deg at 1250 rpm), as a survey's lanes
  (:mod:`missions.physical_survey`); a heading given is the yaw itself.
- **reduced models** (:func:`planning.planner.plan_motion`): each leg rest to rest, as
  their plans are, at rest at every waypoint with the heading given or chosen as above.

A waypoint that the vehicle cannot reach from the previous one within its turn radius
(closer than the turn needs for the heading change) is reached the longer way: the
physical planner's words with a loop (:mod:`planning.maneuvers.words`).  The vehicle
flies past it and rejoins it, and the leg says so in its note: a leg *loops* where
the heading it sweeps exceeds the heading change between its two ends by more than
:data:`LOOP_SWEEP_RAD` (half a turn and 10 deg: a turn-around sweeps half a turn, a
lane change twice its angle; a loop sweeps a whole turn more).

Every leg is flown in closed loop with its own gains (the plans' verification); a leg
that cannot be planned or flown is flagged ``needs_refinement`` with its reason, and
the route goes on from the next waypoint, as a survey does.  The route's waypoints,
times and samples go to the mission files as a survey's do
(:func:`route_table`, :func:`missions.route.route_from_table`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from missions.exports.table import TrajectoryTable
from missions.geodesy import GeoOrigin, geodetic_to_ned
from missions.route import DEFAULT_SPACING_M, Route, route_from_table
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, rotation_to_euler_zyx
from models.vehicle import ModelError
from planning.maneuvers.library import ManeuverLibrary, maneuver_library
from planning.maneuvers.planner import PhysicalPlan, PhysicalPlanOptions, plan_physical
from planning.maneuvers.words import TURN_SIDES, compose_all, turn_block
from planning.planner import Limits, Plan, plan_motion
from planning.timescaling import Profile
from tracking import TrackingOptions

Array = NDArray[np.float64]

MIN_WAYPOINTS = 2
# a leg loops (flies past its goal and rejoins it) where it sweeps this much more heading
# than its two ends differ by (rad): half a turn and 10 deg
LOOP_SWEEP_RAD = math.pi + math.radians(10.0)
# horizontal distances below this (m) give no direction to choose a heading from
NO_DIRECTION_M = 1e-9


@dataclass(frozen=True)
class Waypoint:
    """A waypoint: ``position_ned`` (m; north, east, depth) and the ``heading_rad`` (yaw,
    rad, from north towards east) to pass it with, or ``None`` to choose one."""

    position_ned: tuple[float, float, float]
    heading_rad: float | None = None


@dataclass(frozen=True)
class KinematicRouteOptions:
    """A reduced model's route: the plans' ``limits``, ``profile``, the kinematic
    motions a leg may use (``segment_budget``) and the ``tracking`` options."""

    limits: Limits
    profile: Profile = "cubic"
    segment_budget: int = 5
    tracking: TrackingOptions | None = None
    seed: int = 0


RouteOptions = PhysicalPlanOptions | KinematicRouteOptions


@dataclass(frozen=True)
class RouteLeg:
    """The leg from waypoint ``index`` to waypoint ``index + 1``: its plan (absolute
    poses, times from the leg's start), its start time in the route (s), whether it
    needs the OCP, whether it loops (flies past its goal and rejoins it) and a note."""

    index: int
    plan: Plan | PhysicalPlan
    t_start_s: float
    needs_refinement: bool
    loops: bool
    note: str


@dataclass(frozen=True)
class WaypointRoute:
    """A route: the waypoints as given, the pose (4x4, NED) each is passed with, the
    legs, the route's duration (s), the legs needing refinement and notes."""

    waypoints: tuple[Waypoint, ...]
    poses: tuple[Array, ...]
    legs: tuple[RouteLeg, ...]
    total_duration_s: float
    needs_refinement: tuple[int, ...]
    notes: tuple[str, ...] = field(default_factory=tuple)

    @property
    def planned(self) -> bool:
        return not self.needs_refinement


@dataclass(frozen=True)
class GeodeticWaypoint:
    """A waypoint in latitude and longitude (deg, WGS 84) and depth below the sea surface
    (m), as the surveys take them (:mod:`missions.geodesy`), and the ``heading_rad`` to
    pass it with, or ``None``."""

    latitude_deg: float
    longitude_deg: float
    depth_m: float
    heading_rad: float | None = None


def local_waypoints(
    points: Sequence[Waypoint | GeodeticWaypoint],
    origin: GeoOrigin | None,
    field_name: str = "waypoints",
    *,
    surface_altitude_m: float = 0.0,
) -> tuple[list[Waypoint], GeoOrigin | None]:
    """The waypoints in local NED and the geodetic origin of that frame.  Local waypoints
    are taken as NED at ``origin`` (or in a frame of no stated origin, where ``origin``
    is ``None`` and every waypoint is local); geodetic ones are converted at ``origin``,
    by default the first waypoint (when every waypoint is geodetic, as a drawn survey
    area's origin is its first vertex; its sea surface at ``surface_altitude_m``, m, on
    the ellipsoid).  Mixing the two without an origin is a
    :class:`~models.vehicle.ModelError` naming ``origin``."""
    geodetic = [k for k, p in enumerate(points) if isinstance(p, GeodeticWaypoint)]
    if geodetic and origin is None:
        if len(geodetic) < len(points):
            raise ModelError(
                "origin",
                "the waypoints mix local positions and latitude/longitude: give the origin "
                "of the local frame (latitude_deg, longitude_deg)",
            )
        first = points[0]
        assert isinstance(first, GeodeticWaypoint)
        origin = GeoOrigin(
            first.latitude_deg, first.longitude_deg, surface_altitude_m, field=f"{field_name}[0]"
        )
    out: list[Waypoint] = []
    for k, p in enumerate(points):
        if isinstance(p, Waypoint):
            out.append(p)
            continue
        assert origin is not None
        GeoOrigin(p.latitude_deg, p.longitude_deg, field=f"{field_name}[{k}]")  # in range
        ned = geodetic_to_ned(p.latitude_deg, p.longitude_deg, p.depth_m, origin)[0]
        out.append(Waypoint((float(ned[0]), float(ned[1]), float(ned[2])), p.heading_rad))
    return out, origin


def check_waypoints(waypoints: Sequence[Waypoint], field_name: str = "waypoints") -> None:
    """:class:`~models.vehicle.ModelError` naming the waypoint for fewer than
    :data:`MIN_WAYPOINTS`, a coordinate or heading that is not finite, or two consecutive
    waypoints at the same place (a leg with no displacement)."""
    if len(waypoints) < MIN_WAYPOINTS:
        raise ModelError(field_name, f"a route needs at least {MIN_WAYPOINTS} waypoints")
    for k, w in enumerate(waypoints):
        if len(w.position_ned) != 3 or not all(math.isfinite(c) for c in w.position_ned):
            raise ModelError(f"{field_name}[{k}].position", "must be three finite numbers (m)")
        if w.heading_rad is not None and not math.isfinite(w.heading_rad):
            raise ModelError(f"{field_name}[{k}].heading_deg", "must be finite")
    for k in range(1, len(waypoints)):
        a = np.asarray(waypoints[k - 1].position_ned, dtype=float)
        b = np.asarray(waypoints[k].position_ned, dtype=float)
        if float(np.linalg.norm(b - a)) < NO_DIRECTION_M:
            raise ModelError(
                f"{field_name}[{k}]", f"at the same place as waypoint {k - 1}: no leg to plan"
            )


def _bearing(a: Array, b: Array) -> float | None:
    """The horizontal direction from ``a`` to ``b`` (rad), ``None`` straight above or
    below."""
    d = b[:2] - a[:2]
    if float(np.hypot(d[0], d[1])) < NO_DIRECTION_M:
        return None
    return math.atan2(float(d[1]), float(d[0]))


def chosen_courses(waypoints: Sequence[Waypoint], least_turn_rad: float = 0.0) -> list[float]:
    """The course (rad) at each waypoint where none is given.

    At a corner (the outgoing leg's horizontal direction less the incoming one's,
    ``alpha``) of at least twice ``least_turn_rad``: the bisector of the two directions,
    so that the vehicle turns ``alpha / 2`` before the waypoint and as much after it.  At
    a gentler corner, at a straight-through waypoint, and at the first and the last
    waypoint: ``least_turn_rad`` outside the corner from the incoming leg's direction
    (from the outgoing one's at the first waypoint), so that the legs on both sides turn
    at least that much (the physical planner's turn blocks turn no less than their two
    maneuvers do: the module docstring).  A waypoint straight above or below the one
    before takes the other leg's direction; a reversal (``alpha`` of half a turn) turns
    to starboard."""
    p = [np.asarray(w.position_ned, dtype=float) for w in waypoints]
    n = len(p)
    directions = [_bearing(p[k], p[k + 1]) for k in range(n - 1)]
    # a leg with no horizontal direction takes its neighbour's (0, north, if none has)
    for _ in range(n):
        for k, known in enumerate(directions):
            if known is None:
                before = directions[k - 1] if k > 0 else None
                after = directions[k + 1] if k + 1 < len(directions) else None
                directions[k] = before if before is not None else after
    d = [0.0 if x is None else x for x in directions]

    def corner(k: int) -> float:  # at waypoint k, 0 < k < n - 1
        return math.remainder(d[k] - d[k - 1], 2.0 * math.pi)

    def side(alpha: float) -> float:
        return -1.0 if alpha < 0.0 else 1.0

    out = []
    for k in range(n):
        if k == 0:
            out.append(d[0] - side(corner(1) if n > 2 else 0.0) * least_turn_rad)
        elif k == n - 1:
            out.append(d[-1] + side(corner(n - 2) if n > 2 else 0.0) * least_turn_rad)
        else:
            alpha = corner(k)
            if abs(alpha) >= 2.0 * least_turn_rad and abs(alpha) < math.pi - 1e-12:
                out.append(d[k - 1] + 0.5 * alpha)
            elif abs(alpha) >= math.pi - 1e-12:  # a reversal: the bisector to starboard
                out.append(d[k - 1] + 0.5 * math.pi)
            else:
                out.append(d[k - 1] - side(alpha) * least_turn_rad)
    return [math.remainder(c, 2.0 * math.pi) for c in out]


def _pose(position: Array, yaw_rad: float) -> Array:
    g = np.eye(4)
    g[:3, :3] = euler_zyx_to_rotation(0.0, 0.0, yaw_rad)
    g[:3, 3] = position
    return g


def waypoint_poses(
    waypoints: Sequence[Waypoint], drift_rad: float = 0.0, least_turn_rad: float = 0.0
) -> list[Array]:
    """The pose (4x4, NED) each waypoint is passed with: its position, and its heading
    given, or the course chosen (:func:`chosen_courses`) less ``drift_rad`` (the straight
    run's drift: its course is then the chosen one).  Roll and pitch are left to the
    planner (a physical plan passes with the trim's own)."""
    courses = chosen_courses(waypoints, least_turn_rad)
    return [
        _pose(
            np.asarray(w.position_ned, dtype=float),
            w.heading_rad if w.heading_rad is not None else courses[k] - drift_rad,
        )
        for k, w in enumerate(waypoints)
    ]


def swept_heading_rad(plan: Plan | PhysicalPlan) -> float:
    """The heading the leg's reference sweeps (rad): the sum of the absolute changes of
    its unwrapped yaw from sample to sample."""
    q = np.asarray(plan.samples.quaternion, dtype=float)
    if len(q) < 2:
        return 0.0
    w, x, y, z = q.T
    yaw = np.unwrap(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
    return float(np.sum(np.abs(np.diff(yaw))))


def _heading(pose: Array) -> float:
    return float(rotation_to_euler_zyx(pose[:3, :3])[2])


def _loops(plan: Plan | PhysicalPlan, start: Array, goal: Array) -> tuple[bool, float, float]:
    """Whether the leg loops (the module docstring), its swept heading and the heading
    change between its ends (rad)."""
    change = abs(math.remainder(_heading(goal) - _heading(start), 2.0 * math.pi))
    swept = swept_heading_rad(plan)
    return swept > change + LOOP_SWEEP_RAD, swept, change


def _leg(
    index: int, plan: Plan | PhysicalPlan, start: Array, goal: Array, t_start_s: float
) -> RouteLeg:
    needs = not plan.planned
    loops, swept, change = _loops(plan, start, goal)
    word = plan.word if isinstance(plan, PhysicalPlan) else f"{len(plan.segments)} motions"
    note = f"needs OCP refinement: {plan.reason}" if needs else word
    if loops and plan.samples.t_s.size:
        note += (
            f"; waypoint {index + 1} lies too close to waypoint {index} for the turn at "
            f"these headings: the leg flies past it and rejoins it, turning "
            f"{math.degrees(swept):.0f} deg where the headings differ by "
            f"{math.degrees(change):.0f} deg"
        )
    return RouteLeg(index, plan, t_start_s, needs, loops, note)


def _route(
    waypoints: Sequence[Waypoint],
    poses: list[Array],
    plans: list[Plan | PhysicalPlan],
    summary: str,
) -> WaypointRoute:
    legs: list[RouteLeg] = []
    t = 0.0
    for k, plan in enumerate(plans):
        legs.append(_leg(k, plan, poses[k], poses[k + 1], t))
        t += plan.total_duration_s
    needs = tuple(leg.index for leg in legs if leg.needs_refinement)
    notes = [summary]
    looping = [leg.index for leg in legs if leg.loops]
    if looping:
        notes.append(
            f"legs {looping} fly past their goal waypoint and rejoin it (too close for the "
            "turn at their headings): each says so"
        )
    if needs:
        notes.append(f"legs {list(needs)} are not flown: each says why")
    return WaypointRoute(tuple(waypoints), tuple(poses), tuple(legs), t, needs, tuple(notes))


# how far outside a gentle corner a heading is chosen, in the gentlest turn block's least
# turn (12.7 deg at 1250 rpm): legs between random waypoints 60 to 150 m apart, at the
# bisector, took up to 2.85 times the straight distance's time (11 of 48 looped: a goal on
# the line ahead, which no word of turn blocks reaches without a loop); turned 1.0 times
# it outside the corner, 1.22 times at most and none looped (1.5 times: 1.30)
TURN_ROOM = 1.25


def least_turn_rad(library: ManeuverLibrary) -> float:
    """The heading a physical route's chosen courses keep from each leg's direction
    (rad): :data:`TURN_ROOM` times the least turn of the library's gentlest turn block
    (its two maneuvers alone)."""
    least = [
        abs(compose_all(turn_block(library, side, 0.0)).heading_rad)
        for side in TURN_SIDES
        if library.has(side)
    ]
    return TURN_ROOM * min(least) if least else 0.0


def plan_physical_route(
    plant: Plant, waypoints: Sequence[Waypoint], options: PhysicalPlanOptions | None = None
) -> WaypointRoute:
    """The route through ``waypoints`` on ``plant`` (physical actuators) at the options'
    cruise: each leg a plan of trims and maneuvers, passing every waypoint on the
    straight trim (the module docstring).  Raises
    :class:`~planning.maneuvers.library.LibraryError` where the vehicle has no library
    at that cruise, :class:`~models.vehicle.ModelError` for bad waypoints."""
    options = options or PhysicalPlanOptions()
    check_waypoints(waypoints)
    library = maneuver_library(plant, options.library)
    velocity = library.velocity_ned_mps("straight")
    drift = math.atan2(float(velocity[1]), float(velocity[0]))
    poses = waypoint_poses(waypoints, drift, least_turn_rad(library))
    plans: list[Plan | PhysicalPlan] = [
        plan_physical(plant, a, b, options) for a, b in zip(poses[:-1], poses[1:], strict=True)
    ]
    radii = [library.trims[s].radius_m for s in ("port", "starboard") if library.has(s)]
    summary = (
        f"{len(waypoints)} waypoints, {len(plans)} legs on the {plant.actuators.names} at "
        f"{options.library.cruise_rpm:g} rpm, {float(np.hypot(*velocity[:2])):.3g} m/s "
        f"(turn radius {min(radii):.3g} m): every waypoint passed on the straight run; "
        f"headings not given along the bisector of the legs (at gentle corners and the "
        f"ends {math.degrees(least_turn_rad(library)):.3g} deg outside it), the straight "
        f"run's course there ({math.degrees(drift):.3g} deg of drift off its heading)"
    )
    return _route(waypoints, poses, plans, summary)


def plan_kinematic_route(
    plant: Plant, waypoints: Sequence[Waypoint], options: KinematicRouteOptions
) -> WaypointRoute:
    """The route through ``waypoints`` on ``plant`` (a reduced model): each leg a
    rest-to-rest kinematic plan (:func:`planning.planner.plan_motion`), at rest at every
    waypoint with its heading given or chosen (the module docstring)."""
    check_waypoints(waypoints)
    poses = waypoint_poses(waypoints)
    plans: list[Plan | PhysicalPlan] = [
        plan_motion(
            plant,
            a,
            b,
            options.limits,
            profile=options.profile,
            segment_budget=options.segment_budget,
            tracking=options.tracking,
            seed=options.seed,
        )
        for a, b in zip(poses[:-1], poses[1:], strict=True)
    ]
    summary = (
        f"{len(waypoints)} waypoints, {len(plans)} legs of kinematic motions in the "
        f"{plant.fluid} fluid, at rest at every waypoint; headings not given along the "
        "bisector of the legs"
    )
    return _route(waypoints, poses, plans, summary)


def plan_route(plant: Plant, waypoints: Sequence[Waypoint], options: RouteOptions) -> WaypointRoute:
    """:func:`plan_physical_route` or :func:`plan_kinematic_route`, by the options."""
    if isinstance(options, PhysicalPlanOptions):
        return plan_physical_route(plant, waypoints, options)
    return plan_kinematic_route(plant, waypoints, options)


def route_table(route: WaypointRoute) -> TrajectoryTable:
    """The legs as one table for the mission files: times from the route's start, a
    break at every leg's start (a waypoint of every file), each leg's first sample
    dropped where the leg before ends on it.  A leg with no samples (no plan at all)
    gives its two ends."""
    t: list[Array] = []
    position: list[Array] = []
    quaternion: list[Array] = []
    breaks: list[float] = []
    for leg in route.legs:
        s = leg.plan.samples
        if leg.index > 0:
            breaks.append(leg.t_start_s)
        if len(s.t_s) == 0:
            for pose in (leg.plan.start_pose, leg.plan.goal_pose):
                t.append(np.array([leg.t_start_s]))
                position.append(pose[:3, 3][None, :])
                quaternion.append(_quaternion(pose)[None, :])
            continue
        times = leg.t_start_s + np.asarray(s.t_s) - s.t_s[0]
        first = 1 if t and times[0] <= t[-1][-1] else 0
        t.append(times[first:])
        position.append(np.asarray(s.position)[first:])
        quaternion.append(np.asarray(s.quaternion)[first:])
    t_s = np.concatenate(t)
    order = np.argsort(t_s, kind="stable")
    n = len(t_s)
    return TrajectoryTable(
        t_s=t_s[order],
        position=np.concatenate(position)[order],
        quaternion=np.concatenate(quaternion)[order],
        velocity=np.full((n, 6), np.nan),
        controls=np.zeros((n, 0)),
        control_names=(),
        control_units=(),
        breaks_s=tuple(breaks),
    )


def _quaternion(pose: Array) -> Array:
    return np.asarray(
        Rotation.from_matrix(pose[:3, :3]).as_quat(canonical=True, scalar_first=True), dtype=float
    )


def mission_route(
    route: WaypointRoute, origin: GeoOrigin, *, spacing_m: float = DEFAULT_SPACING_M
) -> Route:
    """The waypoints the mission files hold (:func:`missions.route.route_from_table`):
    every route waypoint (a leg's start) kept exactly, the legs sampled at
    ``spacing_m``; the files' notes say which legs loop and which are not flown."""
    out = route_from_table(route_table(route), origin, spacing_m=spacing_m, name="route")
    extra = list(route.notes[1:])
    if route.needs_refinement:
        extra.append(
            f"legs {list(route.needs_refinement)} have no verified plan: their waypoints "
            "follow the unverified plan, or join the leg's ends directly"
        )
    return dataclasses.replace(out, notes=(*out.notes, *extra))
