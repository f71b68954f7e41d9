"""Lawnmower surveys on the physical vehicle: lanes on the cruise trim, turn-arounds of
trims and maneuvers (:mod:`planning.maneuvers`), every leg flown in closed loop.

The lanes are those of any survey (:class:`~missions.lanes.LanePattern`,
:class:`~missions.survey.SurveyArea`).  The straight-run trim does not run along its
heading: the propeller's torque rolls it and it drifts (0.011 deg to port at 1250 rpm), so each
lane is flown with the heading that puts its course on the lane, ``bearing - drift``,
and a transect is then the word ``S`` exactly, its end on the lane's end.  A turn-around
is the planner's fastest word from one lane's end to the next lane's start that the
closed loop flies under every disturbed case: turn, run, turn where the spacing allows
(two blocks and a straight run), the longer way (a loop) where the turns are wider than
the spacing.  Congruent legs (the same planar displacement, to 1e-6 m and rad: every
transect of a rectangle, its turns two by two) are planned and flown once; the others
are that plan placed by symmetry, its gains unchanged (the error state is in the
reference's body frame).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from missions.lanes import LanePattern
from missions.survey import Survey, SurveyArea, SurveyLeg, turns_kept_in
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, rotation_to_euler_zyx
from planning.maneuvers.library import maneuver_library
from planning.maneuvers.planner import PhysicalPlan, PhysicalPlanOptions, plan_physical, planar
from planning.maneuvers.poses import PlanarPose, place_trajectory

Array = NDArray[np.float64]


def _course_pose(pose: Array, drift_rad: float) -> Array:
    """``pose`` with its heading turned by ``-drift_rad``: the straight run's course then
    runs along the pose's own heading."""
    heading = float(rotation_to_euler_zyx(pose[:3, :3])[2]) - drift_rad
    out = np.eye(4)
    out[:3, :3] = euler_zyx_to_rotation(0.0, 0.0, heading)
    out[:3, 3] = pose[:3, 3]
    return out


def _key(a: Array, b: Array) -> tuple[float, ...]:
    relative = planar(a).inverse().compose(planar(b))
    heading = math.remainder(relative.heading_rad, 2 * math.pi)
    return tuple(
        round(v, 6) + 0.0 for v in (relative.north_m, relative.east_m, relative.down_m, heading)
    )


def _moved(plan: PhysicalPlan, start: Array, goal: Array) -> PhysicalPlan:
    """A congruent leg's plan: ``plan`` placed at ``start`` (the planar motion from its
    own start), with its gains and its flights (the dynamics are invariant under it)."""
    old, new = planar(plan.start_pose), planar(start)
    motion = new.compose(old.inverse())
    samples = place_trajectory(plan.samples, motion, float(plan.samples.t_s[0]))
    tracking = plan.tracking
    if tracking is not None:
        tracking = dataclasses.replace(tracking, reference=samples)
    pieces = tuple(dataclasses.replace(p, start=motion.compose(p.start)) for p in plan.pieces)
    return dataclasses.replace(
        plan,
        start_pose=_placed_pose(plan.start_pose, motion),
        goal_pose=_placed_pose(plan.goal_pose, motion),
        samples=samples,
        tracking=tracking,
        pieces=pieces,
    )


def _placed_pose(pose: Array, motion: PlanarPose) -> Array:
    c, s = math.cos(motion.heading_rad), math.sin(motion.heading_rad)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out = np.eye(4)
    out[:3, :3] = rotation @ pose[:3, :3]
    out[:3, 3] = rotation @ pose[:3, 3] + motion.position
    return out


def _block(first: int, size: int, mirrored: bool) -> list[int]:
    """One block of the skip-lane order: lanes ``first .. first + size - 1`` (across)
    flown in pairs half the block apart (a racetrack).  ``mirrored``: the upper half
    first, turning the other way, so that the block after a block starts more than half
    a block from where the last ended."""
    half = size // 2 if mirrored else (size + 1) // 2
    lower, upper = list(range(first, first + half)), list(range(first + half, first + size))
    if mirrored:
        lower, upper = upper, lower  # the bigger half (odd sizes) first and last
    out: list[int] = []
    for k, lane in enumerate(lower):  # lower has the one more lane of an odd block
        out += [lane] if k >= len(upper) else [lane, upper[k]]
    return out


def skip_lane_order(count: int, min_span: int) -> list[int]:
    """The order in which to fly ``count`` neighbouring lanes (their indices across) so
    that consecutive lanes are at least ``min_span`` lanes apart: the order survey
    planners use for vehicles whose turn is wider than the lane spacing.

    Blocks of ``2 (min_span + 1)`` lanes, each flown as a racetrack (lane ``i``, then
    ``i + min_span + 1`` back, then ``i + 1``: every turn-around of the block spans
    ``min_span`` or ``min_span + 1`` lanes, all to one side), the blocks alternately
    mirrored (turning to the other side), so that the step from one block to the next
    spans ``min_span + 2`` lanes; the remainder joins the last block (a wider
    racetrack).  With fewer lanes than a block, an order found by search
    (:func:`_searched_order`), or, where there is none, the lanes in order (their turns
    loop).  ``min_span <= 1``: the lanes in order."""
    if min_span <= 1 or count < 3:
        return list(range(count))
    size = 2 * (min_span + 1)
    if count < size:
        return _searched_order(count, min_span) or list(range(count))
    sizes = [size] * (count // size)
    if count % size:
        if sizes:
            sizes[-1] += count % size
        else:
            sizes = [count]
    order: list[int] = []
    for b, n in enumerate(sizes):
        order += _block(len(order), n, mirrored=b % 2 == 1)
    return order


# the depth-first search of an order of fewer lanes than a block gives up after this
# many steps (an order exists or not within a few dozen for the counts it is asked of)
MAX_ORDER_SEARCH_STEPS = 20_000


def _searched_order(count: int, min_span: int) -> list[int] | None:
    """An order of ``count`` lanes (fewer than a block) in which consecutive lanes are at
    least ``min_span`` apart, the shortest steps tried first (depth first from lane 0);
    ``None`` when there is none (4 lanes and a span of 3: only lanes 0 and 3 are far
    enough apart) or the search gives up."""
    order, used, steps = [0], {0}, 0

    def extend() -> bool:
        nonlocal steps
        if len(order) == count:
            return True
        last = order[-1]
        for lane in sorted(range(count), key=lambda j: abs(j - last)):
            steps += 1
            if steps > MAX_ORDER_SEARCH_STEPS:
                return False
            if lane in used or abs(lane - last) < min_span:
                continue
            order.append(lane)
            used.add(lane)
            if extend():
                return True
            order.pop()
            used.discard(lane)
        return False

    return order if extend() else None


def _reversed(a: Array, b: Array) -> tuple[Array, Array]:
    """The lane ``a -> b`` (4x4 poses) flown the other way."""
    flip = euler_zyx_to_rotation(0.0, 0.0, math.pi)
    out = []
    for pose in (b, a):
        g = np.array(pose, dtype=float)
        g[:3, :3] = flip @ g[:3, :3]
        out.append(g)
    return out[0], out[1]


def _lane_groups(area: SurveyArea | LanePattern) -> list[list[int]]:
    """The indices of the lanes flown one after the other across one cell (a local
    rectangle is one cell)."""
    if not isinstance(area, LanePattern):
        return [list(range(area.lane_count))]
    groups: list[list[int]] = []
    for k, lane in enumerate(area.lanes):
        if groups and area.lanes[groups[-1][-1]].cell == lane.cell:
            groups[-1].append(k)
        else:
            groups.append([k])
    return groups


def ordered_lanes(
    area: SurveyArea | LanePattern, turn_diameter_m: float
) -> tuple[list[tuple[Array, Array]], int]:
    """The lane poses (with run-outs) in the order flown: in each cell, the skip-lane
    order (:func:`skip_lane_order`) for a turn-around that spans at least
    ``turn_diameter_m`` (m), each lane's direction alternating along the new order; and
    the least number of lanes a turn-around of the skip-lane order spans (0 where every
    cell is flown neighbour after neighbour)."""
    poses = area.lane_poses()
    out: list[tuple[Array, Array]] = []
    least = 0
    for group in _lane_groups(area):
        if len(group) < 2:
            out += [poses[k] for k in group]
            continue
        a0, b0 = poses[group[0]]
        heading = (b0[:3, 3] - a0[:3, 3]) / max(float(np.linalg.norm(b0[:3, 3] - a0[:3, 3])), 1e-12)
        across = [float(np.cross(heading, poses[k][0][:3, 3] - a0[:3, 3])[2]) for k in group]
        offset = float(np.min(np.abs(np.diff(across))))
        span = max(1, math.ceil(turn_diameter_m / max(offset, 1e-9) - 1e-9))
        order = skip_lane_order(len(group), span)
        if order != list(range(len(group))):
            spans = [abs(i - j) for i, j in zip(order[:-1], order[1:], strict=True)]
            least = min(spans) if least == 0 else min(least, *spans)
        for position, j in enumerate(order):
            a, b = poses[group[j]]
            # lanes alternate in the cell's own order; along the new one too
            out.append(_reversed(a, b) if (position - j) % 2 else (a, b))
    return out, least


def plan_physical_survey(
    plant: Plant,
    area: SurveyArea | LanePattern,
    options: PhysicalPlanOptions | None = None,
    *,
    reuse_congruent: bool = True,
    skip_lanes: bool = True,
    keep_turns_in: bool = True,
) -> Survey:
    """The survey of ``area`` on ``plant`` (physical actuators) at the options' cruise
    (:mod:`missions.physical_survey`).  A leg the planner cannot reach or fly is flagged
    ``needs_refinement`` with its reason, and the survey goes on from the next lane.

    ``skip_lanes``: where the lanes are closer than the library's turn diameter (twice
    the radius of its tighter turning trim), fly them in the skip-lane order
    (:func:`ordered_lanes`), so that each turn-around spans at least that diameter
    (turn, run, turn) instead of looping; ``False``: neighbour after neighbour.
    ``keep_turns_in``: on a drawn area, each turn-around begun inside the run-out until
    it keeps within the area buffered by it (:func:`missions.survey.turns_kept_in`)."""
    options = options or PhysicalPlanOptions()
    library = maneuver_library(plant, options.library)
    velocity = library.velocity_ned_mps("straight")
    drift = math.atan2(float(velocity[1]), float(velocity[0]))
    radii = [library.trims[s].radius_m for s in ("port", "starboard") if s in library.trims]
    diameter = 2.0 * min(radii)
    poses, span = ordered_lanes(area, diameter if skip_lanes else 0.0)
    lanes = [(_course_pose(a, drift), _course_pose(b, drift)) for a, b in poses]
    cache: dict[tuple[str, tuple[float, ...]], PhysicalPlan] = {}

    def plan_leg(kind: Literal["transect", "turn"], a: Array, b: Array) -> PhysicalPlan:
        # with a current, a leg's "current" case depends on its heading too: congruent
        # only at the same heading (the kinematic survey does the same)
        heading = round(planar(a).heading_rad, 6) + 0.0 if plant.has_current else 0.0
        key = (kind, (*_key(a, b), heading))
        known = cache.get(key) if reuse_congruent else None
        plan = plan_physical(plant, a, b, options) if known is None else _moved(known, a, b)
        cache.setdefault(key, plan)
        return plan

    kept_in: list[str] = []
    if keep_turns_in and isinstance(area, LanePattern) and len(lanes) > 1:
        # as the kinematic survey's: each turn begun inside the run-out until it keeps
        # within the area buffered by it (a translation: the same plan, moved)
        lanes, kept_in = turns_kept_in(area, lanes, lambda a, b: plan_leg("turn", a, b))
    legs: list[SurveyLeg] = []
    t = 0.0
    for k, (a, b) in enumerate(lanes):
        pairs: list[tuple[Literal["transect", "turn"], Array, Array]] = [("transect", a, b)]
        if k + 1 < len(lanes):
            pairs.append(("turn", b, lanes[k + 1][0]))
        for kind, start, goal in pairs:
            plan = plan_leg(kind, start, goal)
            needs = not plan.planned
            note = f"needs OCP refinement: {plan.reason}" if needs else f"{plan.word}"
            legs.append(SurveyLeg(len(legs), kind, plan, t, needs, note))
            t += plan.total_duration_s
    refinement = tuple(g.index for g in legs if g.needs_refinement)
    notes = [
        f"{area.summary}, {len(legs)} legs on the {plant.actuators.names} at "
        f"{options.library.cruise_rpm:g} rpm: lanes flown with the straight run's heading "
        f"{math.degrees(drift):.3g} deg off the lane (its drift), so that its course is the "
        f"lane; {len(cache)} distinct legs planned and flown",
        *kept_in,
    ]
    if span:
        notes.append(
            f"lanes flown in the skip-lane order (racetracks: a lane, the one half a block "
            f"across and back), every turn-around spanning at least {span} lane offsets: the "
            f"turn's diameter, {diameter:.3g} m, is wider than the lane offset"
        )
    if refinement:
        notes.append(f"legs {list(refinement)} are not flown: each says why")
    return Survey(area, plant.fluid, tuple(legs), t, refinement, tuple(notes))


__all__ = ["ordered_lanes", "plan_physical_survey", "skip_lane_order"]
