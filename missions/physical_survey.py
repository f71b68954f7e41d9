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
from missions.survey import Survey, SurveyArea, SurveyLeg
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


def plan_physical_survey(
    plant: Plant,
    area: SurveyArea | LanePattern,
    options: PhysicalPlanOptions | None = None,
    *,
    reuse_congruent: bool = True,
) -> Survey:
    """The survey of ``area`` on ``plant`` (physical actuators) at the options' cruise
    (:mod:`missions.physical_survey`).  A leg the planner cannot reach or fly is flagged
    ``needs_refinement`` with its reason, and the survey goes on from the next lane."""
    options = options or PhysicalPlanOptions()
    library = maneuver_library(plant, options.library)
    velocity = library.velocity_ned_mps("straight")
    drift = math.atan2(float(velocity[1]), float(velocity[0]))
    lanes = [(_course_pose(a, drift), _course_pose(b, drift)) for a, b in area.lane_poses()]
    cache: dict[tuple[str, tuple[float, ...]], PhysicalPlan] = {}
    legs: list[SurveyLeg] = []
    t = 0.0

    def leg(kind: Literal["transect", "turn"], a: Array, b: Array) -> None:
        nonlocal t
        # with a current, a leg's "current" case depends on its heading too: congruent
        # only at the same heading (the kinematic survey does the same)
        heading = round(planar(a).heading_rad, 6) + 0.0 if plant.has_current else 0.0
        key = (kind, (*_key(a, b), heading))
        known = cache.get(key) if reuse_congruent else None
        plan = plan_physical(plant, a, b, options) if known is None else _moved(known, a, b)
        cache.setdefault(key, plan)
        needs = not plan.planned
        note = f"needs OCP refinement: {plan.reason}" if needs else f"{plan.word}"
        legs.append(SurveyLeg(len(legs), kind, plan, t, needs, note))
        t += plan.total_duration_s

    for k, (a, b) in enumerate(lanes):
        leg("transect", a, b)
        if k + 1 < len(lanes):
            leg("turn", b, lanes[k + 1][0])
    refinement = tuple(g.index for g in legs if g.needs_refinement)
    notes = [
        f"{area.summary}, {len(legs)} legs on the {plant.actuators.names} at "
        f"{options.library.cruise_rpm:g} rpm: lanes flown with the straight run's heading "
        f"{math.degrees(drift):.3g} deg off the lane (its drift), so that its course is the "
        f"lane; {len(cache)} distinct legs planned and flown"
    ]
    if refinement:
        notes.append(f"legs {list(refinement)} are not flown: each says why")
    return Survey(area, plant.fluid, tuple(legs), t, refinement, tuple(notes))


__all__ = ["plan_physical_survey"]
