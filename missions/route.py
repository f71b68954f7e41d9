"""Waypoints for a waypoint-following autopilot, from a timed trajectory.

Mission tools load waypoints, not trajectories.  A :class:`Route` keeps points of the
planned path at most ``spacing_m`` apart along it (and every segment or leg
boundary), drops those on a straight line between their neighbours (a transect keeps
its two ends), and says what an autopilot that flies straight lines from waypoint to
waypoint loses against the timed plan:

- the timing: a follower flies at its own speed, not the planned rest-to-rest speed
  profiles; the route keeps the mean planned speed of each stretch between waypoints
  (and the planned time of passage), which a format may carry;
- the path between waypoints: the straight lines stay within ``max_deviation_m`` of
  the planned path (measured at every sample);
- the attitude: a follower points its bow at the next waypoint, so motions whose
  heading is not along the direction of travel (surge in reverse, sway, turns in
  place) are not flown as planned; the route counts them.

Positions are local NED at :attr:`Route.origin`, the third coordinate the depth below
the sea surface (m); ``altitude_m``, where the mission holds an altitude above the sea
floor, is that altitude (m).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from missions.exports.table import TrajectoryTable
from missions.geodesy import GeoOrigin, ned_to_geodetic
from missions.lanes import LanePattern
from missions.survey import Survey
from models.trajectory import Trajectory
from models.vehicle import ModelError

Array = NDArray[np.float64]
ZMode = Literal["depth", "altitude"]

DEFAULT_SPACING_M = 10.0
# the capture radius the waypoint exports give a follower (m): MOOS-IvP's
# BHV_Waypoint capture_radius (its slip_radius four times it) and the QGC/ArduPilot
# acceptance radius.  A waypoint closer than this to the one before it is reached as
# soon as that one is, and a follower swings through a cluster of them (the connection
# between two cells was 10 waypoints in a 10 m box): such waypoints are merged
CAPTURE_RADIUS_M = 3.0
# a waypoint within this distance (m) of the line through its neighbours adds nothing
STRAIGHT_TOLERANCE_M = 1e-3
# heading and direction of travel further apart than this count as "not along the path"
OFF_AXIS_RAD = math.radians(30.0)
# below this horizontal speed (m/s) the direction of travel is undefined
STILL_MPS = 1e-3


@dataclass(frozen=True)
class Route:
    """Waypoints: ``position_ned (N, 3)`` (north, east, depth; m), no two consecutive ones
    closer than ``capture_radius_m`` (the radius a follower is given), planned time of
    passage ``t_s (N,)``, mean planned speed from the previous waypoint ``speed_mps
    (N,)`` (0 at the first), ``altitude_m (N,)`` above the sea floor or ``None``,
    ``quaternion (N, 4)`` ``(w, x, y, z)`` body (FRD) to NED as planned there."""

    name: str
    origin: GeoOrigin
    position_ned: Array
    quaternion: Array
    t_s: Array
    speed_mps: Array
    altitude_m: Array | None
    spacing_m: float
    capture_radius_m: float
    max_deviation_m: float
    off_axis_s: float
    notes: tuple[str, ...]

    @property
    def z_mode(self) -> ZMode:
        return "depth" if self.altitude_m is None else "altitude"

    @property
    def geodetic(self) -> Array:
        """``(N, 3)`` ``(latitude_deg, longitude_deg, depth_m)`` on WGS 84."""
        return ned_to_geodetic(self.position_ned, self.origin)

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @property
    def mean_speed_mps(self) -> float:
        """Path length over planned duration (m/s)."""
        length = float(np.sum(np.linalg.norm(np.diff(self.position_ned, axis=0), axis=1)))
        return length / self.duration_s if self.duration_s > 0 else 0.0


def _segment_distances(points: Array, a: Array, b: Array) -> Array:
    """Distances (m) of ``points (K, 3)`` from the segment ``a``-``b``."""
    ab = b - a
    length2 = float(ab @ ab)
    if length2 == 0.0:
        return np.linalg.norm(points - a, axis=1)
    s = np.clip((points - a) @ ab / length2, 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)


def _keep_in_stretch(position: Array, arc: Array, a: int, b: int, spacing: float) -> list[int]:
    """Waypoints of the samples ``a..b`` (both kept): at most ``spacing`` apart along the
    path, without those on a straight line between their neighbours."""
    if float(np.max(_segment_distances(position[a : b + 1], position[a], position[b]))) <= (
        STRAIGHT_TOLERANCE_M
    ):
        return [a, b]  # a straight stretch (a transect): its two ends
    keep = [a]
    for k in range(a + 1, b):
        if arc[k] - arc[keep[-1]] >= spacing - 1e-9 and arc[k] > arc[keep[-1]]:
            keep.append(k)
    keep.append(b)
    pruned = [keep[0]]
    for j in range(1, len(keep) - 1):
        p, q = pruned[-1], keep[j + 1]
        if float(np.max(_segment_distances(position[p : q + 1], position[p], position[q]))) > (
            STRAIGHT_TOLERANCE_M
        ):
            pruned.append(keep[j])
    pruned.append(b)
    return pruned


def _keep_indices(
    position: Array, t_s: Array, breaks_s: tuple[float, ...], spacing: float
) -> tuple[list[int], set[int]]:
    """Indices of the samples kept as waypoints: the ends, every break (segment or leg
    start), and within each stretch between them :func:`_keep_in_stretch`."""
    n = len(position)
    step = np.linalg.norm(np.diff(position, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(step)])
    must = sorted({0, n - 1, *(int(np.clip(np.searchsorted(t_s, t), 0, n - 1)) for t in breaks_s)})
    keep: list[int] = [0]
    for a, b in zip(must[:-1], must[1:], strict=True):
        keep.extend(_keep_in_stretch(position, arc, a, b, spacing)[1:])
    return keep, set(must)


def _merge_within(
    position: Array, keep: list[int], must: set[int], radius: float
) -> tuple[list[int], int]:
    """``keep`` without the waypoints closer than ``radius`` (m) to the last one kept, and
    how many were left out.  The first and the last stay, and a break (a leg or segment
    start, in ``must``) takes the place of an ordinary waypoint within the radius before
    it, so that a lane's ends stay exact; of two breaks within the radius the first
    stays.  A last waypoint within the radius takes the place of the one before it
    (unless that one is the first)."""
    out = [keep[0]]
    for k in keep[1:]:
        if float(np.linalg.norm(position[k] - position[out[-1]])) >= radius:
            out.append(k)
        elif k == keep[-1]:
            if len(out) > 1:
                out[-1] = k
            else:
                out.append(k)  # a route that ends where it starts keeps both
        elif k in must and out[-1] not in must and len(out) > 1:
            out[-1] = k
    return out, len(keep) - len(out)


def _off_axis_time(table: TrajectoryTable) -> float:
    """Seconds during which the bow and the direction of travel differ by more than
    :data:`OFF_AXIS_RAD` (or the vehicle turns on the spot), by forward differences."""
    if len(table.t_s) < 2:
        return 0.0
    w, x, y, z = np.asarray(table.quaternion, dtype=float).T
    bow = np.column_stack([1 - 2 * (y * y + z * z), 2 * (x * y + w * z)])[:-1]  # R[:2, 0]
    yaw = np.unwrap(np.arctan2(bow[:, 1], bow[:, 0]))
    dt = np.diff(table.t_s)
    step = np.diff(table.position[:, :2], axis=0)
    ok = dt > 0
    speed = np.zeros(len(dt))
    speed[ok] = np.linalg.norm(step[ok], axis=1) / dt[ok]
    turning = np.zeros(len(dt), dtype=bool)
    turning[:-1] = np.abs(np.diff(yaw)) > 1e-3 * np.maximum(dt[:-1], 1e-12)
    moving = speed > STILL_MPS
    cos = np.einsum("ij,ij->i", bow, step) / np.maximum(
        np.linalg.norm(step, axis=1) * np.linalg.norm(bow, axis=1), 1e-12
    )
    off = ok & ((moving & (cos < math.cos(OFF_AXIS_RAD))) | (~moving & turning))
    return float(np.sum(dt[off]))


def route_from_table(
    table: TrajectoryTable,
    origin: GeoOrigin,
    *,
    spacing_m: float = DEFAULT_SPACING_M,
    altitude_m: Array | None = None,
    name: str = "auvplan",
) -> Route:
    """The route of a sampled trajectory (see the module docstring).

    ``table.breaks_s`` (segment or leg starts) always become waypoints; ``altitude_m``
    (one per sample) is the altitude above the sea floor where the mission holds one."""
    if not math.isfinite(spacing_m) or spacing_m <= 0:
        raise ModelError("waypoint_spacing_m", "must be a positive finite number")
    if len(table.t_s) == 0:
        raise ModelError("samples", "the trajectory has no samples")
    position = np.asarray(table.position, dtype=float)
    t_s = np.asarray(table.t_s, dtype=float)
    # a spacing finer than the capture radius asks for waypoints that close: the radius
    # shrinks to half the spacing (and the MOOS capture radius with it)
    capture = min(CAPTURE_RADIUS_M, 0.5 * spacing_m)
    keep, must = _keep_indices(position, t_s, table.breaks_s, spacing_m)
    keep, merged = _merge_within(position, keep, must, capture)
    points = position[keep]
    times = t_s[keep]
    deviation = 0.0
    for a, b in zip(keep[:-1], keep[1:], strict=True):
        d = _segment_distances(position[a : b + 1], position[a], position[b])
        deviation = max(deviation, float(np.max(d)))
    dist = np.linalg.norm(np.diff(points, axis=0), axis=1)
    dt = np.diff(times)
    speed = np.concatenate([[0.0], np.divide(dist, dt, out=np.zeros_like(dist), where=dt > 0)])
    off_axis = _off_axis_time(table)
    duration = float(t_s[-1] - t_s[0])
    notes = [
        f"{len(keep)} waypoints, at most {spacing_m:g} m apart along the path (points on "
        f"a straight line between their neighbours left out); the straight lines between "
        f"them stay within {deviation:.3g} m of the planned path",
        f"a waypoint follower flies the lines at its own speed: the planned timing "
        f"({duration:.1f} s, rest-to-rest speed profiles, at rest at every segment or leg "
        f"boundary) is lost; each waypoint carries the mean planned speed of the stretch "
        f"leading to it where the format has a speed",
    ]
    if merged:
        notes.append(
            f"{merged} waypoints within the capture radius ({capture:g} m) of the "
            "waypoint before them merged into it (a follower reaches them together)"
        )
    if off_axis > 0:
        notes.append(
            f"for {off_axis:.1f} s of the plan the bow does not point along the direction of "
            f"travel (surge in reverse, sway, or a turn on the spot): a follower pointing "
            f"its bow at the next waypoint does not fly those motions as planned"
        )
    return Route(
        name=name,
        origin=origin,
        position_ned=points,
        quaternion=np.asarray(table.quaternion, dtype=float)[keep],
        t_s=times,
        speed_mps=speed,
        altitude_m=None if altitude_m is None else np.asarray(altitude_m, float)[keep],
        spacing_m=float(spacing_m),
        capture_radius_m=capture,
        max_deviation_m=deviation,
        off_axis_s=off_axis,
        notes=tuple(notes),
    )


@dataclass(frozen=True)
class LegOverride:
    """Refined legs in place of a survey's kinematic ones: ``samples`` by leg index (the
    refined reference, times from the leg's start), ``t_start_s`` of every leg in the
    mission, and the legs still without a flown trajectory."""

    samples: Mapping[int, Trajectory]
    t_start_s: Sequence[float]
    needs_refinement: tuple[int, ...]


def survey_table(
    survey: Survey, override: LegOverride | None = None
) -> tuple[TrajectoryTable, Array | None]:
    """The legs of a survey as one table (times from the mission start, a break at every
    leg), and the altitude above the sea floor at each sample in altitude mode;
    ``override`` puts refined legs in place of kinematic ones."""
    t, position, quaternion = [], [], []
    breaks = []
    for leg in survey.legs:
        s = leg.plan.samples
        t_start = leg.t_start_s
        if override is not None:
            s = override.samples.get(leg.index, s)
            t_start = float(override.t_start_s[leg.index])
        if len(s.t_s) == 0:
            # no plan at all (a leg that needs the OCP from scratch): its two ends
            for pose in (leg.plan.start_pose, leg.plan.goal_pose):
                t.append(np.array([t_start]))
                position.append(pose[:3, 3][None, :])
                quaternion.append(np.array([[1.0, 0.0, 0.0, 0.0]]))
            continue
        times = t_start + np.asarray(s.t_s) - s.t_s[0]
        first = 0
        if t and len(t[-1]) and times[0] <= t[-1][-1]:
            first = 1  # the previous leg ended where this one starts
        if leg.index > 0:
            breaks.append(t_start)
        t.append(times[first:])
        position.append(np.asarray(s.position)[first:])
        quaternion.append(np.asarray(s.quaternion)[first:])
    t_s = np.concatenate(t)
    order = np.argsort(t_s, kind="stable")
    pos = np.concatenate(position)[order]
    n = len(t_s)
    table = TrajectoryTable(
        t_s=t_s[order],
        position=pos,
        quaternion=np.concatenate(quaternion)[order],
        velocity=np.full((n, 6), np.nan),
        controls=np.zeros((n, 0)),
        control_names=(),
        control_units=(),
        breaks_s=tuple(breaks),
    )
    area = survey.area
    altitude = None
    if isinstance(area, LanePattern) and area.altitude_m is not None:
        altitude = (area.depth_m + area.altitude_m) - pos[:, 2]
    return table, altitude


def route_from_survey(
    survey: Survey,
    origin: GeoOrigin,
    *,
    spacing_m: float = DEFAULT_SPACING_M,
    name: str = "survey",
    override: LegOverride | None = None,
) -> Route:
    """The route of a survey: its transects' ends and its turns sampled at ``spacing_m``
    (``override``: with refined turns in place of the kinematic ones)."""
    table, altitude = survey_table(survey, override)
    route = route_from_table(table, origin, spacing_m=spacing_m, altitude_m=altitude, name=name)
    needs = survey.needs_refinement if override is None else override.needs_refinement
    if override is not None and override.samples:
        note = (
            f"legs {sorted(override.samples)} follow their OCP refinement (flown in closed "
            "loop with their own gains), not their kinematic plan"
        )
        route = dataclasses.replace(route, notes=(*route.notes, note))
    if needs:
        note = (
            f"legs {list(needs)} have no verified kinematic plan: their "
            "waypoints follow the unverified plan, or join the leg's ends directly"
        )
        route = dataclasses.replace(route, notes=(*route.notes, note))
    return route
