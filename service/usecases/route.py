"""The route use-cases: a route through waypoints (``POST /v1/missions/route``,
``auvplan route``), and its mission files (``POST /v1/exports/routes/{file}``).

:func:`run` serves a :class:`~service.schemas.route.RouteRequest` (the kind ``route``):
the waypoints to local NED (:func:`missions.waypoint_route.local_waypoints`), the route
planned leg by leg (:mod:`missions.waypoint_route`), the answer in the schema's shape
(each leg as a survey's, with its status, closed-loop figures and segments).
:func:`run_file` renders one of its mission files (the kind ``route_export``).  The only
place that converts a route request.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from missions.exports.formats import ExportOptions
from missions.exports.moos_bhv import MoosGrid
from missions.geodesy import GeoOrigin, ned_to_geodetic
from missions.route import DEFAULT_SPACING_M, Route
from missions.waypoint_route import (
    GeodeticWaypoint,
    KinematicRouteOptions,
    RouteLeg,
    RouteOptions,
    Waypoint,
    WaypointRoute,
    local_waypoints,
    mission_route,
    plan_route,
)
from models.physical_actuators import PhysicalActuatorSet
from models.plant import Plant
from models.se3 import rotation_to_euler_zyx
from models.vehicle import ModelError
from planning.maneuvers.library import LibraryOptions
from planning.maneuvers.planner import PhysicalPlan, PhysicalPlanOptions
from planning.planner import Limits
from service.registry import FileResponse
from service.schemas.route import RouteLegOut, RouteRequest, RouteResponse, RouteWaypointOut
from service.schemas.survey import GeoPoint
from service.usecases.convert import DomainError, constant_fields, to_plant
from service.usecases.physical_plan import (
    DEFAULT_CRUISE_RPM,
    no_cruise_for_kinematic,
    physical_plan_response,
)
from service.usecases.plan import pose_out, samples_out, segment_out, verification_out
from service.usecases.tracking_io import tracking_options, tracking_out
from tracking.verification import FRAGILE_M


def route_waypoints(
    request: RouteRequest, surface_altitude_m: float = 0.0
) -> tuple[list[Waypoint], GeoOrigin | None]:
    """The request's waypoints in local NED and the origin of that frame (the sea surface
    at ``surface_altitude_m`` on the ellipsoid); a :class:`DomainError` names the
    waypoint (a depth above the surface, a latitude or longitude out of range) or
    ``origin`` (the two forms mixed without one)."""
    given: list[Waypoint | GeodeticWaypoint] = []
    for k, w in enumerate(request.waypoints):
        heading = None if w.heading_deg is None else math.radians(w.heading_deg)
        if w.position is not None:
            if w.position[2] < 0.0:
                raise DomainError(
                    f"waypoints[{k}].position",
                    "the depth (the third coordinate) must be at least 0 (m, down)",
                )
            p = w.position
            given.append(Waypoint((p[0], p[1], p[2]), heading))
        else:
            assert w.latitude_deg is not None and w.longitude_deg is not None
            assert w.depth_m is not None
            given.append(GeodeticWaypoint(w.latitude_deg, w.longitude_deg, w.depth_m, heading))
    origin = None
    if request.origin is not None:
        origin = GeoOrigin(
            request.origin.latitude_deg,
            request.origin.longitude_deg,
            surface_altitude_m,
            field="origin",
        )
    return local_waypoints(given, origin, surface_altitude_m=surface_altitude_m)


def route_plant(request: RouteRequest) -> tuple[Plant, RouteOptions]:
    """The plant (:func:`~service.usecases.convert.to_plant`) and the route's options: a
    physical set's cruise, margin and tracking, or a reduced model's limits, profile,
    segment budget and tracking."""
    plant = to_plant(request)
    options: RouteOptions
    if isinstance(plant.actuators, PhysicalActuatorSet):
        rpm = DEFAULT_CRUISE_RPM if request.cruise_rpm is None else request.cruise_rpm
        options = PhysicalPlanOptions(
            library=LibraryOptions(cruise_rpm=rpm, control_margin=request.control_margin),
            tracking=tracking_options(request.tracking),
        )
        return plant, options
    constant_fields(plant.actuators, plant.vehicle)
    no_cruise_for_kinematic(request.cruise_rpm, "route")
    if request.limits is None:
        raise DomainError(
            "limits", "required for a kinematic route: max_speed_mps and max_angular_rate_radps"
        )
    options = KinematicRouteOptions(
        limits=Limits(request.limits.max_speed_mps, request.limits.max_angular_rate_radps),
        profile=request.profile,
        segment_budget=request.turn_segment_budget,
        tracking=tracking_options(request.tracking),
    )
    return plant, options


def build_route(
    request: RouteRequest, surface_altitude_m: float = 0.0
) -> tuple[WaypointRoute, Plant, GeoOrigin | None]:
    """The planned route of a request, its plant and its geodetic origin; a bad waypoint,
    a cruise the library cannot hold or a vehicle without one is a
    :class:`~service.usecases.convert.DomainError` naming the field."""
    waypoints, origin = route_waypoints(request, surface_altitude_m)
    plant, options = route_plant(request)
    return plan_route(plant, waypoints, options), plant, origin


def _leg_out(leg: RouteLeg, plant: Plant, gains: bool) -> RouteLegOut:
    """A leg as a survey's leg is given: its plan's status and reason, its segments (a
    physical set's trims and maneuvers, commands in rpm and degrees), its closed-loop
    figures, and with ``gains`` its samples and feedback."""
    p = leg.plan
    if isinstance(p, PhysicalPlan):
        actuators = plant.actuators
        assert isinstance(actuators, PhysicalActuatorSet)
        out = physical_plan_response(p, actuators, 0.0, include_gains=gains)
        per_internal = np.asarray(actuators.api_per_internal, dtype=float)
        controller = None if p.tracking is None else p.tracking.in_units(per_internal)
        word = p.word or None
        segments = out.segments
        verification = verification_out(None, p.tracking_verification, controller, positions=gains)
        samples = out.samples if gains else None
        tracking = out.tracking if gains else None
    else:
        word = None
        segments = [segment_out(s) for s in p.segments]
        verification = verification_out(
            p.verification, p.tracking_verification, p.tracking, positions=gains
        )
        samples = samples_out(p.samples) if gains else None
        tracking = tracking_out(p.tracking, True) if gains else None
    return RouteLegOut(
        index=leg.index,
        status=p.status,
        reason=p.reason,
        needs_refinement=leg.needs_refinement,
        loops=leg.loops,
        note=leg.note,
        word=word,
        t_start_s=leg.t_start_s,
        duration_s=p.total_duration_s,
        start=pose_out(p.start_pose),
        goal=pose_out(p.goal_pose),
        segments=segments,
        verification=verification,
        samples=samples,
        tracking=tracking,
    )


def _waypoints_out(
    request: RouteRequest, route: WaypointRoute, origin: GeoOrigin | None
) -> list[RouteWaypointOut]:
    positions = np.array([pose[:3, 3] for pose in route.poses])
    geodetic = None if origin is None else ned_to_geodetic(positions, origin)
    return [
        RouteWaypointOut(
            position=[float(v) for v in pose[:3, 3]],
            latitude_deg=None if geodetic is None else float(geodetic[k, 0]),
            longitude_deg=None if geodetic is None else float(geodetic[k, 1]),
            heading_deg=math.degrees(float(rotation_to_euler_zyx(pose[:3, :3])[2])),
            heading_given=request.waypoints[k].heading_deg is not None,
        )
        for k, pose in enumerate(route.poses)
    ]


def route_response(
    request: RouteRequest,
    route: WaypointRoute,
    plant: Plant,
    origin: GeoOrigin | None,
    t0: float,
) -> RouteResponse:
    """The JSON answer of a route."""
    gains = request.tracking.include_gains
    legs = [_leg_out(leg, plant, gains) for leg in route.legs]
    fragile = [
        leg.index
        for leg in legs
        if leg.status == "planned"
        and leg.verification is not None
        and leg.verification.closed_loop is not None
        and leg.verification.closed_loop.robust is False
    ]
    notes = list(route.notes)
    if fragile:
        notes.append(
            f"{len(fragile)} leg(s) flown only nominally (a disturbed case fails or ends more "
            f"than {FRAGILE_M:g} m off; each leg's reason names them): "
            + ", ".join(map(str, fragile))
        )
    actuators = plant.actuators
    units = (
        list(actuators.api_units)
        if isinstance(actuators, PhysicalActuatorSet)
        else list(actuators.units)
    )
    return RouteResponse(
        fluid=request.fluid,
        origin=None
        if origin is None
        else GeoPoint(latitude_deg=origin.latitude_deg, longitude_deg=origin.longitude_deg),
        input_names=list(actuators.names),
        input_units=units,
        waypoints=_waypoints_out(request, route, origin),
        legs=legs,
        total_duration_s=route.total_duration_s,
        needs_refinement=list(route.needs_refinement),
        planned=route.planned,
        looping=[leg.index for leg in route.legs if leg.loops],
        not_robust=fragile,
        notes=notes,
        elapsed_s=time.perf_counter() - t0,
    )


def run(request: RouteRequest) -> RouteResponse:
    """Serve a route request (:mod:`missions.waypoint_route`)."""
    t0 = time.perf_counter()
    route, plant, origin = build_route(request)
    return route_response(request, route, plant, origin, t0)


def route_origin(
    request: RouteRequest, latitude_deg: float | None, longitude_deg: float | None
) -> None:
    """A route's files need a geodetic origin: the request's (``origin``, or its
    geodetic waypoints'), or the query's for a local route with none; refused both ways
    before the route is planned."""
    own = request.origin is not None or any(w.position is None for w in request.waypoints)
    if own and (latitude_deg is not None or longitude_deg is not None):
        raise DomainError(
            "query.latitude_deg",
            "the route has its own origin (origin, or its geodetic waypoints): leave it out",
        )
    if not own and (latitude_deg is None or longitude_deg is None):
        raise DomainError(
            "query.latitude_deg",
            "the route's waypoints are local and it has no origin: give latitude_deg and "
            "longitude_deg (or the request's origin)",
        )


def route_waypoints_for_files(
    request: RouteRequest,
    *,
    latitude_deg: float | None = None,
    longitude_deg: float | None = None,
    surface_altitude_m: float = 0.0,
    spacing_m: float = DEFAULT_SPACING_M,
) -> Route:
    """The waypoints the mission files of a route hold (:func:`missions.waypoint_route.
    mission_route`): its waypoints exactly, the legs sampled ``spacing_m`` apart at most,
    at the request's origin, or at ``latitude_deg``, ``longitude_deg`` for a local
    route without one; the sea surface ``surface_altitude_m`` on the ellipsoid."""
    from service.usecases.exports import geo_origin

    route_origin(request, latitude_deg, longitude_deg)
    route, _, origin = build_route(request, surface_altitude_m)
    if origin is None:
        origin = geo_origin(latitude_deg, longitude_deg, surface_altitude_m)
    try:
        return mission_route(route, origin, spacing_m=spacing_m)
    except ModelError as exc:
        if exc.field != "waypoint_spacing_m":
            raise
        raise DomainError("query.waypoint_spacing_m", exc.reason) from exc


def run_file(request: RouteRequest, *, export: dict[str, Any]) -> FileResponse:
    """The route as the mission file ``export["file_name"]`` (the kind ``route_export``):
    :func:`route_waypoints_for_files` with ``export``'s ``latitude_deg``,
    ``longitude_deg``, ``surface_altitude_m`` and ``spacing_m``, rendered with its
    ``moos_grid``."""
    from service.usecases.exports import export_format

    fmt = export_format(export["file_name"])
    files = route_waypoints_for_files(
        request,
        latitude_deg=export.get("latitude_deg"),
        longitude_deg=export.get("longitude_deg"),
        surface_altitude_m=float(export.get("surface_altitude_m", 0.0)),
        spacing_m=float(export.get("spacing_m", DEFAULT_SPACING_M)),
    )
    grid: MoosGrid = "local" if export.get("moos_grid") == "local" else "utm"
    return FileResponse(
        text=fmt.render(files, ExportOptions(moos_grid=grid)), media_type=fmt.media_type
    )
