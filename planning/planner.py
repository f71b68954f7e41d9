"""Motion planning by concatenating kinematic motions of verified decoupling fields.

Given a start and a goal configuration ``g_start, g_goal`` (4x4, NED), the
planner looks for displacements ``xi_i = L_i V_i`` with every ``V_i`` a member of
a decoupling family of :func:`models.decoupling.analyse_decoupling` such that

    g_goal = g_start exp(xi_1) exp(xi_2) ... exp(xi_k),

each segment a rest-to-rest kinematic motion (:mod:`planning.timescaling`)
with the open-loop controls of :mod:`planning.controls`.

Search.  A family of kind ``subspace`` contributes ``xi = B y`` with ``y`` free,
a ``ray`` ``xi = y b`` with ``y >= 0``, a ``cone`` ``xi = B y`` with ``y^T Q y = 0``
and the sign conditions ``s xi_i >= 0``.  Each sequence of families (up to
``segment_budget`` segments, consecutive repeats of a one-dimensional family
merged) is a nonlinear least-squares problem in the ``y``, solved from several
seeded random starts; all sequences of one length and all their starts are
solved together by the batched Levenberg-Marquardt of :mod:`planning.search`,
shortest sequences first.  Among the exact solutions (pose error below ``1e-9``
m and rad), the plan of least total duration under the limits wins, once its
fields are re-checked as decoupling (lazily, least duration first).  Longer
sequences are tried only while no length has a solution, or while the best plan
takes more than ``SLOW_PLAN_FACTOR`` times :func:`duration_lower_bound`
(``exhaustive`` tries all).  A fully actuated set (a six-dimensional subspace family) and any goal
whose screw ``log(g_start^-1 g_goal)`` is itself a member get the single screw
motion in closed form.

A goal the fields cannot reach is answered, not raised: status
``unreachable``, the directions of se(3) that the decoupling fields and their
brackets leave out (body frame at the start), and the closest configuration
that the search reached.

Every exact plan then gets its tracking feedback (:mod:`tracking`: a time-varying
LQR along the sampled plan) and is flown in closed loop on the full forced dynamics
(CVODES), nominally and under disturbances.  A plan whose nominal closed loop ends
beyond the tracking tolerance is ``unflyable`` (exact, but not flown), never
``unreachable``: the open-loop replay of the controls is kept as information only,
since straight running is open-loop unstable and no vehicle flies open loop.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.actuators import COORDINATE_NAMES
from models.decoupling import (
    DecouplingFamily,
    DecouplingResult,
    analyse_decoupling,
    check_candidate,
)
from models.dynamics import IntegrationOptions, rest_state, simulate_piecewise_polynomial
from models.plant import Plant
from models.se3 import (
    rotation_to_quaternion,
    se3_compose,
    se3_distance,
    se3_exp,
    se3_inverse,
    se3_log,
    so3_log,
)
from models.trajectory import Trajectory, Verification, compare_with_plan
from models.vehicle import ModelError
from planning.controls import (
    KinematicSegment,
    PiecewisePolynomial,
    sample_times,
    segment_control_coefficients,
    segment_control_factors_batch,
)
from planning.restoring import compensation, gravity_feedforward, needs_compensation
from planning.search import Candidate, compose, family_sequences, solve_sequences
from planning.timescaling import PROFILES, Profile, minimum_durations, peak_rate
from tracking import (
    TrackingController,
    TrackingDesignError,
    TrackingOptions,
    TrackingVerification,
    design_tracking,
    verify_tracking,
)

Array = NDArray[np.float64]
Status = Literal["planned", "unreachable", "unflyable"]

GOAL_TOLERANCE_M = 1e-6
GOAL_TOLERANCE_RAD = 1e-6
_MAX_SAMPLES = 200_000
# CVODES tolerance of the open-loop replay (relative and absolute): information only,
# so a cheap one (at 1e-10 a 10 km transect ends 1.4e-5 m off, at 1e-12 1e-9 m)
SCREEN_RTOL = 1e-9
# the restoring acceleration's part (relative) that the feedforward may leave unbalanced
# before the plan says so: above rounding, far below a part that matters
UNBALANCED_RESTORING = 1e-9


# --- inputs ---------------------------------------------------------------------


@dataclass(frozen=True)
class Limits:
    """Kinematic limits of a plan: ``max_speed_mps`` bounds ``|nu|`` (m/s, body frame) and
    ``max_angular_rate_radps`` bounds ``|Omega|`` (rad/s).  Control bounds come from the
    actuators' ``max_controls``."""

    max_speed_mps: float
    max_angular_rate_radps: float

    def __post_init__(self) -> None:
        for name in ("max_speed_mps", "max_angular_rate_radps"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ModelError(f"limits.{name}", "must be a positive finite number")


# A plan slower than this many times duration_lower_bound sends the search on to
# longer sequences (measured: good plans come out at 1.3 to 3.2 times the bound)
SLOW_PLAN_FACTOR = 4.0


def duration_lower_bound(target: Array, limits: Limits, profile: Profile) -> float:
    """No rest-to-rest plan to the displacement ``target`` (4x4, body frame at the
    start) is faster than this (s): every segment's speed and turn rate average at
    most ``1 / peak_rate`` of their peaks, and the path is at least as long as the
    straight line and turns at least through the rotation angle."""
    rate = peak_rate(profile)
    distance = float(np.linalg.norm(target[:3, 3]))
    angle = float(np.linalg.norm(so3_log(target[:3, :3])))
    return max(rate * distance / limits.max_speed_mps, rate * angle / limits.max_angular_rate_radps)


# --- results --------------------------------------------------------------------


@dataclass(frozen=True)
class PlanSegment:
    """One kinematic motion: body velocity ``s'(t) extent field`` on
    ``[t_start_s, t_start_s + duration_s]``.

    Attributes
    ----------
    field : (6,) array
        The decoupling field ``V`` (unit norm, body-velocity coordinates).
    extent : float
        ``L >= 0``: the segment is ``exp(L V)``.
    coefficients : (m, n) array
        Control ``a`` is ``sum_j coefficients[a, j] (t - t_start_s)^j`` (actuator units).
    family_index, family_kind
        Which family of the decoupling analysis ``V`` belongs to.
    binding_limit : str
        The limit that sets the duration (``max_speed``, ``max_angular_rate``,
        ``max_controls[a]``, or ``requested`` when the caller asked for a longer one).
    decoupling_residual : float
        Relative part of ``nabla~_V V`` outside span Y (independent re-check).
    description : str
        The motion in words; ``unusual`` flags reverse surge or turns without surge.
    """

    field: Array
    extent: float
    duration_s: float
    t_start_s: float
    profile: Profile
    coefficients: Array
    family_index: int
    family_kind: str
    binding_limit: str
    decoupling_residual: float
    description: str
    unusual: bool


@dataclass(frozen=True)
class Plan:
    """The answer of :func:`plan_motion`.

    ``status`` is ``planned`` (the composition reaches the goal within 1e-6 m and
    1e-6 rad and the nominal closed loop ends within the tracking tolerance),
    ``unflyable`` (the composition is exact, but the closed loop does not arrive:
    saturation, too little authority, or a failed simulation; ``reason`` says which)
    or ``unreachable`` (no sequence of motions reaches the goal, with ``reason``).
    ``samples`` is the planned trajectory sampled at ``sample_dt_s`` (the reference
    that ``tracking`` holds the vehicle on); ``tracking_verification`` the closed-loop
    cases; ``verification`` the open-loop replay of the controls (information);
    ``composition_error`` the position (m) and attitude (rad) error of the kinematic
    composition itself.
    ``missing_directions`` (6 x d, body frame at the start) and
    ``unreachable_directions`` (their names) say what the decoupling fields cannot
    change; ``closest_pose`` is the closest configuration the search reached.
    ``timings_s`` holds ``analysis``, ``search``, ``assembly``, ``tracking`` (gain
    design and closed-loop cases) and ``verification`` (the open-loop replay)."""

    status: Status
    reason: str
    input_names: tuple[str, ...]
    input_fields: Array
    start_pose: Array
    goal_pose: Array
    segments: tuple[PlanSegment, ...]
    controls: PiecewisePolynomial
    samples: Trajectory
    verification: Verification | None
    composition_error: tuple[float, float]
    missing_directions: Array
    unreachable_directions: tuple[str, ...]
    closest_pose: Array | None
    total_duration_s: float
    sample_dt_s: float
    timings_s: dict[str, float] = field(default_factory=dict)
    tracking: TrackingController | None = None
    tracking_verification: TrackingVerification | None = None

    @property
    def planned(self) -> bool:
        return self.status == "planned"


# --- the search -------------------------------------------------------------------


def _members_verified(
    plant: Plant, families: Sequence[DecouplingFamily], candidate: Candidate
) -> bool:
    for xi, idx in zip(candidate.xis, candidate.indices, strict=True):
        if np.linalg.norm(xi) == 0.0:
            continue
        if not families[idx].contains(xi):
            return False
        if not check_candidate(plant, xi).decoupling:
            return False
    return True


def _drop_empty(candidate: Candidate) -> Candidate:
    """Leave out segments too short to matter: removing one of extent below 1e-8 moves
    the end by less than that (the goal tolerance is 1e-6), and a rest-to-rest motion
    over it would only cost time or, without control bounds, huge brief controls."""
    keep = [k for k, xi in enumerate(candidate.xis) if np.linalg.norm(xi) > 1e-8]
    return Candidate(
        candidate.xis[keep].reshape(-1, 6),
        tuple(candidate.indices[k] for k in keep),
        candidate.error,
        candidate.exact,
    )


# --- segment assembly ---------------------------------------------------------------


def describe_motion(xi: ArrayLike) -> tuple[str, bool]:
    """The motion of a body velocity in words, and whether it is unusual for a torpedo
    (surge in reverse, or turning with no surge)."""
    x = np.asarray(xi, dtype=float)
    big = np.abs(x) > 1e-9 * max(float(np.abs(x).max()), 1e-300)
    words = []
    for i in np.flatnonzero(big):
        sense = ""
        if i == 0:
            sense = " forward" if x[0] > 0 else " in reverse"
        words.append(COORDINATE_NAMES[i] + sense)
    turning = bool(big[3:].any())
    unusual = bool(big[0] and x[0] < 0) or (turning and not big[0] and big[1:3].any())
    return " + ".join(words) if words else "rest", unusual


def _segments(
    plant: Plant,
    xis: Array,
    indices: Sequence[int],
    families: Sequence[DecouplingFamily],
    limits: Limits,
    profile: Profile,
    durations_s: Sequence[float | None] | None = None,
) -> list[PlanSegment]:
    out: list[PlanSegment] = []
    t = 0.0
    alphas, betas, durations, bindings = _least_durations(
        plant, np.asarray(xis, dtype=float).reshape(-1, 6), limits, profile
    )
    for k, (xi, idx) in enumerate(zip(xis, indices, strict=True)):
        alpha, beta = alphas[k], betas[k]
        duration, binding = float(durations[k]), bindings[k]
        wanted = None if durations_s is None else durations_s[k]
        if wanted is not None and wanted > duration:
            # a longer duration asked for (a survey's average speed); never a shorter one
            duration, binding = float(wanted), "requested"
        extent = float(np.linalg.norm(xi))
        check = check_candidate(plant, xi)
        text, unusual = describe_motion(xi)
        out.append(
            PlanSegment(
                field=xi / extent,
                extent=extent,
                duration_s=duration,
                t_start_s=t,
                profile=profile,
                coefficients=segment_control_coefficients(profile, alpha, beta, duration),
                family_index=int(idx),
                family_kind=families[idx].kind if families else "subspace",
                binding_limit=binding,
                decoupling_residual=check.residual,
                description=text,
                unusual=unusual,
            )
        )
        t += duration
    return out


def segment_duration(segments: Sequence[PlanSegment]) -> float:
    return float(sum(s.duration_s for s in segments))


def _total_durations(
    plant: Plant,
    candidates: Sequence[Candidate],
    limits: Limits,
    profile: Profile,
) -> list[float]:
    """Least total duration (s) of each candidate, all segments evaluated at once."""
    if not candidates:
        return []
    xis = np.vstack([c.xis for c in candidates])
    durations = _least_durations(plant, xis, limits, profile)[2]
    ends = np.cumsum([len(c.xis) for c in candidates])
    return [float(d.sum()) for d in np.split(durations, ends[:-1])]


def _least_durations(
    plant: Plant,
    xis: Array,
    limits: Limits,
    profile: Profile,
) -> tuple[Array, Array, Array, list[str]]:
    """The control factors ``alpha, beta (N, m)`` of the motions ``exp(xi)`` of the rows
    of ``xis (N, 6)``, their least rest-to-rest durations (s) under ``limits`` and the
    control bounds, and the limits that bind."""
    actuators = plant.actuators
    alpha, beta, _ = segment_control_factors_batch(
        plant.vehicle, actuators.fields, plant.viscous, xis
    )
    durations, binding = minimum_durations(
        profile,
        xis,
        alpha,
        beta,
        max_speed_mps=limits.max_speed_mps,
        max_angular_rate_radps=limits.max_angular_rate_radps,
        max_controls=actuators.max_controls,
    )
    return alpha, beta, durations, binding


def _poses_at(segments: Sequence[PlanSegment], g_start: Array, t: Array) -> tuple[Array, Array]:
    """Planned poses ``(N, 4, 4)`` and body velocities ``(N, 6)`` at times ``t (N,)``."""
    poses = np.tile(g_start, (t.size, 1, 1))
    velocity = np.zeros((t.size, 6))
    g = g_start
    for s in segments:
        ks = KinematicSegment(s.extent * s.field, s.duration_s, s.t_start_s, s.profile, g)
        mask = (t >= s.t_start_s) & (t <= s.t_start_s + s.duration_s)
        poses[mask], velocity[mask] = ks.poses(t[mask])
        g = se3_compose(g, se3_exp(s.extent * s.field))
        poses[t > s.t_start_s + s.duration_s] = g
    # at a shared breakpoint the vehicle is at rest: both segments agree
    return poses, velocity


def _sample(
    plant: Plant,
    segments: Sequence[PlanSegment],
    g_start: Array,
    controls: PiecewisePolynomial,
    dt_s: float,
) -> tuple[Trajectory, float]:
    """The reference at the sample times, and the largest restoring acceleration its
    feedforward leaves over the largest there is (0 without restoring forces).  The
    feedforward is the segments' polynomial controls plus, for a vehicle with restoring
    forces, their compensation at the planned attitude (:mod:`planning.restoring`)."""
    total = segment_duration(segments)
    breaks = [s.t_start_s for s in segments] + [total]
    t = sample_times(total, dt_s, breaks)
    poses, velocity = _poses_at(segments, g_start, t)
    u = np.atleast_2d(controls(t)).reshape(t.size, controls.size)
    left = 0.0
    if needs_compensation(plant.vehicle, plant.actuators):
        extra, left = compensation(plant.model_vehicle, plant.actuators, poses[:, :3, :3])
        u = u + extra
    samples = Trajectory(
        t_s=t,
        position=poses[:, :3, 3].copy(),
        quaternion=rotation_to_quaternion(poses[:, :3, :3]),
        velocity=velocity,
        controls=u,
    )
    return samples, left


def _open_loop_replay(
    plant: Plant,
    segments: Sequence[PlanSegment],
    start: Array,
    goal: Array,
    controls: PiecewisePolynomial,
) -> Verification:
    """The open-loop controls simulated on the full dynamics (CVODES at the screening
    tolerance, ``POINTS_PER_SEGMENT`` points a segment), compared with the planned
    positions there: information only (an exact plan that is open-loop unstable drifts
    off without feedback, which says nothing about the plan).  The controls are the
    samples' feedforward without its sampling: the segments' polynomials, plus the
    restoring forces' compensation at the planned attitude where the vehicle has
    them."""
    gravity = None
    if needs_compensation(plant.vehicle, plant.actuators) and segments:
        gravity = gravity_feedforward(
            plant.model_vehicle,
            plant.actuators,
            start,
            [s.extent * s.field for s in segments],
            segments[0].profile,
        )
    sim = simulate_piecewise_polynomial(
        plant.dynamics,
        rest_state(start[:3, 3], rotation_to_quaternion(start[:3, :3])),
        controls.breakpoints,
        controls.coefficients,
        current_ned=plant.current_ned,
        gravity=gravity,
        options=IntegrationOptions(rtol=SCREEN_RTOL, atol=SCREEN_RTOL),
    )
    return compare_with_plan(sim, _poses_at(segments, start, sim.t_s)[0][:, :3, 3], goal)


def direction_names(missing: Array) -> tuple[str, ...]:
    """Names of the directions of se(3) in the columns of ``missing`` (body frame)."""
    names = []
    for k in range(missing.shape[1]):
        v = missing[:, k]
        axes = np.flatnonzero(np.abs(v) > 1e-6)
        label = " + ".join(("heave (depth)" if i == 2 else COORDINATE_NAMES[i]) for i in axes)
        names.append(label if axes.size == 1 else f"({label})")
    return tuple(names)


# --- the planner --------------------------------------------------------------------


@dataclass(frozen=True)
class PlanOptions:
    """How :func:`plan_motion` searches, samples and verifies a plan.

    Attributes
    ----------
    profile : {"cubic", "quintic"}
        The rest-to-rest time scaling of every segment.
    sample_dt_s : float, optional
        Step of the sampled trajectory (s); default 1/200 of the plan.  Coarsened if the
        plan would have more than ``max_samples`` samples (``Plan.sample_dt_s`` says).
    segment_budget : int
        Largest number of kinematic motions in a sequence.
    starts, max_sequences, seed
        Random starts per sequence, the most sequences tried, and the seed: the
        search is deterministic for a given seed.
    exhaustive : bool
        Search every sequence up to the budget for the least duration; by default the
        search stops after the shortest length that has a solution (more rest-to-rest
        segments rarely make a faster plan, and each length costs more than the last).
    max_verifications : int
        How many distinct exact plans (least duration first) to fly in closed loop
        before answering ``unflyable``, or (``tracking.prefer_robust``) before turning
        to slower and more tightly held versions of the fastest flown ones
        (:func:`_for_the_box`).
    max_samples : int
        The most samples of a plan's reference.
    verify : bool
        Design the tracking feedback and fly the plan in closed loop (the plan is
        ``unflyable`` if the nominal closed loop misses the goal).
    tracking : TrackingOptions, optional
        LQR weights, the closed-loop verification's cases, uncertainty box and
        tolerances, and ``prefer_robust``: a plan whose nominal closed loop flies but
        that does not hold across the box (or under the offset and current cases) gives
        way to the next plan that does, then to the fastest flown plans flown slower or
        with heavier gains; when none holds, the plan with the largest margin is the
        answer, its reason saying it is not robust.
    """

    profile: Profile = "cubic"
    sample_dt_s: float | None = None
    segment_budget: int = 6
    starts: int = 4
    max_sequences: int = 48
    exhaustive: bool = False
    max_verifications: int = 8
    max_samples: int = _MAX_SAMPLES
    seed: int = 0
    verify: bool = True
    tracking: TrackingOptions | None = None

    def __post_init__(self) -> None:
        if self.profile not in PROFILES:
            raise ModelError("profile", f"must be one of {', '.join(PROFILES)}")
        if self.segment_budget < 1:
            raise ModelError("segment_budget", "must be at least 1")
        dt = self.sample_dt_s
        if dt is not None and (not np.isfinite(dt) or dt <= 0):
            raise ModelError("sample_dt_s", "must be a positive finite number")


@dataclass(frozen=True)
class Motions:
    """The displacements a plan is assembled from: ``xis (k, 6)``, one row a motion
    ``exp(xi_i)`` (body frame at its start); the decoupling family of each
    (``family_indices``, default the first) and any longer durations asked for
    (``durations_s``, s, ``None``: the least under the limits)."""

    xis: Array
    family_indices: tuple[int, ...] | None = None
    durations_s: tuple[float | None, ...] | None = None


def assemble_plan(
    plant: Plant,
    g_start: ArrayLike,
    g_goal: ArrayLike,
    motions: Motions,
    limits: Limits,
    options: PlanOptions | None = None,
    *,
    analysis: DecouplingResult | None = None,
    timings_s: dict[str, float] | None = None,
) -> Plan:
    """A plan from given displacements on ``plant``: durations, controls, samples, the
    tracking feedback and the closed-loop check (``options.verify``).
    ``motions.durations_s`` may ask for longer durations of some segments (a shorter
    one than the least under the limits is raised to it); ``analysis``: the decoupling
    analysis the motions' families and the missing directions come from.  Used by
    :func:`plan_motion` and the survey."""
    opts = options or PlanOptions()
    timings = dict(timings_s or {})
    t0 = time.perf_counter()
    start = np.asarray(g_start, dtype=float)
    goal = np.asarray(g_goal, dtype=float)
    X = np.asarray(motions.xis, dtype=float).reshape(-1, 6)
    indices = list(motions.family_indices or [0] * len(X))
    families = analysis.families if analysis is not None else ()
    segments = _segments(plant, X, indices, families, limits, opts.profile, motions.durations_s)
    total = segment_duration(segments)
    controls = PiecewisePolynomial(
        breakpoints=np.array([s.t_start_s for s in segments] + [total]),
        coefficients=tuple(s.coefficients for s in segments),
        size=plant.actuators.size,
    )
    dt = _sample_step(total, opts)
    samples, unbalanced = _sample(plant, segments, start, controls, dt)
    reached = se3_compose(start, compose(X)) if len(X) else start
    composition = se3_distance(reached, goal)
    timings["assembly"] = time.perf_counter() - t0
    missing = analysis.missing_directions if analysis is not None else np.zeros((6, 0))
    status, reason = _composed_status(composition, len(segments), total)
    verification = None
    controller: TrackingController | None = None
    tracked: TrackingVerification | None = None
    if opts.verify and segments:
        controller, tracked, design_failure = _track(plant, samples, goal, opts, timings)
        # the open-loop replay stays as information (screening accuracy): it tells how
        # far the feedforward alone gets, not whether the plan can be flown
        t3 = time.perf_counter()
        verification = _open_loop_replay(plant, segments, start, goal, controls)
        timings["verification"] = time.perf_counter() - t3
        status, reason = _tracked_status(status, reason, tracked, design_failure, unbalanced)
    elif opts.verify:
        verification = Verification(
            composition[0], composition[1], 0.0, 0.0, True, "empty plan", samples.states
        )
    return Plan(
        status=status,
        reason=reason,
        input_names=plant.actuators.names,
        input_fields=plant.actuators.fields,
        start_pose=start,
        goal_pose=goal,
        segments=tuple(segments),
        controls=controls,
        samples=samples,
        verification=verification,
        composition_error=composition,
        missing_directions=missing,
        unreachable_directions=direction_names(missing) if status == "unreachable" else (),
        closest_pose=reached if status == "unreachable" else None,
        total_duration_s=total,
        sample_dt_s=dt,
        timings_s=timings,
        tracking=controller,
        tracking_verification=tracked,
    )


def _sample_step(total: float, opts: PlanOptions) -> float:
    """The samples' step (s): at most ``max_samples`` samples, a finer step than that
    coarsened (and reported)."""
    if opts.sample_dt_s is None:
        return max(total / min(200, opts.max_samples - 1), 1e-3)
    return max(float(opts.sample_dt_s), total / max(opts.max_samples - 1, 1))


def _composed_status(
    composition: tuple[float, float], count: int, total: float
) -> tuple[Status, str]:
    """``planned`` where the kinematic composition reaches the goal (1e-6 m and rad)."""
    if composition[0] > GOAL_TOLERANCE_M or composition[1] > GOAL_TOLERANCE_RAD:
        return "unreachable", (
            f"the kinematic composition misses the goal by {composition[0]:.3g} m and "
            f"{composition[1]:.3g} rad"
        )
    return "planned", f"{count} kinematic motion(s), {total:.6g} s"


def _track(
    plant: Plant, samples: Trajectory, goal: Array, opts: PlanOptions, timings: dict[str, float]
) -> tuple[TrackingController | None, TrackingVerification | None, str]:
    """The tracking feedback along ``samples`` and its closed-loop verification, or why
    no feedback could be designed.  The kinematic motions are exact in still water:
    that is the nominal plant the gains are designed on and the closed loop must fly;
    the plant's current is one of the disturbance cases."""
    t1 = time.perf_counter()
    options = opts.tracking or TrackingOptions()
    still = plant.with_current(np.zeros(3)) if plant.has_current else plant
    controller: TrackingController | None = None
    tracked: TrackingVerification | None = None
    design_failure = ""
    try:
        controller = design_tracking(still, samples, options.weights)
    except TrackingDesignError as error:
        design_failure = error.reason
    t2 = time.perf_counter()
    if controller is not None:
        tracked = verify_tracking(
            still,
            controller,
            goal,
            options.verification,
            unexpected_current_ned=plant.current_ned,
        )
        tracked.timings_s["design"] = t2 - t1
    timings["tracking"] = time.perf_counter() - t1
    return controller, tracked, design_failure


def _tracked_status(
    status: Status,
    reason: str,
    tracked: TrackingVerification | None,
    design_failure: str,
    unbalanced: float,
) -> tuple[Status, str]:
    """The plan's status and reason once its closed loop is flown (or no feedback could
    be designed)."""
    if status == "planned" and tracked is None:
        status = "unflyable"
        reason = (
            "the kinematic motions reach the goal exactly, but no tracking feedback "
            f"could be designed for them: {design_failure}"
        )
    elif status == "planned" and tracked is not None and not tracked.flown:
        status = "unflyable"
        reason = (
            "the kinematic motions reach the goal exactly, but the tracking feedback "
            f"cannot hold the vehicle on them: {tracked.reason}"
        )
    elif status == "planned" and tracked is not None:
        reason += f"; {tracked.reason}"
        if tracked.margin is not None:
            reason += f"; {_margin_text(tracked)}"
    if unbalanced > UNBALANCED_RESTORING:
        # the restoring forces along the motions have a part no input reaches: the
        # motions are then not exact on the full dynamics, whatever the feedback does
        reason += (
            f"; the restoring forces (C_G not at C_B) have a part the inputs cannot "
            f"balance along the motions, up to {100 * unbalanced:.3g} % of their largest"
        )
    return status, reason


def _margin_text(tracked: TrackingVerification) -> str:
    m = tracked.margin
    assert m is not None
    d, i = m.box.drag_scale, m.box.inertia_scale
    at_least = "at least " if m.at_limit else ""
    return (
        f"margin {at_least}{m.fraction:.2f} of the uncertainty box (drag x{d[0]:.3g} to "
        f"x{d[1]:.3g}, inertia x{i[0]:.3g} to x{i[1]:.3g}), {m.flights} more flights"
    )


def _robust(plan: Plan) -> bool:
    return plan.tracking_verification is None or plan.tracking_verification.robust is not False


def _margin_of(plan: Plan) -> float:
    tv = plan.tracking_verification
    return -1.0 if tv is None or tv.margin is None else tv.margin.fraction


def _over_fragile(plan: Plan, passed: Sequence[Plan], how: str = "") -> Plan:
    """``plan``, its reason naming the faster plans flown only nominally that it was
    preferred to (none: ``plan`` as it is) and ``how`` it was made to hold."""
    if not passed:
        return plan
    fastest = passed[0]
    fragility = fastest.tracking_verification.fragility if fastest.tracking_verification else ""
    return dataclasses.replace(
        plan,
        reason=plan.reason
        + f"; chosen for the uncertainty box{how}: preferred to {len(passed)} faster "
        f"plan(s) that the closed loop flies only nominally (the fastest, "
        f"{fastest.total_duration_s:.4g} s, is {fragility})",
    )


def _none_robust(plans: Sequence[Plan]) -> Plan:
    """The flown plan of the largest margin (the fastest of equal ones), when no plan
    tried holds across the box: its reason says so."""
    best = max(plans, key=lambda p: (_margin_of(p), -p.total_duration_s))
    if len(plans) == 1:
        return best
    return dataclasses.replace(
        best,
        reason=best.reason + f" (and so are the {len(plans) - 1} other flown plan(s) tried; "
        "this one has the largest margin)",
    )


# the flown plans of the largest margins given a second chance for the box, and how:
# ("weights", "slower"), the factor of Bryson's position and attitude tolerances (a
# heavier weight where the margin is lost) and that of the durations (the drag
# disturbance falls with the square of the speed, and a kinematic plan can always be
# flown slower).  Measured on 30 random surge-and-rudder goals (bench/
# bench_uncertainty_box.py) with the two plans of the largest margins each flown 1.5
# and 2.25 times slower and with halved tolerances, then 3 longer sequences: none of
# those made a plan hold that the plain preference had not found, and they cost 2.5 to
# 5.4 s of CPU a goal; on the survey turn-around, slower raised the margin from 0.60 to
# 0.70 at most, halved tolerances lowered it (0.55, 0.42).  So one try is left: the plan
# of the largest margin 1.5 times slower, the default gains
REMEDIED_PLANS = 1
REMEDIES = ((1.0, 1.5),)


def _heavier(options: TrackingOptions, factor: float) -> TrackingOptions:
    w = options.weights
    weights = dataclasses.replace(
        w, position_m=w.position_m * factor, attitude_rad=w.attitude_rad * factor
    )
    return dataclasses.replace(options, weights=weights)


def _for_the_box(
    plant: Plant,
    fragile: Sequence[Plan],
    limits: Limits,
    opts: PlanOptions,
    analysis: DecouplingResult,
    timings: dict[str, float],
    tried: list[Plan],
) -> Plan | None:
    """The first of the fragile plans' motions (those of the largest margins first),
    flown slower or with heavier gains (:data:`REMEDIES`), that holds across the box;
    else ``None``."""
    tracking = opts.tracking or TrackingOptions()
    for plan in sorted(fragile, key=lambda p: -_margin_of(p))[:REMEDIED_PLANS]:
        xis = np.array([s.extent * s.field for s in plan.segments])
        indices = tuple(s.family_index for s in plan.segments)
        for weight, slower in REMEDIES:
            durations = tuple(s.duration_s * slower for s in plan.segments)
            options = dataclasses.replace(
                opts, tracking=_heavier(tracking, weight) if weight != 1.0 else tracking
            )
            motions = Motions(xis, indices, durations)
            again = assemble_plan(
                plant,
                plan.start_pose,
                plan.goal_pose,
                motions,
                limits,
                options,
                analysis=analysis,
                timings_s=timings,
            )
            _count(timings, again)
            if not again.planned:
                continue
            if _robust(again):
                how = f" ({slower:g} times slower" if slower != 1.0 else " (as fast"
                how += (
                    ", gains with the position and attitude tolerances halved)"
                    if (weight != 1.0)
                    else ", the default gains)"
                )
                return _over_fragile(again, fragile, how)
            tried.append(again)
    return None


def _count(timings: dict[str, float], plan: Plan) -> None:
    """Add a candidate's simulation (open loop) and tracking (gains and closed-loop
    flights) to the plan's timings: every candidate counts, those passed over too."""
    for part in ("verification", "tracking"):
        timings[part] = timings.get(part, 0.0) + plan.timings_s.get(part, 0.0)
    plan.timings_s.update(timings)


def _choose(
    plant: Plant,
    start: Array,
    goal: Array,
    found: _Search,
    limits: Limits,
    opts: PlanOptions,
    analysis: DecouplingResult,
    timings: dict[str, float],
) -> Plan:
    """The first plan that flies, among the exact ones by least duration: a plan the
    closed loop does not fly (saturated controls, say) gives way to the next, and so
    does one that it flies only nominally (a model of the box or the offset or current
    case ends off: the schema's survey turn-around in reverse, 17.9 s, ends 20 m off
    with 10 % more drag).  A vehicle's model is never right to 10 %.  Where none of
    them holds across the box: the fragile ones of the largest margins slower or more
    tightly held (:func:`_for_the_box`); where none holds still, the plan of the
    largest margin."""
    rejected: Plan | None = None
    fragile: list[Plan] = []
    prefer_robust = (opts.tracking or TrackingOptions()).prefer_robust
    simulated = 0
    flown: list[Candidate] = []

    def fly(candidates: Iterator[Candidate], most: int) -> Plan | None:
        nonlocal rejected, simulated
        fresh = (c for c in candidates if not any(c.same_motions(f) for f in flown))
        for cand in itertools.islice(fresh, max(1, most)):
            simulated += 1
            flown.append(cand)
            motions = Motions(cand.xis, tuple(cand.indices))
            plan = assemble_plan(
                plant, start, goal, motions, limits, opts, analysis=analysis, timings_s=timings
            )
            _count(timings, plan)
            if plan.planned:
                if _robust(plan) or not prefer_robust:
                    return _over_fragile(plan, fragile)
                fragile.append(plan)
                continue
            rejected = rejected or plan
        return None

    chosen = fly(found.distinct(), opts.max_verifications)
    if chosen is not None:
        return chosen
    if fragile:
        tried = list(fragile)
        chosen = _for_the_box(plant, fragile, limits, opts, analysis, timings, tried)
        return chosen if chosen is not None else _none_robust(tried)
    assert rejected is not None
    if simulated > 1:
        rejected = dataclasses.replace(
            rejected,
            reason=rejected.reason + f" (and {simulated - 1} other exact plan(s) also failed)",
        )
    return rejected


def _configuration(g: ArrayLike, name: str) -> Array:
    """A 4x4 configuration, checked: finite, a rotation block, ``[0, 0, 0, 1]`` below."""
    m = np.asarray(g, dtype=float)
    if m.shape != (4, 4) or not np.all(np.isfinite(m)):
        raise ModelError(name, "must be a finite 4x4 configuration")
    R = m[:3, :3]
    if (
        not np.allclose(R.T @ R, np.eye(3), atol=1e-9)
        or np.linalg.det(R) <= 0
        or not np.allclose(m[3], [0.0, 0.0, 0.0, 1.0])
    ):
        raise ModelError(name, "must hold a rotation matrix and the row [0, 0, 0, 1]")
    return m


@dataclass
class _Search:
    """What the search found: the exact candidates by least duration (their fields
    re-checked as decoupling lazily, least duration first, since only the few that get
    flown need it), the closest one, how many sequences were tried and the budget."""

    plant: Plant
    families: list[DecouplingFamily]
    exact: list[tuple[float, Candidate]] = field(default_factory=list)
    closest: Candidate | None = None
    tried: int = 0
    segment_budget: int = 0
    checked: dict[int, bool] = field(default_factory=dict)

    def verified(self, cand: Candidate) -> bool:
        if id(cand) not in self.checked:
            self.checked[id(cand)] = _members_verified(self.plant, self.families, cand)
        return self.checked[id(cand)]

    def least(self) -> tuple[float, Candidate | None]:
        self.exact.sort(key=lambda item: item[0])
        return next(((d, c) for d, c in self.exact if self.verified(c)), (np.inf, None))

    def distinct(self) -> Iterator[Candidate]:
        """The verified exact candidates by least duration, repeats left out."""
        self.exact.sort(key=lambda item: item[0])
        for k, (_, c) in enumerate(self.exact):
            if (k == 0 or not c.same_motions(self.exact[k - 1][1])) and self.verified(c):
                yield c


def _search(
    plant: Plant,
    target: Array,
    limits: Limits,
    opts: PlanOptions,
    analysis: DecouplingResult,
) -> _Search:
    """The exact sequences of decoupling motions to the displacement ``target`` (body
    frame at the start): the single screw motion where it is a member of a family, then
    (if none, or ``exhaustive``) the batched search, shortest sequences first."""
    families = list(analysis.families)
    found = _Search(plant, families, segment_budget=opts.segment_budget)
    screw = se3_log(target)
    for idx, fam in enumerate(families):
        cand = Candidate(screw[None, :], (idx,), 0.0, True)
        if fam.contains(screw):
            duration = _total_durations(plant, [cand], limits, opts.profile)[0]
            found.exact.append((duration, cand))
    best_duration, best = found.least()
    missing = analysis.missing_directions
    off_algebra = bool(missing.size) and float(np.linalg.norm(missing.T @ screw)) > 1e-9
    budget, starts, max_sequences = opts.segment_budget, opts.starts, opts.max_sequences
    if off_algebra:
        # the goal is (almost surely) outside the reachable set: search only for the
        # closest configuration, with a smaller effort
        budget, starts, max_sequences = min(budget, 3), min(starts, 2), 12
    found.segment_budget = budget
    needed = 0 if off_algebra else analysis.lie_algebra_dimension
    if best is not None and not (opts.exhaustive and not analysis.fully_actuated):
        return found
    rng = np.random.default_rng(opts.seed)
    # the size of the goal's displacement (m, rad) sets that of the random starts
    scale = (
        max(float(np.linalg.norm(target[:3, 3])), 1.0),
        max(float(np.linalg.norm(screw[3:])), 0.5),
    )
    sequences = family_sequences(families, budget, max_sequences, needed)
    bound = duration_lower_bound(target, limits, opts.profile)
    target_inverse = se3_inverse(target)
    for _, group in itertools.groupby(sequences, key=len):
        # more rest-to-rest segments rarely make a faster plan: stop at the first
        # length with a solution, unless that solution is far slower than the
        # physics requires (a goal only reached by long detours at that length)
        if best is not None and not opts.exhaustive and best_duration <= SLOW_PLAN_FACTOR * bound:
            break
        level = list(group)
        found.tried += len(level)
        # every sequence of one length, from every start, in one batched search
        result = solve_sequences(families, level, target_inverse, rng, starts, scale, needed)
        for cand in result:
            if found.closest is None or cand.error < found.closest.error:
                found.closest = cand
        solved = [_drop_empty(c) for c in result if c.exact]
        durations = _total_durations(plant, solved, limits, opts.profile)
        found.exact.extend(zip(durations, solved, strict=True))
        best_duration, best = found.least()
    return found


def _unreachable(
    plant: Plant,
    start: Array,
    goal: Array,
    analysis: DecouplingResult,
    found: _Search,
    timings: dict[str, float],
) -> Plan:
    """The answer when no sequence reaches the goal: what cannot change and how close
    the search came."""
    screw = se3_log(se3_compose(se3_inverse(start), goal))
    missing = analysis.missing_directions
    off = missing.T @ screw if missing.size else np.zeros(0)
    names = direction_names(missing)
    if bool(missing.size) and float(np.linalg.norm(off)) > 1e-9:
        parts = ", ".join(
            f"{n} {abs(c):.3g}" for n, c in zip(names, off, strict=True) if abs(c) > 1e-9
        )
        reason = (
            "the goal differs from the start in directions that no concatenation of "
            f"decoupling motions can change ({parts}; body frame at the start, m and rad)"
        )
    else:
        reason = (
            f"no concatenation of up to {found.segment_budget} decoupling motions reaches "
            f"the goal (tried {found.tried} sequences); raise segment_budget or refine "
            "with the OCP"
        )
    closest_xis = found.closest.xis if found.closest is not None else np.zeros((0, 6))
    closest_pose = se3_compose(start, compose(closest_xis)) if len(closest_xis) else start
    actuators = plant.actuators
    samples = Trajectory(
        t_s=np.zeros(1),
        position=start[None, :3, 3].copy(),
        quaternion=rotation_to_quaternion(start[None, :3, :3]),
        velocity=np.zeros((1, 6)),
        controls=np.zeros((1, actuators.size)),
    )
    return Plan(
        status="unreachable",
        reason=reason,
        input_names=actuators.names,
        input_fields=actuators.fields,
        start_pose=start,
        goal_pose=goal,
        segments=(),
        controls=PiecewisePolynomial(np.zeros(1), (), actuators.size),
        samples=samples,
        verification=None,
        composition_error=se3_distance(start, goal),
        missing_directions=missing,
        unreachable_directions=names,
        closest_pose=closest_pose,
        total_duration_s=0.0,
        sample_dt_s=0.0,
        timings_s=timings,
    )


def plan_motion(
    plant: Plant,
    g_start: ArrayLike,
    g_goal: ArrayLike,
    limits: Limits,
    options: PlanOptions | None = None,
) -> Plan:
    """Plan rest-to-rest kinematic motions from ``g_start`` to ``g_goal`` (4x4, NED).

    Parameters
    ----------
    plant : Plant
        The vehicle, its actuators, the fluid (``"ideal"``: no drag, ``"viscous"``: drag
        ``-D v|v|``) and the constant current (m/s, NED).  The kinematic motions are
        exact in still water: the tracking gains are designed and the nominal closed
        loop is flown without the current, which is one of the disturbance cases of the
        closed-loop check and part of the open-loop replay.
    g_start, g_goal : (4, 4) arrays
        Configurations (rotation body to NED, position NED in m).
    limits : Limits
        Speed and angular-rate limits; control bounds are ``actuators.max_controls``.
    options : PlanOptions, optional
        The search, the sampling and the verification (:class:`PlanOptions`).

    Three steps: the search (:func:`_search`), the choice of the first plan that flies
    across the uncertainty box (:func:`_choose`), and the unreachable answer.
    """
    opts = options or PlanOptions()
    start = _configuration(g_start, "start")
    goal = _configuration(g_goal, "goal")
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    analysis = analyse_decoupling(plant)
    timings["analysis"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    target = se3_compose(se3_inverse(start), goal)
    if float(np.linalg.norm(se3_log(target))) <= 1e-12:
        timings["search"] = time.perf_counter() - t1
        return assemble_plan(
            plant,
            start,
            goal,
            Motions(np.zeros((0, 6))),
            limits,
            opts,
            analysis=analysis,
            timings_s=timings,
        )
    found = _search(plant, target, limits, opts, analysis)
    timings["search"] = time.perf_counter() - t1
    if found.least()[1] is not None:
        return _choose(plant, start, goal, found, limits, opts, analysis, timings)
    return _unreachable(plant, start, goal, analysis, found, timings)
