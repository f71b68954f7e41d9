"""Every turn-around of a survey refined by the OCP, tracked and flown in closed loop.

:func:`refine_survey_turns` takes a planned :class:`~missions.survey.Survey` and solves,
for each turn-around, the rest-to-rest refinement problem from the end of one lane to
the start of the next on the full forced dynamics (:func:`ocp.driver.refine`, warm-
started from the turn's kinematic plan where it has one), designs the tracking gains
along the refined trajectory and flies it in closed loop with the same cases as a
refinement (:func:`ocp.driver.track_refinement`).

Congruent turns are solved once.  Two turns are congruent when a rigid motion ``h``
carries one onto the other: the same relative displacement ``a^-1 b``, the same current
in the start's body frame ``R_a^T c`` and, where restoring forces act, the same gravity
direction in that frame ``R_a^T e_z``.  The dynamics are invariant under ``h`` (they
depend on the state only through body velocities, the body-frame current and the
body-frame gravity), so the refined trajectory of one, moved by ``h`` (positions
``R_h p + t_h``, attitudes ``R_h R``; body velocities and controls unchanged), is the
optimum of the other, and the gains and the closed-loop figures carry over as they are
(the error state is in the reference's body frame).  A rectangle's turns come in two
mirror images, so a survey of any number of lanes costs at most two solves.

A turn whose refinement does not solve, or whose refined trajectory the closed loop
does not fly, is kept with its reason (its kinematic leg stays as planned): never an
exception.  A turn whose refinement the closed loop flies only nominally (a disturbed
case fails or ends more than ``tracking.verification.FRAGILE_M`` off) where the
kinematic turn holds under every case keeps its kinematic plan too, as ``kept``; a
refinement accepted that is not robust says so in its reason.  Nothing here knows HTTP or jobs.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon

from missions.lanes import LanePattern
from missions.survey import Survey, SurveyLeg
from models.dynamics import rest_state
from models.plant import Plant
from models.se3 import (
    quaternion_to_rotation,
    rotation_to_quaternion,
    se3_compose,
    se3_distance,
    se3_inverse,
)
from models.trajectory import Trajectory
from models.vehicle import ModelError
from ocp.driver import refine, refine_from_both
from ocp.options import RefineOptions
from ocp.problem import Horizon, Objective, PathLimits, ProblemError, RefinementProblem
from ocp.solution import RefinementResult
from planning.maneuvers.planner import PhysicalPlan
from planning.planner import Plan

Array = NDArray[np.float64]
WarmStart = Literal["plan", "best", "none"]
TurnStatus = Literal["refined", "kept", "failed"]
SurveyRefinementStatus = Literal["refined", "partial", "failed", "no_turns"]

# a refined turn further than this (m) outside the area buffered by its run-out, between
# the collocation points where the keep-in holds, has left it
KEEP_IN_TOLERANCE_M = 0.05
# A turn's kinematic plan is too short a guide below this duration (s), and a survey
# turn shorter than it is a degenerate one (lanes a few centimetres apart).
MIN_HORIZON_S = 5.0
# the duration guess of a turn with neither a plan nor a speed limit: this speed (m/s)
DEFAULT_GUESS_SPEED_MPS = 2.0
# at most this many samples in a refined turn's reference (its dense trajectory)
MAX_TURN_SAMPLES = 5000


@dataclass(frozen=True)
class TurnRefinementOptions:
    """How every turn-around is refined.

    Attributes
    ----------
    refine : RefineOptions
        Transcription, solver and tracking options of each solve.
    objective : Objective
    horizon_s : float or (float, float) or None
        A fixed duration (s) or ``(min, max)`` for every turn; ``None``: each turn's
        kinematic duration (fixed for ``energy``, free within 0.2 to 2 times it for the
        other objectives), or for a turn without a kinematic plan twice the time to
        cover its distance and angle at the limits.
    warm_start : {"plan", "best", "none"}
        ``plan``: from the turn's kinematic plan (the straight line where it has none);
        ``best``: from both, the better kept (about twice the time); ``none``: from
        the straight line.
    max_speed_mps, max_angular_rate_radps : float
        The survey's limits: the first bounds the speed through the water along the
        refined turn (``None``: unbounded, as a physical vehicle's survey, whose cruise
        sets its speed), both set the duration guess of a turn with no kinematic plan.
    control_margin : float
        The share of each actuator bound kept for the feedback
        (:class:`ocp.problem.PathLimits`).
    keep_in : bool
        Keep each turn of a drawn area (a :class:`~missions.lanes.LanePattern`) inside
        the area buffered by its run-out (:func:`turn_keep_in`).
    """

    refine: RefineOptions
    objective: Objective = dataclasses.field(default_factory=Objective)
    horizon_s: float | tuple[float, float] | None = None
    warm_start: WarmStart = "plan"
    max_speed_mps: float | None = 2.0
    max_angular_rate_radps: float = 0.5
    control_margin: float = 0.0
    keep_in: bool = True


@dataclass(frozen=True)
class KeepIn:
    """A turn's horizontal keep-in: the half-planes ``(a_north, a_east, b)`` of a box in
    the turn's own frame (:func:`turn_keep_in`), the box relative to the turn's start
    (what congruent turns must share), and the region it stands for (the area buffered
    by the run-out, local NED ``(north, east)``, m)."""

    rows: tuple[tuple[float, float, float], ...]
    relative: Array
    region: Polygon

    def excursion_m(self, position: Array) -> float:
        """How far the horizontal positions ``(N, >=2)`` (m) leave :attr:`region` (0
        inside)."""
        points = shapely.points(np.asarray(position, float)[:, :2])
        return float(np.max(shapely.distance(self.region, points)))


def turn_keep_in(survey: Survey, leg: SurveyLeg, region: Polygon | None = None) -> KeepIn | None:
    """The keep-in box of a turn-around of a drawn area, ``None`` for a local rectangle
    (which has no polygon).

    In the frame of the turn's start (``u`` along the lane it leaves, ``v`` to
    starboard): ``u <= u_max``, where ``u_max`` is the farther of the two lane ends (each
    at the end of its run-out) plus however far the area buffered by the run-out
    reaches beyond it across the strip between the two lanes (0 where the edge is
    square to the lanes: the run-out's end is the region's edge); and ``v`` within the
    two lanes widened by half the lane offset and the run-out on either side.  A box,
    so convex: where the edge is slanted the region's edge between the lane ends is
    not the box's, and the refined turn is checked against the region itself."""
    area = survey.area
    if not isinstance(area, LanePattern):
        return None
    r = area.turn_around_distance_m
    if region is None:
        region = area.keep_in_region
    a, b = leg.plan.start_pose, leg.plan.goal_pose
    heading = a[:2, 0] / max(float(np.linalg.norm(a[:2, 0])), 1e-12)
    across = np.array([-heading[1], heading[0]])
    pa, pb = a[:2, 3], b[:2, 3]
    ua, ub = float(heading @ pa), float(heading @ pb)
    va, vb = float(across @ pa), float(across @ pb)
    lo, hi = min(va, vb), max(va, vb)
    far = max(ua, ub)
    minx, miny, maxx, maxy = region.bounds
    reach = 2.0 * float(np.hypot(maxx - minx, maxy - miny)) + 1.0
    corners = [(far, lo), (far + reach, lo), (far + reach, hi), (far, hi)]
    if hi - lo < 1e-6:
        corners = [
            (far, lo - 1e-3),
            (far + reach, lo - 1e-3),
            (far + reach, hi + 1e-3),
            (far, hi + 1e-3),
        ]
    strip = Polygon([tuple(u * heading + v * across) for u, v in corners])
    outside = strip.difference(region)
    if outside.is_empty:
        extra = reach
    else:
        xy = shapely.get_coordinates(outside)
        extra = max(0.0, float(np.min(xy @ heading)) - far)
    u_max = far + extra
    widen = 0.5 * area.lane_offset_m + r
    rows = (
        (float(heading[0]), float(heading[1]), u_max),
        (float(across[0]), float(across[1]), hi + widen),
        (float(-across[0]), float(-across[1]), -(lo - widen)),
    )
    relative = np.array([u_max - ua, hi + widen - va, va - (lo - widen)])
    return KeepIn(rows, relative, region)


@dataclass(frozen=True)
class TurnRefinement:
    """The outcome for one turn-around (leg ``leg_index`` of the survey).

    ``result`` is the refinement, moved onto this turn when it was solved for the
    congruent turn ``solved_for`` (``None`` when this turn was solved itself), or
    ``None`` when no problem could be posed (``reason`` says why).  ``status`` is
    ``refined`` when the solve succeeded and the nominal closed loop arrives; ``kept``
    when it does so only nominally (a disturbed case fails or ends off) while the
    kinematic turn holds under every case, which the mission then flies; else
    ``failed``.  ``elapsed_s`` is this turn's own solve and flight time (0 when
    reused).
    """

    leg_index: int
    status: TurnStatus
    reason: str
    result: RefinementResult | None
    solved_for: int | None
    elapsed_s: float

    @property
    def refined(self) -> bool:
        return self.status == "refined"

    @property
    def duration_s(self) -> float:
        return 0.0 if self.result is None else float(self.result.horizon_s)


@dataclass(frozen=True)
class RefinedSurvey:
    """A survey with every turn-around refined: the kinematic survey, the outcome per
    turn (in leg order), the number of distinct solves, and the leg start times and
    total duration with the refined turns' durations in place of the kinematic ones."""

    survey: Survey
    turns: tuple[TurnRefinement, ...]
    solves: int
    t_start_s: tuple[float, ...]
    total_duration_s: float
    elapsed_s: float

    @property
    def status(self) -> SurveyRefinementStatus:
        """``refined``: every turn; ``partial``: some turns refined or kept (a robust
        kinematic turn kept over a refinement that is not), the rest failed; ``failed``:
        none refined or kept; ``no_turns``: a survey of one lane has nothing to refine."""
        if not self.turns:
            return "no_turns"
        done = sum(t.refined for t in self.turns)
        settled = done + sum(t.status == "kept" for t in self.turns)
        return "refined" if done == len(self.turns) else "partial" if settled else "failed"

    def turn(self, leg_index: int) -> TurnRefinement | None:
        return next((t for t in self.turns if t.leg_index == leg_index), None)

    @property
    def not_flown(self) -> tuple[int, ...]:
        """Legs with no trajectory the closed loop flies: legs that needed the OCP and were
        not refined (a turn whose refinement failed keeps its kinematic plan, flown or
        not)."""
        out = []
        for leg in self.survey.legs:
            turn = self.turn(leg.index)
            flown = (turn is not None and turn.refined) or not leg.needs_refinement
            if not flown:
                out.append(leg.index)
        return tuple(out)

    def leg_samples(self) -> dict[int, Trajectory]:
        """The refined reference of each refined turn (times from the leg's start): what
        replaces the kinematic samples in the mission's path."""
        return {
            t.leg_index: t.result.dense for t in self.turns if t.refined and t.result is not None
        }


# two turns whose congruence keys differ by no more than this (m, and entries of
# rotation matrices, m/s of current, of a unit gravity vector) are one problem: the
# rounding of the poses a survey computes (the GeoJSON example's turns on one side
# differ by 3e-14 m), not a different turn
CONGRUENCE_TOLERANCE = 1e-9


def congruence_key(plant: Plant, start: Array, goal: Array) -> Array:
    """What a turn's refinement depends on (see the module docstring): the relative
    displacement (4x4, flattened), the current in the start's body frame and, with
    restoring forces, the gravity direction in it; compared by :func:`congruent`."""
    R = start[:3, :3]
    parts = [se3_compose(se3_inverse(start), goal).ravel(), R.T @ plant.current_ned]
    if plant.vehicle.has_restoring_forces:
        parts.append(R.T @ np.array([0.0, 0.0, 1.0]))
    return np.concatenate(parts)


def congruent(key: Array, other: Array) -> bool:
    """Whether two turns' :func:`congruence_key` agree to :data:`CONGRUENCE_TOLERANCE`.

    A tolerance, not rounded keys: a key rounded to 1e-9 and compared as bytes told
    ``-0.0`` from ``0.0`` (a rotation entry of -6e-18 against one of 0), and the
    GeoJSON example's four congruent turns on one side were solved as two problems;
    any rounding also splits values either side of its half-way points."""
    return key.shape == other.shape and bool(np.max(np.abs(key - other)) <= CONGRUENCE_TOLERANCE)


def move_trajectory(trajectory: Trajectory, motion: Array) -> Trajectory:
    """``trajectory`` carried by the rigid motion ``motion`` (4x4): positions
    ``R p + t``, attitudes ``R R_k``; body velocities and controls unchanged."""
    R, t = motion[:3, :3], motion[:3, 3]
    quaternions = np.array(
        [rotation_to_quaternion(R @ quaternion_to_rotation(q)) for q in trajectory.quaternion]
    )
    # keep the sign continuous along the samples (q and -q are the same attitude)
    for k in range(1, len(quaternions)):
        if float(quaternions[k] @ quaternions[k - 1]) < 0.0:
            quaternions[k] = -quaternions[k]
    return dataclasses.replace(
        trajectory,
        position=trajectory.position @ R.T + t,
        quaternion=quaternions.reshape(trajectory.quaternion.shape),
    )


def _moved_result(result: RefinementResult, motion: Array, solved_for: int) -> RefinementResult:
    """A refinement of a congruent turn carried onto this one (gains and figures as they
    are: they live in the reference's body frame)."""
    dense = move_trajectory(result.dense, motion)
    tracking = result.tracking
    if tracking is not None:
        tracking = dataclasses.replace(tracking, reference=dense)
    return dataclasses.replace(
        result,
        dense=dense,
        grid=move_trajectory(result.grid, motion),
        tracking=tracking,
        notes=(
            *result.notes,
            f"the refinement of the congruent turn-around leg {solved_for}, moved",
        ),
    )


def _has_motions(plan: Plan | PhysicalPlan) -> bool:
    """Whether ``plan`` has a reference to warm-start from and to fly: a kinematic plan
    with motions, or a physical vehicle's word of trims and maneuvers."""
    if isinstance(plan, PhysicalPlan):
        return len(plan.samples.t_s) > 1
    return isinstance(plan, Plan) and bool(plan.segments)


def _turn_ends(plan: Plan | PhysicalPlan) -> tuple[Array, Array]:
    """The refinement's start and goal states (13): at rest in the water at the turn's
    poses for a kinematic survey (its legs are rest to rest); on the cruise trim for a
    physical vehicle's, its reference's own first and last states (the library turn
    starts on the lane's trim and ends exactly on the next lane's)."""
    if isinstance(plan, PhysicalPlan):
        states = plan.samples.states
        return np.array(states[0], dtype=float), np.array(states[-1], dtype=float)
    a, b = plan.start_pose, plan.goal_pose
    return (
        rest_state(a[:3, 3], rotation_to_quaternion(a[:3, :3])),
        rest_state(b[:3, 3], rotation_to_quaternion(b[:3, :3])),
    )


def _horizon(options: TurnRefinementOptions, leg: SurveyLeg) -> Horizon:
    plan = leg.plan
    if options.horizon_s is not None:
        if isinstance(options.horizon_s, tuple):
            return Horizon(options.horizon_s[0], options.horizon_s[1])
        return Horizon.fixed(float(options.horizon_s))
    if _has_motions(plan) and plan.total_duration_s > 0:
        nominal = float(plan.total_duration_s)
    else:
        distance, angle = se3_distance(plan.start_pose, plan.goal_pose)
        speed = options.max_speed_mps or DEFAULT_GUESS_SPEED_MPS
        nominal = 2.0 * max(distance / speed, angle / options.max_angular_rate_radps)
    nominal = max(nominal, MIN_HORIZON_S)
    if options.objective.kind == "energy":
        return Horizon.fixed(nominal)
    return Horizon(0.2 * nominal, 2.0 * nominal, nominal)


def _solve_turn(
    plant: Plant, leg: SurveyLeg, options: TurnRefinementOptions, keep: KeepIn | None = None
) -> tuple[TurnStatus, str, RefinementResult | None]:
    """Refine one turn-around and judge it (:func:`_judge`)."""
    plan = leg.plan
    start, goal = _turn_ends(plan)
    try:
        problem = RefinementProblem(
            plant=plant,
            start=start,
            goal=goal,
            horizon=_horizon(options, leg),
            objective=options.objective,
            limits=PathLimits(
                max_speed_mps=options.max_speed_mps,
                control_margin=options.control_margin,
                keep_in=None if keep is None else keep.rows,
            ),
        )
    except (ProblemError, ModelError) as exc:
        return "failed", f"no refinement problem: {exc.field}: {exc.reason}", None
    warm = plan.samples if _has_motions(plan) and len(plan.samples.t_s) > 1 else None
    if options.warm_start == "none":
        warm = None
    solve = options.refine
    dt = max(solve.sample_dt_s, problem.horizon.maximum_s / (MAX_TURN_SAMPLES - 1))
    if dt != solve.sample_dt_s:
        solve = dataclasses.replace(solve, sample_dt_s=dt)
    if options.warm_start == "best" and warm is not None:
        result = refine_from_both(problem, solve, warm)
    else:
        result = refine(problem, solve, warm_start=warm)
    status, reason = _judge(result, plan, keep)
    return status, reason, result


def _judge(
    result: RefinementResult, plan: Plan | PhysicalPlan, keep: KeepIn | None
) -> tuple[TurnStatus, str]:
    """Whether a turn's refinement replaces its kinematic turn (``refined``), is passed
    over for it (``kept``: a robust kinematic turn that keeps in, against a fragile
    refinement), or ``failed``, with the reason."""
    tracked = result.tracking_verification
    if result.status != "solved":
        why = f"the refinement ended {result.status} ({result.solver_status})"
        if keep is not None:
            why += (
                "; it was to keep within the area buffered by the run-out (u <= "
                f"{keep.relative[0]:.3g} m past the turn's start along its lane): the turn "
                "cannot keep in, or the solver did not find how"
            )
        return "failed", why
    if keep is not None:
        out = keep.excursion_m(result.dense.position)
        if out > KEEP_IN_TOLERANCE_M:
            return (
                "failed",
                f"solved, but the refined turn leaves the area buffered by the run-out by "
                f"{out:.2g} m (its keep-in box is not the region there: a slanted edge)",
            )
    if tracked is None:
        return "failed", "the refinement has no closed-loop verification"
    if not tracked.flown:
        return "failed", f"solved, but the closed loop does not fly it: {tracked.reason}"
    solved = (
        f"solved in {result.iterations} iterations (objective {result.objective:.4g}); the "
        f"nominal closed loop ends {tracked.nominal.final_position_error_m:.2g} m from the goal"
    )
    kinematic = plan.tracking_verification
    # a robust kinematic turn is kept over a fragile refinement only if it keeps in too
    # (a turn begun at the run-out's end swung 4.5 m past it on the schema's GeoJSON
    # survey: missions.survey now begins it inside the run-out)
    kinematic_out = 0.0
    if keep is not None and _has_motions(plan) and len(plan.samples.t_s) > 0:
        kinematic_out = keep.excursion_m(plan.samples.position)
    keeps_in = kinematic_out <= KEEP_IN_TOLERANCE_M
    if not keeps_in:
        solved += (
            f"; it keeps within the area buffered by the run-out, which its kinematic turn "
            f"leaves by {kinematic_out:.2g} m"
        )
    if tracked.robust is False and plan.planned and kinematic and kinematic.robust and keeps_in:
        # the refinement would trade a turn that holds under the model error and the
        # offset for one that does not (the schema's GeoJSON survey: a refined turn
        # 10.8 m off with the model error, its kinematic turn 0.45 m): keep the latter
        return (
            "kept",
            f"{solved}, but it is {tracked.fragility}, where the kinematic turn holds "
            "under every disturbed case: the kinematic turn is kept",
        )
    if tracked.robust is False:
        solved += f"; {tracked.fragility}"
    return "refined", solved


Solved = tuple[SurveyLeg, TurnStatus, str, RefinementResult | None]


def _fresh_turn(
    plant: Plant, leg: SurveyLeg, options: TurnRefinementOptions, keep: KeepIn | None
) -> tuple[Solved, TurnRefinement]:
    """A turn solved for itself, its reason saying how far the kinematic turn the mission
    then flies leaves the buffered area."""
    started = time.perf_counter()
    status, reason, result = _solve_turn(plant, leg, options, keep)
    if keep is not None and status == "failed" and _has_motions(leg.plan):
        out_m = keep.excursion_m(leg.plan.samples.position)
        if out_m > KEEP_IN_TOLERANCE_M:
            reason += (
                f"; its kinematic turn, which the mission flies, leaves the area "
                f"buffered by the run-out by {out_m:.2g} m"
            )
    turn = TurnRefinement(leg.index, status, reason, result, None, time.perf_counter() - started)
    return (leg, status, reason, result), turn


def _reused_turn(leg: SurveyLeg, first: Solved, keep: KeepIn | None) -> TurnRefinement:
    """A turn congruent to one solved before: that refinement moved onto this turn, and
    checked against the region around it (which a slanted edge may change)."""
    original, status, reason, result = first
    a = leg.plan.start_pose
    motion = se3_compose(a, se3_inverse(original.plan.start_pose))
    moved = None if result is None else _moved_result(result, motion, original.index)
    if keep is not None and moved is not None and status != "failed":
        out_m = keep.excursion_m(moved.dense.position)
        if out_m > KEEP_IN_TOLERANCE_M:
            status = "failed"
            reason = (
                f"{reason}; moved here it leaves the area buffered by the run-out by {out_m:.2g} m"
            )
    return TurnRefinement(
        leg.index, status, f"{reason} (as leg {original.index})", moved, original.index, 0.0
    )


def refine_survey_turns(
    survey: Survey,
    plant: Plant,
    options: TurnRefinementOptions,
    *,
    on_progress: Callable[[int, int], None] | None = None,
) -> RefinedSurvey:
    """Refine every turn-around of ``survey`` (see the module docstring).

    ``plant`` is the survey's (vehicle, actuators, fluid, current): the refinement and
    its nominal closed loop are for the current the survey was planned in.
    ``options.refine.track`` must stay on: a refined turn is accepted only when its
    closed loop flies it.  ``on_progress(done, total)`` is called after each turn."""
    if not (options.refine.track and options.refine.verify):
        raise ModelError("refine.track", "a survey's refined turns are accepted in closed loop")
    t0 = time.perf_counter()
    turns_legs = [leg for leg in survey.legs if leg.kind == "turn"]
    solved: list[tuple[Array, Solved]] = []
    out: list[TurnRefinement] = []
    region = None
    if options.keep_in and isinstance(survey.area, LanePattern):
        region = survey.area.keep_in_region
    for done, leg in enumerate(turns_legs, start=1):
        keep = None if region is None else turn_keep_in(survey, leg, region)
        key = congruence_key(plant, leg.plan.start_pose, leg.plan.goal_pose)
        if keep is not None:  # congruent turns share their keep-in box too
            key = np.concatenate([key, keep.relative])
        first = next((turn for k, turn in solved if congruent(k, key)), None)
        if first is None:
            record, turn = _fresh_turn(plant, leg, options, keep)
            solved.append((key, record))
        else:
            turn = _reused_turn(leg, first, keep)
        out.append(turn)
        if on_progress is not None:
            on_progress(done, len(turns_legs))
    by_leg = {t.leg_index: t for t in out}
    starts, t = [], 0.0
    for leg in survey.legs:
        starts.append(t)
        mine = by_leg.get(leg.index)
        t += mine.duration_s if mine is not None and mine.refined else leg.plan.total_duration_s
    return RefinedSurvey(
        survey=survey,
        turns=tuple(out),
        solves=len(solved),
        t_start_s=tuple(starts),
        total_duration_s=t,
        elapsed_s=time.perf_counter() - t0,
    )


__all__ = [
    "KeepIn",
    "RefinedSurvey",
    "TurnRefinement",
    "TurnRefinementOptions",
    "congruence_key",
    "congruent",
    "move_trajectory",
    "refine_survey_turns",
    "turn_keep_in",
]
