"""The kinematic planner, checked against independent truths: Kirchhoff's equations
(tests/oracles.py) integrated here with rotation matrices, the group composition, and
the control bounds sampled densely."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.actuators import ActuatorSet, coordinate_inputs, torpedo_inputs
from models.decoupling import analyse_decoupling
from models.plant import Plant
from models.se3 import (
    euler_zyx_to_rotation,
    hat,
    quaternion_to_rotation,
    se3_distance,
    se3_exp,
    se3_from_parts,
    so3_log,
)
from models.vehicle import ModelError, Vehicle, remus100_paper, remus100_righting
from planning.planner import Limits, Plan, PlanOptions, plan_motion
from tests.oracles import fly_closed_loop, kirchhoff_velocity_rate
from tracking import TrackingOptions

LIMITS = Limits(max_speed_mps=1.5, max_angular_rate_radps=0.5)
START = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, 0.3), [5.0, -2.0, 10.0])


def pose(x: float, y: float, z: float, roll: float, pitch: float, yaw: float) -> np.ndarray:
    return se3_from_parts(euler_zyx_to_rotation(roll, pitch, yaw), [x, y, z])


@pytest.fixture(scope="module")
def remus() -> Vehicle:
    return remus100_paper()


def oracle_final_pose(vehicle: Vehicle, actuators: ActuatorSet, fluid: str, plan: Plan):  # type: ignore[no-untyped-def]
    """Integrate Kirchhoff's equations with drag under the plan's controls, pose as
    (R, b) with R' = R hat(Omega), b' = R nu; independent of models.dynamics."""
    G = vehicle.metric
    D = vehicle.drag if fluid == "viscous" else np.zeros(6)
    Y = actuators.fields

    def rhs(t: float, x: np.ndarray) -> np.ndarray:
        R = x[3:12].reshape(3, 3)
        xi = x[12:]
        wrench = -D * xi * np.abs(xi) + G @ Y @ plan.controls.scalar(t)
        return np.concatenate(
            [R @ xi[:3], (R @ hat(xi[3:])).ravel(), kirchhoff_velocity_rate(G, xi, wrench)]
        )

    x = np.concatenate([plan.start_pose[:3, 3], plan.start_pose[:3, :3].ravel(), np.zeros(6)])
    for s in plan.segments:  # restart at each segment: the controls kink there
        sol = solve_ivp(
            rhs,
            (s.t_start_s, s.t_start_s + s.duration_s),
            x,
            method="DOP853",
            rtol=1e-11,
            atol=1e-11,
        )
        x = sol.y[:, -1]
    return se3_from_parts(x[3:12].reshape(3, 3), x[:3]), x[12:]


def oracle_segment_errors(vehicle: Vehicle, actuators: ActuatorSet, fluid: str, plan: Plan):  # type: ignore[no-untyped-def]
    """Each segment on its own: from its planned start at rest, integrate Kirchhoff under
    its controls and compare with its planned end (m, rad).  Free of the amplification
    of errors from one segment to the next along an open-loop unstable plan."""
    G = vehicle.metric
    D = vehicle.drag if fluid == "viscous" else np.zeros(6)
    Y = actuators.fields
    errors = []
    g = plan.start_pose.copy()
    for s in plan.segments:

        def rhs(t: float, x: np.ndarray, s=s) -> np.ndarray:  # type: ignore[no-untyped-def]
            R = x[3:12].reshape(3, 3)
            xi = x[12:]
            wrench = -D * xi * np.abs(xi) + G @ Y @ plan.controls.scalar(t)
            return np.concatenate(
                [R @ xi[:3], (R @ hat(xi[3:])).ravel(), kirchhoff_velocity_rate(G, xi, wrench)]
            )

        x0 = np.concatenate([g[:3, 3], g[:3, :3].ravel(), np.zeros(6)])
        t0, t1 = s.t_start_s, s.t_start_s + s.duration_s
        sol = solve_ivp(
            rhs, (t0, t1 - 1e-9 * s.duration_s), x0, method="DOP853", rtol=1e-11, atol=1e-11
        )
        x = sol.y[:, -1]
        g = g @ se3_exp(s.extent * s.field)
        errors.append(se3_distance(se3_from_parts(x[3:12].reshape(3, 3), x[:3]), g))
    return errors


def decoupling_residual_oracle(vehicle: Vehicle, actuators: ActuatorSet, fluid: str, V) -> float:  # type: ignore[no-untyped-def]
    """Along gamma' = V (constant) Kirchhoff needs Y sigma = -xi'_free(V): the part of it
    outside span Y, relative to its size."""
    D = vehicle.drag if fluid == "viscous" else np.zeros(6)
    need = -kirchhoff_velocity_rate(vehicle.metric, V, -D * V * np.abs(V))
    c, *_ = np.linalg.lstsq(actuators.fields, need, rcond=None)
    scale = max(float(np.linalg.norm(need)), float(np.linalg.norm(V)) ** 2)
    return float(np.linalg.norm(actuators.fields @ c - need)) / scale


def check_plan(  # type: ignore[no-untyped-def]
    vehicle: Vehicle, actuators: ActuatorSet, fluid: str, plan: Plan, goal, limits: Limits = LIMITS
) -> None:
    assert plan.status == "planned", plan.reason
    # the composition reaches the goal
    g = plan.start_pose.copy()
    for s in plan.segments:
        g = g @ se3_exp(s.extent * s.field)
        assert s.extent > 0 and s.duration_s > 0
        assert decoupling_residual_oracle(vehicle, actuators, fluid, s.field) < 1e-9
    dp, da = se3_distance(g, goal)
    assert dp < 1e-6 and da < 1e-6
    # segments are back to back
    t = 0.0
    for s in plan.segments:
        assert s.t_start_s == pytest.approx(t, abs=1e-12)
        t += s.duration_s
    assert plan.total_duration_s == pytest.approx(t)
    # the full dynamics in closed loop, integrated independently (Kirchhoff, DOP853, the
    # numpy law), reach the goal within the tracking tolerance, where CVODES says
    assert plan.tracking is not None and plan.tracking_verification is not None
    nominal = plan.tracking_verification.nominal
    tol = plan.tracking_verification.tolerance
    D = vehicle.drag if fluid == "viscous" else np.zeros(6)
    final, xi = fly_closed_loop(vehicle.metric, D, actuators.fields, plan.tracking, plan.start_pose)
    dp, da = se3_distance(final, goal)
    assert dp < tol.position_m and da < tol.attitude_rad
    # the two integrations agree (CVODES runs at rtol 1e-8): measured 0 to 3.6e-6 m over
    # this file's plans (2026-12-22), bound 10x that
    assert abs(dp - nominal.final_position_error_m) < 4e-5
    assert np.linalg.norm(xi) < 1e-2
    # speed and rate limits hold at every sample
    v = plan.samples.velocity
    assert np.linalg.norm(v[:, :3], axis=1).max() <= limits.max_speed_mps * (1 + 1e-9)
    assert np.linalg.norm(v[:, 3:], axis=1).max() <= limits.max_angular_rate_radps * (1 + 1e-9)


def reachable_goal(vehicle: Vehicle, actuators: ActuatorSet, fluid: str, rng, k: int = 3):  # type: ignore[no-untyped-def]
    analysis = analyse_decoupling(Plant(vehicle, actuators, fluid))  # type: ignore[arg-type]
    g = START.copy()
    for _ in range(k):
        family = analysis.families[rng.integers(len(analysis.families))]
        V = family.members[rng.integers(len(family.members))]
        g = g @ se3_exp(V * rng.uniform(0.5, 2.0))
    return g


@pytest.mark.parametrize("fluid", ["ideal", "viscous"])
def test_fully_actuated_is_one_screw_motion(remus: Vehicle, fluid: str) -> None:
    actuators = coordinate_inputs(remus, range(1, 7))
    rng = np.random.default_rng(7)
    for _ in range(3):
        goal = START @ se3_exp(np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-1, 1, 3)]))
        plan = plan_motion(Plant(remus, actuators, fluid), START, goal, LIMITS)  # type: ignore[arg-type]
        assert len(plan.segments) == 1
        check_plan(remus, actuators, fluid, plan, goal)


def _controllable_subsets(vehicle: Vehicle, fluid: str) -> list[tuple[int, ...]]:
    out = []
    for m in range(3, 6):
        for sub in itertools.combinations(range(1, 7), m):
            if analyse_decoupling(
                Plant(vehicle, coordinate_inputs(vehicle, sub), fluid)
            ).kinematically_controllable:  # type: ignore[arg-type]
                out.append(sub)
    return out


FAST_SUBSETS = [(1, 5, 6), (3, 4, 6), (2, 3, 5, 6), (1, 2, 3, 4, 5)]


@pytest.mark.parametrize("subset", FAST_SUBSETS)
@pytest.mark.parametrize("fluid", ["ideal", "viscous"])
def test_proposition_7_subsets_between_reachable_goals(
    remus: Vehicle, subset: tuple[int, ...], fluid: str
) -> None:
    actuators = coordinate_inputs(remus, subset)
    assert analyse_decoupling(Plant(remus, actuators, fluid)).kinematically_controllable  # type: ignore[arg-type]
    rng = np.random.default_rng(sum(subset))
    goal = reachable_goal(remus, actuators, fluid, rng)
    plan = plan_motion(Plant(remus, actuators, fluid), START, goal, LIMITS)  # type: ignore[arg-type]
    check_plan(remus, actuators, fluid, plan, goal)


@pytest.mark.slow
@pytest.mark.parametrize("fluid", ["ideal", "viscous"])
def test_every_controllable_coordinate_subset(remus: Vehicle, fluid: str) -> None:
    subsets = _controllable_subsets(remus, fluid)
    assert len(subsets) >= 20  # REMUS has m2 = m3 and j2 = j3: more than Prop. 7's generic list
    rng = np.random.default_rng(11)
    for subset in subsets:
        actuators = coordinate_inputs(remus, subset)
        for _ in range(2):
            goal = reachable_goal(remus, actuators, fluid, rng)
            plan = plan_motion(Plant(remus, actuators, fluid), START, goal, LIMITS)  # type: ignore[arg-type]
            check_plan(remus, actuators, fluid, plan, goal)


def test_generic_goal_with_surge_pitch_yaw(remus: Vehicle) -> None:
    # A goal that is not a short product needs brackets (four motions).  The plan is
    # exact, but a surge after a pitch/yaw rotation is open-loop unstable (the Munk
    # moment; quadratic drag has no linear damping): over a distance d a yaw error grows
    # like exp(1.84 d / m) for REMUS, so the open-loop replay of the whole plan amplifies
    # integration errors of 1e-11 to metres.  Each segment on its own is exact (checked
    # against Kirchhoff), and the closed loop flies the whole plan.
    actuators = coordinate_inputs(remus, (1, 5, 6))
    goal = pose(8.0, 3.0, 12.0, 0.2, 0.1, 1.0)
    plan = plan_motion(Plant(remus, actuators, "viscous"), START, goal, LIMITS)
    assert len(plan.segments) >= 4
    g = plan.start_pose.copy()
    for s in plan.segments:
        g = g @ se3_exp(s.extent * s.field)
        assert decoupling_residual_oracle(remus, actuators, "viscous", s.field) < 1e-9
    dp, da = se3_distance(g, goal)
    assert dp < 1e-6 and da < 1e-6
    for dp, da in oracle_segment_errors(remus, actuators, "viscous", plan):
        assert dp < 1e-6 and da < 1e-6
    check_plan(remus, actuators, "viscous", plan, goal)
    assert plan.tracking is not None and plan.tracking.open_loop_growth_per_s > 0.5


@pytest.mark.parametrize(
    ("inputs", "seed"), [("torpedo-surge-pitch-yaw", 1), ((1, 5, 6), 2), ((1, 4, 5, 6), 3)]
)
def test_plans_are_not_far_longer_than_the_physics_requires(
    remus: Vehicle, inputs: object, seed: int
) -> None:
    """Search quality.  No rest-to-rest plan can beat ``1.5 |b| / v_max`` or
    ``1.5 theta / omega_max`` (the cubic's average rate is 2/3 of its peak, and the path
    is at least as long as the straight line or the rotation angle): check that bound
    holds, and that the plan found is within 5 times it.  The earlier search (one
    problem at a time, random starts as large as the goal's distance in rotation too)
    returned 8 of these 9 plans at 6 to 8 times the bound."""
    actuators = (
        torpedo_inputs(remus, inputs)  # type: ignore[arg-type]
        if isinstance(inputs, str)
        else coordinate_inputs(remus, inputs)  # type: ignore[arg-type]
    )
    rng = np.random.default_rng(seed)
    start = pose(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
    for _ in range(3):
        goal = pose(*rng.uniform(-15, 15, 2), 10.0 + rng.uniform(-5, 5), *rng.uniform(-0.4, 0.4, 3))
        plan = plan_motion(
            Plant(remus, actuators, "viscous"), start, goal, LIMITS, PlanOptions(verify=False)
        )
        assert plan.planned, plan.reason
        angle = float(np.linalg.norm(so3_log(goal[:3, :3])))
        bound = max(
            1.5 * float(np.linalg.norm(goal[:3, 3] - start[:3, 3])) / LIMITS.max_speed_mps,
            1.5 * angle / LIMITS.max_angular_rate_radps,
        )
        assert plan.total_duration_s >= bound * (1 - 1e-9)
        assert plan.total_duration_s <= 5.0 * bound, [s.description for s in plan.segments]


def test_torpedo_surge_rudder_plans_planar_goal_with_reverse_turns(remus: Vehicle) -> None:
    actuators = torpedo_inputs(remus, "torpedo-surge-rudder")
    start = pose(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
    goal = pose(20.0, 10.0, 10.0, 0.0, 0.0, np.pi)
    plan = plan_motion(Plant(remus, actuators, "viscous"), start, goal, Limits(2.0, 0.5))
    check_plan(remus, actuators, "viscous", plan, goal, Limits(2.0, 0.5))
    turns = [s for s in plan.segments if abs(s.field[5]) > 1e-9]
    assert turns and all(s.field[0] < 0 and s.unusual for s in turns)  # exact turns reverse


def test_duration_lower_bound_is_met_by_a_straight_speed_limited_motion(remus: Vehicle) -> None:
    """A fully actuated pure translation limited by speed alone (controls unbounded)
    takes exactly ``1.5 d / v_max`` with the cubic (peak rate 3/2): the bound is
    tight there, and a pure rotation limited by the turn rate meets it likewise."""
    from planning.planner import duration_lower_bound

    actuators = coordinate_inputs(remus, range(1, 7))
    limits = Limits(1.5, 0.5)
    # 10 m at 1.5 m/s: 1.5 * 10 / 1.5 = 10 s; 1.2 rad at 0.5 rad/s: 1.5 * 1.2 / 0.5 = 3.6 s
    for goal, expected in (
        (pose(6.0, -8.0, 0.0, 0.0, 0.0, 0.0), 10.0),
        (pose(0, 0, 0, 0, 0, 1.2), 3.6),
    ):
        plan = plan_motion(
            Plant(remus, actuators, "viscous"), np.eye(4), goal, limits, PlanOptions(verify=False)
        )
        assert len(plan.segments) == 1
        assert duration_lower_bound(goal, limits, "cubic") == pytest.approx(expected, rel=1e-12)
        assert plan.total_duration_s == pytest.approx(expected, rel=1e-9)


def test_exhaustive_search_is_never_slower_to_fly(remus: Vehicle) -> None:
    """``exhaustive`` goes on to longer sequences after the first length with a
    solution; the first length is searched with the same random draws, so its plan can
    only be as fast or faster to fly, and it is exact and verified too."""
    actuators = torpedo_inputs(remus, "torpedo-surge-rudder")
    start = pose(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
    goal = pose(12.0, -6.0, 10.0, 0.0, 0.0, 2.0)
    limits = Limits(2.0, 0.5)
    # the search's claim, so the fastest flown plan (no plan of this goal holds across
    # the uncertainty box, and the plan of the largest margin among the ones tried is
    # another plan in each: 21.4 s, margin 0.94, and 30.0 s, margin 0.47, measured)
    fastest = TrackingOptions(prefer_robust=False)
    first = plan_motion(
        Plant(remus, actuators, "viscous"),
        start,
        goal,
        limits,
        PlanOptions(segment_budget=4, tracking=fastest),
    )
    every = plan_motion(
        Plant(remus, actuators, "viscous"),
        start,
        goal,
        limits,
        PlanOptions(segment_budget=4, exhaustive=True, tracking=fastest),
    )
    assert first.planned and every.planned, (first.reason, every.reason)
    assert every.total_duration_s <= first.total_duration_s * (1 + 1e-12)
    assert every.composition_error[0] < 1e-6 and every.composition_error[1] < 1e-6


def test_torpedo_surge_rudder_straight_goal_is_one_surge(remus: Vehicle) -> None:
    actuators = torpedo_inputs(remus, "torpedo-surge-rudder")
    start = pose(0.0, 0.0, 10.0, 0.0, 0.0, 0.5)
    goal = start @ se3_exp([30.0, 0, 0, 0, 0, 0])
    plan = plan_motion(Plant(remus, actuators, "viscous"), start, goal, LIMITS)
    assert len(plan.segments) == 1
    np.testing.assert_allclose(plan.segments[0].field, [1, 0, 0, 0, 0, 0], atol=1e-12)
    check_plan(remus, actuators, "viscous", plan, goal)
    # least duration under the speed limit: cubic peak 1.5 L / T = v_max
    assert plan.total_duration_s == pytest.approx(1.5 * 30.0 / LIMITS.max_speed_mps, rel=1e-9)


def test_a_turn_on_the_spot_rides_the_angular_rate_limit(remus: Vehicle) -> None:
    # surge, pitch and yaw: a pure yaw of 1 rad is one segment whose least duration is
    # set by the rate limit (cubic peak 1.5 angle / T = Omega_max), and the samples'
    # peak rate is that limit (a bound applied tighter or looser moves both)
    actuators = torpedo_inputs(remus, "torpedo-surge-pitch-yaw")
    goal = START @ se3_exp([0, 0, 0, 0, 0, 1.0])
    plan = plan_motion(Plant(remus, actuators, "viscous"), START, goal, LIMITS)
    assert plan.status == "planned", plan.reason
    assert len(plan.segments) == 1 and plan.segments[0].binding_limit == "max_angular_rate"
    least = 1.5 * 1.0 / LIMITS.max_angular_rate_radps
    assert plan.total_duration_s == pytest.approx(least, rel=1e-9)
    rates = np.linalg.norm(plan.samples.velocity[:, 3:], axis=1)
    # a sample falls on the peak at mid-segment (measured 0.5 - 5e-13 over 201 samples)
    assert rates.max() == pytest.approx(LIMITS.max_angular_rate_radps, rel=1e-11)
    assert np.linalg.norm(plan.samples.velocity[:, :3], axis=1).max() < 1e-9


def test_unreachable_depth_and_pitch_with_surge_and_rudder(remus: Vehicle) -> None:
    actuators = torpedo_inputs(remus, "torpedo-surge-rudder")
    start = pose(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
    goal = pose(20.0, 0.0, 15.0, 0.0, 0.2, 0.0)
    plan = plan_motion(Plant(remus, actuators, "viscous"), start, goal, LIMITS)
    assert plan.status == "unreachable"
    assert not plan.segments
    names = " ".join(plan.unreachable_directions)
    assert "heave (depth)" in names and "pitch" in names
    assert plan.closest_pose is not None
    # the closest reachable configuration keeps the start's depth and attitude plane
    assert plan.closest_pose[2, 3] == pytest.approx(10.0, abs=1e-6)
    assert abs(plan.closest_pose[0, 3] - 20.0) < 3.0


def test_controls_respect_their_bounds_and_one_binds(remus: Vehicle) -> None:
    bounds = np.array([4.0, 0.5, 0.3])
    actuators = coordinate_inputs(remus, (1, 5, 6), max_controls=bounds)
    goal = pose(8.0, 3.0, 12.0, 0.2, 0.1, 1.0)
    fast = Limits(10.0, 10.0)  # only the control bounds limit the durations
    plan = plan_motion(
        Plant(remus, actuators, "ideal"), START, goal, fast, PlanOptions(profile="quintic")
    )
    assert plan.status == "planned", plan.reason
    t = np.linspace(0.0, plan.total_duration_s, 40001)
    sigma = plan.controls(t)
    ratio = np.abs(sigma).max(axis=0) / bounds
    assert ratio.max() <= 1.0 + 1e-9
    for s in plan.segments:  # every segment is stretched until a control touches its bound
        assert s.binding_limit.startswith("max_controls")
        tt = np.linspace(s.t_start_s, s.t_start_s + s.duration_s, 4001)[1:-1]
        peak = (np.abs(plan.controls(tt)) / bounds).max()
        assert peak == pytest.approx(1.0, rel=1e-5)


def test_start_equal_to_goal_is_an_empty_plan(remus: Vehicle) -> None:
    actuators = torpedo_inputs(remus, "torpedo-surge-rudder")
    plan = plan_motion(Plant(remus, actuators, "viscous"), START, START.copy(), LIMITS)
    assert plan.status == "planned" and not plan.segments
    assert plan.total_duration_s == 0.0


def test_search_is_deterministic_for_a_seed(remus: Vehicle) -> None:
    actuators = coordinate_inputs(remus, (1, 5, 6))
    goal = reachable_goal(remus, actuators, "ideal", np.random.default_rng(2), k=2)
    a = plan_motion(
        Plant(remus, actuators, "ideal"), START, goal, LIMITS, PlanOptions(seed=5, verify=False)
    )
    b = plan_motion(
        Plant(remus, actuators, "ideal"), START, goal, LIMITS, PlanOptions(seed=5, verify=False)
    )
    assert [s.extent for s in a.segments] == [s.extent for s in b.segments]


def test_bad_limits_and_profile_are_errors() -> None:
    with pytest.raises(ModelError, match="limits.max_speed_mps"):
        Limits(0.0, 1.0)
    with pytest.raises(ModelError, match="limits.max_angular_rate_radps"):
        Limits(1.0, float("nan"))
    vehicle = remus100_paper()
    with pytest.raises(ModelError, match="profile"):
        plan_motion(
            Plant(vehicle, coordinate_inputs(vehicle, range(1, 7)), "ideal"),
            START,
            START,
            LIMITS,
            PlanOptions(profile="septic"),  # type: ignore[arg-type]
        )


def test_samples_follow_the_plan(remus: Vehicle) -> None:
    actuators = coordinate_inputs(remus, (3, 4, 6))
    families = analyse_decoupling(Plant(remus, actuators, "viscous")).families
    goal = START @ se3_exp(1.5 * families[0].members[0]) @ se3_exp(1.0 * families[1].members[0])
    # pitch has no input: an error the interpolated reference leaves in it at the end
    # cannot be undone at rest, so the samples must be fine (0.25 s ended 0.2 deg off)
    plan = plan_motion(
        Plant(remus, actuators, "viscous"), START, goal, LIMITS, PlanOptions(sample_dt_s=0.05)
    )
    assert plan.status == "planned", plan.reason
    assert len(plan.segments) >= 2
    samples = plan.samples
    assert samples.t_s[0] == 0.0 and samples.t_s[-1] == pytest.approx(plan.total_duration_s)
    assert np.all(np.diff(samples.t_s) > 0)
    np.testing.assert_allclose(samples.position[-1], goal[:3, 3], atol=1e-6)
    R_end = quaternion_to_rotation(samples.quaternion[-1])
    np.testing.assert_allclose(R_end, goal[:3, :3], atol=1e-6)
    # at rest at every segment boundary
    for s in plan.segments:
        k = int(np.argmin(np.abs(samples.t_s - s.t_start_s)))
        assert np.abs(samples.velocity[k]).max() < 1e-12
    # the closed loop follows the samples closely
    assert plan.tracking_verification is not None
    assert plan.tracking_verification.nominal.max_deviation_m < 0.03


def test_restoring_forces_vanish_on_planar_motions_of_a_righting_vehicle() -> None:
    # C_G below C_B: the righting moment r_G x W k is zero while roll and pitch stay zero,
    # so the planar plan stays exact on the full dynamics
    vehicle = remus100_righting()
    assert vehicle.has_restoring_forces
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder")
    start = pose(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
    goal = pose(20.0, 10.0, 10.0, 0.0, 0.0, np.pi)
    plan = plan_motion(Plant(vehicle, actuators, "viscous"), start, goal, Limits(2.0, 0.5))
    check_plan(vehicle, actuators, "viscous", plan, goal, Limits(2.0, 0.5))


def test_a_current_drifts_the_open_loop_by_c_times_t_and_the_feedback_holds_it(
    remus: Vehicle,
) -> None:
    # a constant current is a Galilean change of frame: open loop the vehicle ends c T
    # away; the kinematic motions are exact in still water, so the plan stands and the
    # closed loop in the current is a disturbance case the feedback mostly rejects
    actuators = torpedo_inputs(remus, "torpedo-surge-rudder")
    goal = START @ se3_exp([30.0, 0, 0, 0, 0, 0])
    current = np.array([0.1, 0.05, 0.0])
    plan = plan_motion(Plant(remus, actuators, "viscous", current), START, goal, LIMITS)
    assert plan.status == "planned", plan.reason
    assert plan.verification is not None and plan.tracking_verification is not None
    drift = float(np.linalg.norm(current)) * plan.total_duration_s
    # (the open-loop replay at rtol 1e-9; a pure surge is invariant, so the miss is the drift)
    assert plan.verification.final_position_error_m == pytest.approx(drift, rel=1e-6)
    case = plan.tracking_verification.case("current")
    assert case is not None and case.success
    # proportional feedback leaves an offset against a steady current, far below the drift
    # (measured 0.41 m against 3.35 m)
    assert case.final_position_error_m < 0.25 * drift


def test_quintic_controls_are_continuous_and_cubic_ones_jump(remus: Vehicle) -> None:
    # at a segment's ends s' = 0, and for the quintic s'' = 0 too: the controls
    # sigma = s'' alpha + s'^2 beta vanish there, so they are continuous across segments;
    # the cubic starts and ends each segment with a step of m1 * 6 L / T^2 in surge
    actuators = torpedo_inputs(remus, "torpedo-surge-rudder")
    start = pose(0.0, 0.0, 10.0, 0.0, 0.0, 0.0)
    goal = pose(20.0, 10.0, 10.0, 0.0, 0.0, np.pi)
    for profile, continuous in (("quintic", True), ("cubic", False)):
        plan = plan_motion(
            Plant(remus, actuators, "viscous"),
            start,
            goal,
            Limits(2.0, 0.5),
            PlanOptions(profile=profile, verify=False),
        )
        assert plan.segments
        for s in plan.segments:
            # the segment's own polynomials at its two ends (local times 0 and T)
            sigma = np.array(
                [np.polynomial.polynomial.polyval(t, s.coefficients.T) for t in (0.0, s.duration_s)]
            )
            inside = np.linspace(0.0, s.duration_s, 2001)
            scale = np.abs(np.polynomial.polynomial.polyval(inside, s.coefficients.T)).max()
            if continuous:
                assert np.abs(sigma).max() < 1e-9 * scale
            else:
                assert np.abs(sigma).max() > 1e-2 * scale


def test_motions_are_described_for_people() -> None:
    from planning.planner import describe_motion, direction_names

    assert describe_motion([1.0, 0, 0, 0, 0, 0]) == ("surge forward", False)
    text, unusual = describe_motion([-0.98, 0.02, 0, 0, 0, -0.19])
    assert text == "surge in reverse + sway + yaw" and unusual
    assert describe_motion([0.0, -0.1, 0, 0, 0, 1.0])[1]  # turning without surge
    assert direction_names(np.eye(6)[:, [2, 4]]) == ("heave (depth)", "pitch")


def test_bad_configurations_name_start_or_goal(remus: Vehicle) -> None:
    actuators = coordinate_inputs(remus, range(1, 7))
    bad = START.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ModelError) as info:
        plan_motion(Plant(remus, actuators, "ideal"), bad, START, LIMITS)
    assert info.value.field == "start"
    sheared = START.copy()
    sheared[0, 1] += 0.1
    with pytest.raises(ModelError) as info:
        plan_motion(Plant(remus, actuators, "ideal"), START, sheared, LIMITS)
    assert info.value.field == "goal"
