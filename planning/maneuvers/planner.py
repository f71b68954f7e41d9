"""The physical vehicle's planner: from a start pose on the cruise trim to a goal pose on
it, a word of trims and maneuvers (:mod:`.words`) sampled as one reference, with its
time-varying LQR and its closed-loop flights (:mod:`tracking`).

Frames and units: poses are 4x4 (rotation body to NED, position NED in m); the plan
starts on the straight trim at the start's position and heading and ends on it at the
goal's position and heading (the roll and pitch are the trim's own: a torpedo holds no
other attitude at speed, whatever the request's quaternion says); times s; commands SI
inside (rad/s, rad), as the actuator set's ``to_api`` gives them out in rpm and degrees.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, quaternion_to_rotation, rotation_to_euler_zyx
from models.trajectory import Trajectory
from planning.maneuvers.library import LibraryOptions, ManeuverLibrary, maneuver_library
from planning.maneuvers.maneuver import solve_adjustment
from planning.maneuvers.poses import PlanarPose, place_trajectory
from planning.maneuvers.words import (
    ADJUSTMENT_S,
    Piece,
    Word,
    adjustment_target,
    adjustment_word,
    solve_words,
    trim_displacement,
)
from planning.planner import Status
from tracking import (
    TrackingController,
    TrackingDesignError,
    TrackingOptions,
    TrackingVerification,
    design_tracking,
    verify_tracking,
)

Array = NDArray[np.float64]

TRIM_SAMPLE_S = 0.05  # the trims' sampling: a 9 m turn's chord then sags 4e-5 m
STRAIGHT_SAMPLE_S = 1.0  # a straight run's (exact at any spacing; the design refines it)


@dataclass(frozen=True)
class PhysicalPlanOptions:
    """``library``: the cruise rpm, margin and maneuvers; ``tracking``: the LQR and the
    closed-loop cases; ``max_verifications``: how many of the fastest words to fly
    before answering with the best found; ``verify``: design and fly at all."""

    library: LibraryOptions = field(default_factory=LibraryOptions)
    tracking: TrackingOptions = field(default_factory=TrackingOptions)
    max_verifications: int = 3
    verify: bool = True


@dataclass(frozen=True)
class PlanPiece:
    """One segment of the plan: ``kind`` ``trim`` or ``maneuver``, its ``name``
    (``straight``, ``port``, ``straight-port``, ...), ``t_start_s``/``t_end_s`` and the
    pose it starts from (planar, NED)."""

    kind: str
    name: str
    t_start_s: float
    t_end_s: float
    start: PlanarPose
    turn_rate_rad_s: float
    depth_rate_mps: float
    commands: Array  # SI, the trim's constant commands (a maneuver's first)
    radius_m: float = math.inf  # a turning trim's horizontal radius (m)


@dataclass(frozen=True)
class PhysicalPlan:
    """What the physical planner found: ``status`` ``planned``, ``unflyable`` (the word
    reaches the goal but the nominal closed loop misses it) or ``unreachable``; the
    ``reason``; the ``word`` and its ``pieces``; the ``samples`` (the reference); the
    feedback and its flights; the ``library`` it came from and what it cost."""

    status: Status
    reason: str
    start_pose: Array
    goal_pose: Array
    word: str
    pieces: tuple[PlanPiece, ...]
    samples: Trajectory
    total_duration_s: float
    composition_error: tuple[float, float]
    tracking: TrackingController | None
    tracking_verification: TrackingVerification | None
    library: ManeuverLibrary
    timings_s: dict[str, float]
    notes: tuple[str, ...] = ()

    @property
    def planned(self) -> bool:
        return self.status == "planned"


def planar(pose: ArrayLike) -> PlanarPose:
    g = np.asarray(pose, dtype=float)
    heading = float(rotation_to_euler_zyx(g[:3, :3])[2])
    return PlanarPose(float(g[0, 3]), float(g[1, 3]), float(g[2, 3]), heading)


def _trim_samples(piece: Piece, t0: float) -> Trajectory:
    """A trim held ``piece.duration_s``, sampled every :data:`TRIM_SAMPLE_S` (and at its
    end), from the origin heading north: its exact helix (:meth:`TrimSolution.pose_at`,
    here for all samples at once)."""
    trim = piece.trim
    straight = abs(trim.turn_rate_rad_s) < 1e-15
    # a straight trim's position is linear in time and its attitude constant: the
    # reference's linear interpolation is exact at any spacing (a 10 km lane is then
    # 8400 samples, not 168 000)
    step = STRAIGHT_SAMPLE_S if straight else TRIM_SAMPLE_S
    n = max(1, int(np.ceil(piece.duration_s / step - 1e-9)))
    t = np.linspace(0.0, piece.duration_s, n + 1)
    v = trim.velocity_ned_mps
    rate = trim.turn_rate_rad_s
    heading = rate * t
    if abs(rate) < 1e-15:
        north, east = v[0] * t, v[1] * t
    else:
        north = (v[0] * np.sin(heading) + v[1] * (np.cos(heading) - 1.0)) / rate
        east = (-v[0] * (np.cos(heading) - 1.0) + v[1] * np.sin(heading)) / rate
    position = np.column_stack([north, east, v[2] * t]) + trim.state[0:3]
    attitude = Rotation.from_euler("z", heading[:, None]) * Rotation.from_quat(
        trim.state[3:7], scalar_first=True
    )
    quaternion = np.asarray(attitude.as_quat(canonical=True, scalar_first=True), dtype=float)
    return Trajectory(
        t_s=t + t0,
        position=position,
        quaternion=quaternion,
        velocity=np.tile(trim.state[7:13], (len(t), 1)),
        controls=np.tile(trim.controls, (len(t), 1)),
    )


def sample_word(word: Word, start: PlanarPose) -> tuple[Trajectory, tuple[PlanPiece, ...]]:
    """The reference of ``word`` from ``start``: its pieces sampled and placed, each
    piece's first sample replacing the last one of the piece before (they are the same
    state, up to the OCP's goal tolerance at a maneuver's end)."""
    parts: list[Trajectory] = []
    pieces: list[PlanPiece] = []
    at, t = start, 0.0
    for piece in word.pieces:
        if piece.maneuver is None:
            if piece.duration_s <= 0.0:
                continue
            local = _trim_samples(piece, 0.0)
            move = trim_displacement(piece.trim, piece.duration_s)
            commands = piece.trim.controls
            rate, depth_rate = piece.trim.turn_rate_rad_s, piece.trim.depth_rate_mps
            radius = piece.trim.radius_m
        else:
            local = piece.maneuver.trajectory
            move = piece.maneuver.displacement
            commands = local.controls[0]
            rate, depth_rate, radius = float("nan"), float("nan"), math.inf
        placed_part = place_trajectory(local, at, t)
        duration = float(local.t_s[-1] - local.t_s[0])
        pieces.append(
            PlanPiece(
                piece.kind,
                piece.name,
                t,
                t + duration,
                at,
                rate,
                depth_rate,
                np.asarray(commands, dtype=float),
                radius,
            )
        )
        parts.append(placed_part)
        at, t = at.compose(move), t + duration
    # at a joint the later piece's first sample stands for both: its commands start there
    keep = [p if k == len(parts) - 1 else _drop_last(p) for k, p in enumerate(parts)]
    reference = Trajectory(
        t_s=np.concatenate([p.t_s for p in keep]),
        position=np.concatenate([p.position for p in keep]),
        quaternion=np.concatenate([p.quaternion for p in keep]),
        velocity=np.concatenate([p.velocity for p in keep]),
        controls=np.concatenate([p.controls for p in keep]),
    )
    return reference, tuple(pieces)


def _drop_last(part: Trajectory) -> Trajectory:
    return Trajectory(
        part.t_s[:-1],
        part.position[:-1],
        part.quaternion[:-1],
        part.velocity[:-1],
        part.controls[:-1],
    )


def _verify(
    plant: Plant, reference: Trajectory, goal: Array, options: PhysicalPlanOptions
) -> tuple[TrackingController | None, TrackingVerification | None, str]:
    """The LQR along ``reference`` and its closed-loop cases (the plant's current is
    the ``current`` case: the word was composed in still water)."""
    still = plant.with_current(np.zeros(3)) if plant.has_current else plant
    try:
        controller = design_tracking(still, reference, options.tracking.weights)
    except TrackingDesignError as error:
        return None, None, error.reason
    tracked = verify_tracking(
        still,
        controller,
        goal,
        options.tracking.verification,
        unexpected_current_ned=plant.current_ned,
    )
    return controller, tracked, ""


# an adjustment is solved (an OCP, a second or two) only where every word of the library
# takes this much longer than the straight run along the goal's distance would
ADJUSTMENT_WORTH = 1.3
# the adjustment's collocation intervals over its 20 s: 2 a second (its OCP warm in 0.5 s;
# the feedback holds what the collocation leaves, 1e-4 m at the goal measured)
ADJUSTMENT_INTERVALS = 40


def _with_adjustment(
    plant: Plant,
    library: ManeuverLibrary,
    relative: PlanarPose,
    words: list[Word],
    timings: dict[str, float],
) -> list[Word]:
    """``words`` with the ``S adjustment`` word first, where the goal lies near the line
    ahead (:func:`.words.adjustment_target`) and the library's words go a long way round
    (a goal 100 m dead ahead: the straight run drifts 0.011 deg off its heading, 1.9 cm
    in 100 m, and the fastest word of turn blocks took 197 s, two loops, against 84 s)."""
    target = adjustment_target(library, relative)
    if target is None:
        return words
    speed = float(np.linalg.norm(library.velocity_ned_mps("straight")[:2]))
    direct = float(np.hypot(relative.north_m, relative.east_m)) / speed
    if words and words[0].duration_s <= ADJUSTMENT_WORTH * direct:
        return words
    t0 = time.perf_counter()
    la, displacement = target
    options = library.options
    adjustment = solve_adjustment(
        plant,
        library.trims["straight"],
        displacement,
        ADJUSTMENT_S,
        options.control_margin,
        ADJUSTMENT_INTERVALS,
    )
    timings["adjustment"] = time.perf_counter() - t0
    if not adjustment.solved:
        return words
    return [adjustment_word(library, la, adjustment), *words]


def _goal_on_trim(library: ManeuverLibrary, goal: PlanarPose) -> Array:
    """The goal pose as the plan ends there: the goal's position and heading, the
    straight trim's roll and pitch (4x4)."""
    trim = library.trims["straight"]
    g = np.eye(4)
    g[:3, :3] = euler_zyx_to_rotation(trim.roll_rad, trim.pitch_rad, goal.heading_rad)
    g[:3, 3] = goal.position
    return g


def unreachable_plan(
    library: ManeuverLibrary, start: PlanarPose, goal: PlanarPose, why: str,
    timings: dict[str, float],
) -> PhysicalPlan:  # fmt: skip
    """The ``unreachable`` answer: the straight trim's first sample at the start, the
    goal's distance and heading difference as the composition error."""
    empty = _trim_samples(Piece("straight", library.trims["straight"], 0.0), 0.0)
    relative = start.inverse().compose(goal)
    return PhysicalPlan(
        "unreachable", why, _goal_on_trim(library, start), _goal_on_trim(library, goal), "", (),
        place_trajectory(empty, start, 0.0), 0.0,
        (float(np.linalg.norm(relative.position)), abs(relative.heading_rad)),
        None, None, library, timings, tuple(library.notes),
    )  # fmt: skip


def _flown(
    plant: Plant, word: Word, start: PlanarPose, goal: PlanarPose, library: ManeuverLibrary,
    options: PhysicalPlanOptions, timings: dict[str, float],
) -> PhysicalPlan:  # fmt: skip
    """``word`` sampled from ``start``, its miss of ``goal``, and (``options.verify``)
    its feedback and closed-loop flights."""
    goal_4x4 = _goal_on_trim(library, goal)
    t2 = time.perf_counter()
    reference, pieces = sample_word(word, start)
    reached = reference.states[-1]
    heading_end = float(rotation_to_euler_zyx(quaternion_to_rotation(reached[3:7]))[2])
    miss = (
        float(np.linalg.norm(reached[0:3] - goal.position)),
        abs(float(np.angle(np.exp(1j * (heading_end - goal.heading_rad))))),
    )
    timings["sampling"] = timings.get("sampling", 0.0) + time.perf_counter() - t2
    controller, tracked = None, None
    status: Status = "planned"
    duration = float(reference.t_s[-1])
    reason = f"{word.label}: {len(pieces)} trims and maneuvers, {duration:.6g} s"
    if options.verify:
        t3 = time.perf_counter()
        controller, tracked, failure = _verify(plant, reference, goal_4x4, options)
        timings["tracking"] = timings.get("tracking", 0.0) + time.perf_counter() - t3
        if tracked is None:
            status, reason = "unflyable", f"no tracking feedback could be designed: {failure}"
        elif not tracked.flown:
            status = "unflyable"
            reason = (
                f"{word.label} reaches the goal, but the tracking feedback cannot "
                f"hold the vehicle on it: {tracked.reason}"
            )
        else:
            reason += f"; {tracked.reason}"
    return PhysicalPlan(
        status, reason, _goal_on_trim(library, start), goal_4x4, word.label, pieces, reference,
        duration, miss, controller, tracked, library, dict(timings), tuple(library.notes),
    )  # fmt: skip


def fly_words(
    plant: Plant, library: ManeuverLibrary, start: PlanarPose, goal: PlanarPose,
    words: list[Word], options: PhysicalPlanOptions, timings: dict[str, float],
) -> PhysicalPlan:  # fmt: skip
    """The first of the fastest ``options.max_verifications`` words (fastest first) whose
    closed loop flies robustly; else the fastest that flies nominally; else the first
    tried (``unflyable``).  ``words`` must not be empty."""
    best: PhysicalPlan | None = None
    fragile: list[PhysicalPlan] = []
    for word in words[: max(1, options.max_verifications)]:
        plan = _flown(plant, word, start, goal, library, options, timings)
        tracked = plan.tracking_verification
        if plan.planned and (tracked is None or tracked.robust is not False):
            if fragile:
                plan = dataclasses.replace(
                    plan,
                    reason=plan.reason + f"; preferred to {len(fragile)} faster word(s) the "
                    "closed loop flies only nominally",
                )
            return plan
        if plan.planned:
            fragile.append(plan)
        elif best is None:
            best = plan
    if fragile:
        return fragile[0]
    assert best is not None
    return best


def plan_physical(
    plant: Plant,
    start_pose: ArrayLike,
    goal_pose: ArrayLike,
    options: PhysicalPlanOptions | None = None,
) -> PhysicalPlan:
    """Plan on the physical vehicle from ``start_pose`` to ``goal_pose`` (4x4, NED) on
    its cruise trim (:mod:`.planner`).  Raises :class:`~.library.LibraryError` where no
    library exists (no straight run or no turn within the margin at that rpm)."""
    options = options or PhysicalPlanOptions()
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    library = maneuver_library(plant, options.library)
    timings["library"] = time.perf_counter() - t0
    start = planar(start_pose)
    goal = planar(goal_pose)
    relative = start.inverse().compose(goal)
    t1 = time.perf_counter()
    words, why = solve_words(library, relative)
    timings["search"] = time.perf_counter() - t1
    words = _with_adjustment(plant, library, relative, words, timings)
    if not words:
        return unreachable_plan(library, start, goal, why, timings)
    return fly_words(plant, library, start, goal, words, options, timings)


__all__ = [
    "PhysicalPlan",
    "PhysicalPlanOptions",
    "PlanPiece",
    "fly_words",
    "plan_physical",
    "planar",
    "sample_word",
    "unreachable_plan",
]
