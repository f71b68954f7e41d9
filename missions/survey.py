"""Lawnmower survey missions from kinematic motions.

The lanes come from a :class:`~missions.lanes.LanePattern` (a polygon in latitude and
longitude, an IMC rectangle; see :mod:`missions.lanes`) or from the local rectangle
below.  The local rectangle lies at constant depth: ``origin_ned`` (m, NED) is the
start of the first lane, the lanes run along ``heading_rad`` (yaw, rad, from
north towards east) for ``length_m`` and are stacked across ``width_m`` to
starboard (or port) at the lane spacing, given directly or from a sensor's swath
width and overlap as mission tools do: ``spacing = swath (1 - overlap)``.  The
first and last lanes lie on the edges of the rectangle and the fewest lanes no
further apart than the spacing are spread evenly between them.

Legs alternate: a *transect* (a pure surge along the lane, when surge is a
decoupling field) and a *turn-around* from the end of one lane to the start of
the next, at rest at both ends, planned by :func:`planning.planner.plan_motion`
from whatever decoupling motions the actuator set has.  A turn may be exact but
odd (surge in reverse, or sway and yaw with no surge): its segments say so.  Every
leg comes with its tracking feedback and is flown in closed loop
(:func:`planning.planner.assemble_plan`); a leg that no concatenation of kinematic
motions reaches (``unreachable``), or whose exact plan even the closed loop cannot fly
(``unflyable``), is flagged ``needs_refinement`` (for the OCP) and the survey goes on
from the intended start of the next lane.

All turn-arounds of a survey are congruent (two mirror images, left-invariance
of the plans) and so are the transects: each distinct relative displacement is
planned and simulated once and reused, so the cost grows linearly with the
number of lanes with a small constant.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import shapely
from numpy.typing import NDArray

from missions.lanes import MAX_COUNTABLE_LANES, LanePattern
from models.actuators import torpedo_inputs
from models.decoupling import analyse_decoupling, check_candidate
from models.plant import Fluid, Plant
from models.se3 import euler_zyx_to_rotation, se3_compose, se3_from_parts, se3_inverse
from models.vehicle import ModelError, remus100_paper
from planning.maneuvers.planner import PhysicalPlan
from planning.planner import Limits, Plan, assemble_plan, plan_motion
from planning.timescaling import Profile
from tracking import TrackingOptions

Array = NDArray[np.float64]
Side = Literal["starboard", "port"]
LegKind = Literal["transect", "turn"]

# The paper's Section 6 mission: two 10 km transects at an average 1.6 m/s (6250 s
# legs) joined by a 30 s turn along V2 = 10 T5 = (0.2, 0.1, 0, 0, 0, -1).
PAPER_TRANSECT_LENGTH_M = 10_000.0
PAPER_AVERAGE_SPEED_MPS = 1.6
PAPER_TURN_FIELD = (0.2, 0.1, 0.0, 0.0, 0.0, -1.0)
PAPER_TURN_DURATION_S = 30.0


@dataclass(frozen=True)
class SurveyArea:
    """A rectangle to sweep (see the module docstring); lengths in m, angles in rad."""

    origin_ned: tuple[float, float, float]
    heading_rad: float
    length_m: float
    width_m: float
    lane_spacing_m: float | None = None
    swath_width_m: float | None = None
    overlap: float | None = None
    side: Side = "starboard"

    def __post_init__(self) -> None:
        if len(self.origin_ned) != 3 or not all(math.isfinite(c) for c in self.origin_ned):
            raise ModelError("area.origin_ned", "must be three finite numbers (m, NED)")
        if not math.isfinite(self.heading_rad):
            raise ModelError("area.heading_rad", "must be finite")
        for name in ("length_m", "width_m"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ModelError(f"area.{name}", "must be a positive finite number")
        if self.side not in ("starboard", "port"):
            raise ModelError("area.side", "must be 'starboard' or 'port'")
        if self.lane_spacing_m is not None:
            if self.swath_width_m is not None or self.overlap is not None:
                raise ModelError(
                    "area.lane_spacing_m", "give the lane spacing or swath width and overlap"
                )
            if not math.isfinite(self.lane_spacing_m) or self.lane_spacing_m <= 0:
                raise ModelError("area.lane_spacing_m", "must be a positive finite number")
        else:
            if self.swath_width_m is None:
                raise ModelError(
                    "area.lane_spacing_m", "give the lane spacing or the swath width (and overlap)"
                )
            if not math.isfinite(self.swath_width_m) or self.swath_width_m <= 0:
                raise ModelError("area.swath_width_m", "must be a positive finite number")
            overlap = 0.0 if self.overlap is None else self.overlap
            if not math.isfinite(overlap) or not 0.0 <= overlap < 1.0:
                raise ModelError("area.overlap", "must be a fraction in [0, 1)")
        ratio = self.width_m / self.spacing_m
        if not math.isfinite(ratio) or ratio > MAX_COUNTABLE_LANES:  # 5e-324 m: inf lanes
            field = (
                "area.lane_spacing_m" if self.lane_spacing_m is not None else "area.swath_width_m"
            )
            raise ModelError(
                field, f"too small for the width: over {MAX_COUNTABLE_LANES:.0e} lanes"
            )

    @property
    def spacing_m(self) -> float:
        """Lane spacing (m): direct, or ``swath (1 - overlap)``."""
        if self.lane_spacing_m is not None:
            return float(self.lane_spacing_m)
        assert self.swath_width_m is not None
        return float(self.swath_width_m) * (1.0 - (self.overlap or 0.0))

    @property
    def lane_count(self) -> int:
        """The fewest lanes, from edge to edge, no further apart than the spacing: at
        least two, one on each edge, however narrow the area is against the spacing
        (the ceiling below is 0 once the width is under 1e-9 spacings)."""
        return max(2, int(math.ceil(self.width_m / self.spacing_m - 1e-9)) + 1)

    @property
    def lane_offset_m(self) -> float:
        """Distance between neighbouring lanes (m): the width spread evenly over the
        lanes, at most :attr:`spacing_m`."""
        return self.width_m / (self.lane_count - 1)

    @property
    def summary(self) -> str:
        """The lanes in a few words, for the survey's notes."""
        return f"{self.lane_count} lanes of {self.length_m:g} m, {self.lane_offset_m:g} m apart"

    def lane_poses(self) -> list[tuple[Array, Array]]:
        """``(start, end)`` 4x4 configurations of each lane, heading along the lane."""
        north = np.array([math.cos(self.heading_rad), math.sin(self.heading_rad), 0.0])
        right = np.array([-north[1], north[0], 0.0]) * (1.0 if self.side == "starboard" else -1.0)
        origin = np.asarray(self.origin_ned, dtype=float)
        out = []
        for k in range(self.lane_count):
            base = origin + k * self.lane_offset_m * right
            forward = k % 2 == 0
            a = base if forward else base + self.length_m * north
            b = base + self.length_m * north if forward else base
            yaw = self.heading_rad + (0.0 if forward else math.pi)
            R = euler_zyx_to_rotation(0.0, 0.0, yaw)
            out.append((se3_from_parts(R, a), se3_from_parts(R, b)))
        return out


@dataclass(frozen=True)
class SurveyLeg:
    """One leg: ``kind`` transect or turn, its plan (absolute poses and times from the
    leg's own start), its start time in the mission, and whether it needs the OCP."""

    index: int
    kind: Literal["transect", "turn"]
    plan: Plan | PhysicalPlan  # a physical vehicle's: trims and maneuvers
    t_start_s: float
    needs_refinement: bool
    note: str


@dataclass(frozen=True)
class Survey:
    """A lawnmower mission: the legs, the mission duration (s; see ``notes`` for legs
    needing refinement), the indices of legs needing refinement, and notes for people."""

    area: SurveyArea | LanePattern
    fluid: Fluid
    legs: tuple[SurveyLeg, ...]
    total_duration_s: float
    needs_refinement: tuple[int, ...]
    notes: tuple[str, ...]

    @property
    def exact(self) -> bool:
        return not self.needs_refinement


# below this a transect of any length lasts so long that its time scaling overflows
MIN_AVERAGE_SPEED_MPS = 1e-3


def _key(relative: Array, rotation: Array | None) -> bytes:
    # left-invariance: a plan depends on the relative displacement only, and so does its
    # simulation unless restoring forces or a current single out the start attitude
    # (+ 0.0: the bytes of -0.0 are not those of 0.0, and the rounding of a survey's pose
    # arithmetic gives either, -6e-18 here and 0 there: the GeoJSON example's congruent
    # turns were planned twice)
    parts = [relative.ravel()] if rotation is None else [relative.ravel(), rotation.ravel()]
    return (np.round(np.concatenate(parts), 9) + 0.0).tobytes()


def _transect_plan(
    plant: Plant,
    start: Array,
    end: Array,
    limits: Limits,
    profile: Profile,
    average_speed_mps: float | None,
    tracking: TrackingOptions | None,
) -> Plan:
    relative = se3_compose(se3_inverse(start), end)
    xi = np.zeros(6)
    xi[0] = float(np.linalg.norm(relative[:3, 3]))
    analysis = analyse_decoupling(plant)
    for idx, family in enumerate(analysis.families):
        if family.contains(xi) and check_candidate(plant, xi).decoupling:
            wanted = None if average_speed_mps is None else xi[0] / average_speed_mps
            return assemble_plan(
                plant,
                start,
                end,
                xi[None, :],
                limits=limits,
                profile=profile,
                family_indices=[idx],
                families=analysis.families,
                durations_s=[wanted],
                tracking=tracking,
                missing_directions=analysis.missing_directions,
            )
    return plan_motion(plant, start, end, limits, profile=profile, tracking=tracking)


@dataclass(frozen=True)
class SurveyOptions:
    """How the legs of a survey are planned.

    Attributes
    ----------
    profile : {"cubic", ...}
        The time scaling of every motion (:mod:`planning.timescaling`).
    average_speed_mps : float or None
        Each transect lasts ``length / speed`` (s; never below the least duration under
        the limits); ``None``: the least duration.
    turn_segment_budget : int
        At most this many kinematic motions in a turn-around.
    tracking : TrackingOptions or None
        The feedback designed along every leg and its closed-loop checks.
    seed : int
        The planner's seed (its random restarts).
    reuse_congruent : bool
        Plan and simulate congruent legs once (see the module docstring); ``False``
        plans every leg afresh (benchmarks use it to check the cost per leg).
    keep_turns_in : bool
        On a drawn area (a :class:`~missions.lanes.LanePattern`), pull each turn-around
        back into the run-out until it keeps within the area buffered by the run-out
        (:func:`turns_kept_in`), the run-out shortened at that end by as much.
    """

    profile: Profile = "cubic"
    average_speed_mps: float | None = None
    turn_segment_budget: int = 5
    tracking: TrackingOptions | None = None
    seed: int = 0
    reuse_congruent: bool = True
    keep_turns_in: bool = True


class _LegPlanner:
    """Plans legs, each distinct relative displacement once (the cache)."""

    def __init__(self, plant: Plant, limits: Limits, options: SurveyOptions) -> None:
        self.plant, self.limits, self.options = plant, limits, options
        self.attitude_matters = plant.vehicle.has_restoring_forces or plant.has_current
        self.cache: dict[tuple[str, bytes], Plan] = {}

    def plan(self, kind: LegKind, a: Array, b: Array) -> Plan:
        o = self.options
        relative = se3_compose(se3_inverse(a), b)
        key = (kind, _key(relative, a[:3, :3] if self.attitude_matters else None))
        cached = self.cache.get(key) if o.reuse_congruent else None
        if cached is not None:
            return _moved(self.plant, cached, a, b, self.limits, o.profile)
        if kind == "transect":
            plan = _transect_plan(
                self.plant, a, b, self.limits, o.profile, o.average_speed_mps, o.tracking
            )
        else:
            plan = plan_motion(
                self.plant,
                a,
                b,
                self.limits,
                profile=o.profile,
                segment_budget=o.turn_segment_budget,
                tracking=o.tracking,
                seed=o.seed,
            )
        self.cache[key] = plan
        return plan


# a turn further than this (m) outside the area buffered by the run-out has left it
# (the refined turns' tolerance, missions.refined_survey.KEEP_IN_TOLERANCE_M)
TURN_KEEP_IN_TOLERANCE_M = 0.05


def _excursion_m(region: Any, position: Array) -> float:
    """How far the horizontal positions ``(N, >=2)`` (m) leave ``region`` (0 inside)."""
    points = shapely.points(np.asarray(position, float)[:, :2])
    return float(np.max(shapely.distance(region, points)))


def turns_kept_in(
    area: LanePattern,
    lanes: list[tuple[Array, Array]],
    plan_turn: Callable[[Array, Array], Plan | PhysicalPlan],
) -> tuple[list[tuple[Array, Array]], list[str]]:
    """The lane poses with each turn-around between antiparallel lanes moved back along
    the lane it leaves until its plan (``plan_turn``'s: kinematic, or a physical
    vehicle's trims and maneuvers) keeps within the area buffered by the run-out, and
    notes for people.

    A turn starts at the end of its lane's run-out, which is the buffered area's edge:
    the kinematic turn of the schema's GeoJSON example swung 4.5 m past it, and its
    refinement under the keep-in, left no room ahead, backed round in reverse and was
    not flown (12.4 m off).  Moving the turn's start and goal by the same vector keeps
    their relative displacement, so the turn is the same plan, moved, and the two
    run-outs at that end are shortened by as much: by at most the run-out, so a lane
    never ends inside the area.  A turn that needs more says so, with the run-out that
    would keep it in."""
    region = area.keep_in_region
    r = area.turn_around_distance_m
    out = [list(pair) for pair in lanes]
    moved, leaving = [], []
    for k in range(len(lanes) - 1):
        end, start = out[k][1], out[k + 1][0]
        # along the lane's own line (a physical vehicle's pose heads off it by its drift)
        line = out[k][1][:3, 3] - out[k][0][:3, 3]
        heading = line / max(float(np.linalg.norm(line)), 1e-12)
        after = out[k + 1][1][:3, 3] - out[k + 1][0][:3, 3]
        if float(heading @ after) > 0.0:
            continue  # between cells, lanes the same way: moving it would leave the lane
        plan = plan_turn(end, start)
        if (isinstance(plan, Plan) and not plan.segments) or len(plan.samples.t_s) == 0:
            continue
        position = plan.samples.position
        shift = 0.0
        for _ in range(6):  # the excursion shrinks by its own size along a square edge
            off = _excursion_m(region, position - shift * heading)
            if off <= TURN_KEEP_IN_TOLERANCE_M or shift >= r:
                break
            shift = min(r, shift + off)
        off = _excursion_m(region, position - shift * heading)
        if shift > 0.0:
            out[k][1] = _translated(end, -shift * heading)
            out[k + 1][0] = _translated(start, -shift * heading)
            moved.append(shift)
        if off > TURN_KEEP_IN_TOLERANCE_M:
            leaving.append((k, off, shift))
    notes = []
    if moved:
        notes.append(
            f"{len(moved)} turn-around(s) begun {min(moved):.2g} to {max(moved):.2g} m before "
            f"the end of the {r:g} m run-out to keep them within the area buffered by it "
            "(the run-outs at those ends shortened by as much)"
        )
    if leaving:
        worst = max(off for _, off, _ in leaving)
        notes.append(
            f"the turn-arounds after lanes {[k for k, _, _ in leaving]} leave the area "
            f"buffered by the {r:g} m run-out, by up to {worst:.2g} m (begun as early as "
            f"the run-out allows); a run-out of about {r + worst:.3g} m keeps them in where "
            "the edge is square to the lanes"
        )
    return [(a, b) for a, b in out], notes


def _translated(pose: Array, offset: Array) -> Array:
    out = np.array(pose, dtype=float)
    out[:3, 3] = out[:3, 3] + offset
    return out


def plan_survey(
    plant: Plant,
    area: SurveyArea | LanePattern,
    limits: Limits,
    options: SurveyOptions | None = None,
) -> Survey:
    """Plan a lawnmower survey of ``area`` (transects and turn-arounds, at rest between)
    for ``plant`` (vehicle, actuators, fluid and current, as :func:`plan_motion` takes it)
    under ``limits``, as ``options`` say (:class:`SurveyOptions`).  Each distinct leg is
    simulated on the full dynamics once (see the module docstring)."""
    options = options or SurveyOptions()
    speed = options.average_speed_mps
    if speed is not None and (not math.isfinite(speed) or speed < MIN_AVERAGE_SPEED_MPS):
        raise ModelError(
            "average_speed_mps", f"must be a finite number of at least {MIN_AVERAGE_SPEED_MPS} m/s"
        )
    planner = _LegPlanner(plant, limits, options)
    lanes = area.lane_poses()
    kept_in: list[str] = []
    if options.keep_turns_in and isinstance(area, LanePattern) and len(lanes) > 1:
        lanes, kept_in = turns_kept_in(area, lanes, lambda a, b: planner.plan("turn", a, b))
    legs: list[SurveyLeg] = []
    t = 0.0
    for k, (a, b) in enumerate(lanes):
        pairs: list[tuple[LegKind, Array, Array]] = [("transect", a, b)]
        if k + 1 < len(lanes):
            pairs.append(("turn", b, lanes[k + 1][0]))
        for kind, start, goal in pairs:
            plan = planner.plan(kind, start, goal)
            needs = not plan.planned
            legs.append(SurveyLeg(len(legs), kind, plan, t, needs, _leg_note(plan)))
            t += plan.total_duration_s
    refinement = tuple(g.index for g in legs if g.needs_refinement)
    notes = [f"{area.summary}, {len(legs)} legs in the {plant.fluid} fluid", *kept_in]
    if refinement:
        notes.append(
            f"legs {list(refinement)} have no verified kinematic plan and need the OCP "
            "refinement; the mission duration counts their kinematic plan where one exists "
            "(it is exact on paper but fails in simulation) and zero where none does"
        )
    return Survey(area, plant.fluid, tuple(legs), t, refinement, tuple(notes))


def _leg_note(plan: Plan) -> str:
    """A leg's note: exact, or what it needs."""
    needs = not plan.planned
    odd = "; ".join(s.description for s in plan.segments if s.unusual)
    if needs and plan.segments:
        return (
            "needs OCP refinement: an exact kinematic plan exists"
            + (f" (with unusual motions: {odd})" if odd else "")
            + f" but {plan.reason}"
        )
    if needs:
        return f"needs OCP refinement: {plan.reason}"
    return f"exact, with unusual motions: {odd}" if odd else "exact"


def _moved(
    plant: Plant,
    plan: Plan,
    start: Array,
    goal: Array,
    limits: Limits,
    profile: Profile,
) -> Plan:
    """The plan of a congruent leg: the same displacements from another start, with the
    verification and the tracking gains of the original (the dynamics are invariant
    under the move, and the error state is in the reference's body frame, so the gains
    are too)."""
    if not plan.segments:
        return dataclasses.replace(plan, start_pose=start, goal_pose=goal, closest_pose=None)
    moved = assemble_plan(
        plant,
        start,
        goal,
        np.array([s.extent * s.field for s in plan.segments]),
        limits=limits,
        profile=profile,
        family_indices=[s.family_index for s in plan.segments],
        families=analyse_decoupling(plant).families,
        durations_s=[s.duration_s for s in plan.segments],
        verify=False,
        missing_directions=plan.missing_directions,
        sample_dt_s=plan.sample_dt_s,
    )
    tracking = plan.tracking
    if tracking is not None:
        tracking = dataclasses.replace(tracking, reference=moved.samples)
    return dataclasses.replace(
        moved,
        status=plan.status,
        reason=plan.reason,
        verification=plan.verification,
        tracking=tracking,
        tracking_verification=plan.tracking_verification,
    )


def paper_mission_area(lane_spacing_m: float = 50.0) -> SurveyArea:
    """The paper's two 10 km transects (Section 6) at 10 m depth, heading north; the
    paper gives no lane spacing, 50 m is a side-scan swath with some overlap."""
    return SurveyArea(
        origin_ned=(0.0, 0.0, 10.0),
        heading_rad=0.0,
        length_m=PAPER_TRANSECT_LENGTH_M,
        width_m=lane_spacing_m,
        lane_spacing_m=lane_spacing_m,
    )


def paper_mission(
    fluid: Fluid = "viscous",
    *,
    lane_spacing_m: float = 50.0,
    limits: Limits | None = None,
    profile: Profile = "cubic",
) -> Survey:
    """The paper's Section 6 mission for its REMUS 100 with surge and rudder (T1, T5):
    two 10 km transects at an average 1.6 m/s (6250 s each, peak 2.4 m/s with the cubic
    profile) joined by the turn-around that the physics allows."""
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder")
    return plan_survey(
        Plant(vehicle, actuators, fluid),
        paper_mission_area(lane_spacing_m),
        limits or Limits(max_speed_mps=2.5, max_angular_rate_radps=0.5),
        SurveyOptions(profile=profile, average_speed_mps=PAPER_AVERAGE_SPEED_MPS),
    )
