"""Reference problems of the OCP refinement (issue 4, item 7), each against an
independent truth: the simulator (re-simulation of the refined controls), Pontryagin's
conditions solved as a boundary-value problem, closed-form optima, a linear stability
analysis, and a kinematic plan built here by hand (Bullo & Lewis Thm 13.5).

Tolerances are stated where they are used.  Solve sizes are small (N = 40).

A finding pinned here (first principles over the wish list): in this model a torpedo
running straight is open-loop unstable in yaw (and pitch).  The Munk moment of a
slender body, ``-(m2 - m1) u v``, is not opposed by any linear damping at ``v = r =
0`` (the drag is quadratic), so small lateral errors grow like ``exp(lambda t)`` with
``lambda = U sqrt(m1 (m2 - m1) / (m2 j3))`` = 1.84 U per second for REMUS.  An
open-loop re-simulation of any refined motion therefore amplifies the collocation
error by about ``exp(1.84 x distance run straight)``; motions with long straight runs
(a turn-around between lanes 30 m apart) converge but cannot be confirmed to 0.1 m in
open loop, while those below (lanes 10 m apart, short depth change, short crabbing
run) are.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_bvp

from models.actuators import coordinate_inputs, torpedo_inputs
from models.dynamics import DynamicsModel, rest_state, simulate
from models.plant import Plant
from models.se3 import (
    euler_zyx_to_rotation,
    quaternion_to_rotation,
    rotation_to_euler_zyx,
    rotation_to_quaternion,
)
from models.vehicle import diagonal_vehicle, remus100_paper, remus100_righting
from ocp.driver import refine, refine_from_both
from ocp.options import RefineOptions
from ocp.problem import Horizon, RefinementProblem

LEVEL = rotation_to_quaternion(np.eye(3))
REVERSED = rotation_to_quaternion(euler_zyx_to_rotation(0.0, 0.0, np.pi))
M1, D1 = 31.43, 3.9  # REMUS surge added mass (kg) and drag (kg/m), paper eq. 42

RESIM_POSITION_M = 0.1  # the bound on the re-simulated final position
RESIM_ATTITUDE_RAD = 0.05


def _bounded(result, bounds) -> bool:  # controls within their bounds (to solver tolerance)
    return bool(np.all(np.abs(result.controls_on_intervals) <= np.asarray(bounds) + 1e-6))


# --- 1. the survey turn-around ------------------------------------------------------


def turnaround_problem(lane_spacing_m: float, duration_s: float) -> RefinementProblem:
    """End of one transect (heading north, at rest) to the start of the next
    ``lane_spacing_m`` east (heading south, at rest), REMUS with surge and rudder
    thrust (paper T1, T5) bounded by 20 N and 10 N."""
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    return RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0.0, 0.0, 10.0], LEVEL),
        rest_state([0.0, lane_spacing_m, 10.0], REVERSED),
        Horizon.fixed(duration_s),
    )


def test_turnaround_converges_and_resimulates_to_the_goal():
    problem = turnaround_problem(10.0, 40.0)
    result = refine(problem, RefineOptions(intervals=40))
    assert result.status == "solved", result.solver_status
    assert result.max_violation < 1e-6
    assert _bounded(result, [20.0, 10.0])
    assert result.final_position_error_m < 4e-3  # measured 4e-4 m
    assert result.final_attitude_error_rad < RESIM_ATTITUDE_RAD
    assert result.max_quaternion_norm_error < 1e-5
    # it really turns: the heading at the end is reversed, on the way it goes east
    assert np.max(result.dense.position[:, 1]) == pytest.approx(10.0, abs=0.5)
    assert np.max(result.dense.position[:, 0]) > 1.0  # loops ahead before coming back


def test_turnaround_refined_from_the_kinematic_plan_costs_less_than_the_plan():
    """The planner's turn-around (three kinematic motions of T1 and T5, rest to rest,
    speed 1 m/s, turn rate 0.3 rad/s) is a feasible point of the same problem (its
    controls are within the bounds and its simulation reaches the goal), so over its
    duration the refinement, warm-started from it, must cost less.  Measured: plan
    12.2, refined from the plan 3.6 (a local optimum), from the straight line 1.5."""
    from models.se3 import se3_from_parts
    from planning import planner

    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    reversed_rotation = euler_zyx_to_rotation(0.0, 0.0, np.pi)
    plan = planner.plan_motion(
        Plant(vehicle, actuators, "viscous"),
        se3_from_parts(np.eye(3), [0.0, 0.0, 10.0]),
        se3_from_parts(reversed_rotation, [0.0, 10.0, 10.0]),
        planner.Limits(1.0, 0.3),
    )
    assert plan.planned
    samples = plan.samples
    bounds = np.array([20.0, 10.0])
    assert np.all(np.abs(samples.controls) <= bounds + 1e-9)
    plan_energy = np.trapezoid(np.sum((samples.controls / bounds) ** 2, axis=1), samples.t_s)
    problem = turnaround_problem(10.0, plan.total_duration_s)
    warm = refine(problem, RefineOptions(intervals=50), warm_start=samples)
    assert warm.warm_started and warm.status == "solved"
    assert warm.objective < 0.5 * plan_energy
    cold = refine(problem, RefineOptions(intervals=50))
    assert cold.status == "solved"
    assert cold.objective < warm.objective  # local optima: the result says which start
    assert cold.final_position_error_m < 4e-3  # measured 4.0e-4 m
    # the "best" initial guess solves from both and keeps the straight line's optimum
    best = refine_from_both(problem, RefineOptions(intervals=50), samples)
    assert best.status == "solved" and not best.warm_started
    assert best.objective == pytest.approx(cold.objective, rel=1e-6)
    # both solves ran (no wall-clock comparison: the machine is shared): the note gives
    # the kept straight-line optimum against the plan-started one, as solved above
    assert any(
        "kept the one from the straight line" in n
        and f"objective {cold.objective:.6g} (solved) against {warm.objective:.6g} (solved)" in n
        for n in best.notes
    ), best.notes


@pytest.mark.slow
def test_wide_turnaround_converges_but_open_loop_is_unstable():
    """Lanes 30 m apart: the refinement converges, but the straight run in the middle
    amplifies the collocation error beyond any useful bound (see the module doc)."""
    result = refine(turnaround_problem(30.0, 60.0), RefineOptions(intervals=50))
    assert result.status == "solved"
    assert result.final_position_error_m > 1.0
    assert any("open-loop unstable" in note for note in result.notes)


def test_straight_running_is_unstable_at_the_munk_rate():
    """The instability behind the limits of open-loop re-simulation: pure surge at U
    with a 1e-10 rad/s yaw-rate perturbation grows at ``lambda = U sqrt(m1 (m2 - m1)
    / (m2 j3))`` (linearisation, quadratic drag has no linear part): 10 %."""
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, [1])
    model = DynamicsModel(vehicle, actuators)
    speed = 1.0
    x0 = rest_state([0.0, 0.0, 10.0], LEVEL)
    x0[7] = speed
    x0[12] = 1e-10
    thrust = D1 * speed**2  # holds the speed
    times = np.array([0.0, 4.0, 8.0])
    sim = simulate(model, x0, lambda t: [thrust], times)
    m1, m2, j3 = 31.43, 66.0, 4.88
    expected = speed * np.sqrt(m1 * (m2 - m1) / (m2 * j3))
    yaw_rate = np.abs(sim.states[:, 12])
    measured = np.log(yaw_rate[2] / yaw_rate[1]) / 4.0
    # measured: rel 3.1e-4 from the linearisation's rate; bound 10x that
    assert measured == pytest.approx(expected, rel=3e-3)


# --- 2. depth change against a righting moment ---------------------------------------


def depth_problem(vehicle) -> RefinementProblem:
    """15 m ahead and 5 m down in 30 s, level at both ends, with surge, pitch and yaw
    torques (paper I_1, I_5, I_6) bounded by 20 N and 10 N m."""
    actuators = coordinate_inputs(vehicle, [1, 5, 6], max_controls=[20.0, 10.0, 10.0])
    return RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0.0, 0.0, 10.0], LEVEL),
        rest_state([15.0, 0.0, 15.0], LEVEL),
        Horizon.fixed(30.0),
    )


def test_depth_change_with_righting_moment():
    """C_G 2 cm below C_B: ``W z_G sin(theta)`` opposes every pitch.  The refinement
    pitches down and back up, its controls re-simulate to the goal on the righting
    vehicle, and the same controls on the vehicle without the righting moment miss:
    the moment acted and the controls compensate it."""
    vehicle = remus100_righting()
    problem = depth_problem(vehicle)
    result = refine(problem, RefineOptions(intervals=40))
    assert result.status == "solved", result.solver_status
    assert _bounded(result, [20.0, 10.0, 10.0])
    assert result.final_position_error_m < 1.5e-2  # measured 1.5e-3 m
    assert result.final_attitude_error_rad < RESIM_ATTITUDE_RAD
    pitch = np.array(
        [rotation_to_euler_zyx(quaternion_to_rotation(q))[1] for q in result.grid.quaternion]
    )
    assert pitch.min() < -0.3  # dives nose down (theta < 0 points the nose down in NED)

    # the same controls without the righting moment (C_G = C_B) go astray
    neutral = DynamicsModel(remus100_paper(), problem.actuators)
    controls = result.controls_on_intervals
    h = result.horizon_s / result.intervals

    def control(t: float):
        return controls[min(int(t / h), result.intervals - 1)]

    sim = simulate(
        neutral,
        problem.start,
        control,
        result.grid.t_s,
        breakpoints=[k * h for k in range(1, result.intervals)],
    )
    miss = np.linalg.norm(sim.states[-1, 0:3] - problem.goal[0:3])
    assert miss > 10 * RESIM_POSITION_M


# --- 3. a goal kinematic motions cannot reach, but the refinement can -----------------


def test_cross_current_defeats_the_kinematic_plan_not_the_refinement():
    """10 m straight ahead in 20 s with a 0.1 m/s current from the west.  The
    kinematic plan (pure surge, the only decoupling motion along the way, built here by
    Thm 13.5: ``sigma = m1 s'' + D1 s'^2``) is exact in the water frame, so in the
    current it ends exactly ``|c| T`` = 2 m downstream.  The refinement, warm-started
    from that plan, crabs into the current and re-simulates to the goal."""
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    current = np.array([0.0, 0.1, 0.0])
    T, L = 20.0, 10.0
    problem = RefinementProblem(
        Plant(vehicle, actuators, current_ned=current),
        rest_state([0.0, 0.0, 10.0], LEVEL),
        rest_state([L, 0.0, 10.0], LEVEL),
        Horizon.fixed(T),
    )
    # the kinematic plan: s(t) = L (3 tau^2 - 2 tau^3), V = e1 (surge), T1 only
    from models.trajectory import Trajectory

    t = np.linspace(0.0, T, 201)
    tau = t / T
    s = L * (3 * tau**2 - 2 * tau**3)
    ds = L * (6 * tau - 6 * tau**2) / T
    dds = L * (6 - 12 * tau) / T**2
    surge = M1 * dds + D1 * ds * np.abs(ds)
    plan = Trajectory(
        t,
        np.column_stack([s, np.zeros_like(s), np.full_like(s, 10.0)]),
        np.tile(LEVEL, (len(t), 1)),
        np.column_stack([ds, np.zeros((len(t), 5))]),
        np.column_stack([surge, np.zeros_like(surge)]),
    )
    model = DynamicsModel(vehicle, actuators)
    drift = simulate(
        model, problem.start, lambda tt: [np.interp(tt, t, surge), 0.0], t, current_ned=current
    )
    kinematic_miss = np.linalg.norm(drift.states[-1, 0:3] - problem.goal[0:3])
    assert kinematic_miss == pytest.approx(np.linalg.norm(current) * T, abs=1e-3)

    result = refine(problem, RefineOptions(intervals=40), warm_start=plan)
    assert result.warm_started
    assert result.status == "solved", result.solver_status
    assert result.final_position_error_m < RESIM_POSITION_M  # measured 1.7e-2 m (6x)
    assert result.final_attitude_error_rad < RESIM_ATTITUDE_RAD
    assert _bounded(result, [20.0, 10.0])


# --- 4. known optima -------------------------------------------------------------------


def surge_problem(drag: float, length_m: float, duration_s: float) -> RefinementProblem:
    vehicle = diagonal_vehicle(
        "surge-only", 30.5, (M1, 66.0, 66.0, 0.0704, 4.88, 4.88), (drag, 131, 131, 0.13, 188, 94)
    )
    actuators = coordinate_inputs(vehicle, [1])  # unbounded: energy = int sigma^2 dt
    return RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0.0, 0.0, 10.0], LEVEL),
        rest_state([length_m, 0.0, 10.0], LEVEL),
        Horizon.fixed(duration_s),
    )


def pontryagin_surge_optimum(drag: float, length_m: float, duration_s: float) -> float:
    """min int sigma^2 dt for ``m1 u' = sigma - D u|u|``, ``x' = u``, rest to rest over
    ``length_m``: the boundary-value problem of the maximum principle, ``sigma = -lam_u /
    (2 m1)``, ``lam_x' = 0``, ``lam_u' = -lam_x + lam_u 2 D |u| / m1`` (scipy solve_bvp)."""

    def rhs(t, y):
        x, u, lx, lu = y
        sigma = -lu / (2 * M1)
        return np.vstack(
            [
                u,
                (sigma - drag * u * np.abs(u)) / M1,
                np.zeros_like(x),
                -lx + lu * 2 * drag * np.abs(u) / M1,
            ]
        )

    def bc(ya, yb):
        return np.array([ya[0], ya[1], yb[0] - length_m, yb[1]])

    t = np.linspace(0.0, duration_s, 200)
    tau = t / duration_s
    guess = np.vstack(
        [
            length_m * (3 * tau**2 - 2 * tau**3),
            length_m * 6 * (tau - tau**2) / duration_s,
            np.full_like(t, -1.0),
            np.linspace(-1.0, 1.0, len(t)),
        ]
    )
    sol = solve_bvp(rhs, bc, t, guess, tol=1e-10, max_nodes=100000)
    assert sol.success
    tt = np.linspace(0.0, duration_s, 20001)
    sigma = -sol.sol(tt)[3] / (2 * M1)
    return float(np.trapezoid(sigma**2, tt))


def test_surge_without_drag_matches_the_closed_form_optimum():
    """Double integrator ``m1 x'' = sigma``: ``J* = 12 m1^2 L^2 / T^3``.  Piecewise-
    constant controls on N intervals can only cost more, by about ``1/N^2``."""
    L, T, N = 20.0, 20.0, 40
    result = refine(surge_problem(0.0, L, T), RefineOptions(intervals=N))
    assert result.status == "solved"
    exact = 12 * M1**2 * L**2 / T**3
    excess = (result.objective - exact) / exact
    assert -1e-9 < excess < 2.0 / N**2
    # exact transcription (the states are polynomials): what remains is the solver's
    # tolerance and the simulator's (rtol 1e-9); a symmetric motion: no amplification
    assert result.final_position_error_m < 1e-4


def test_surge_with_drag_matches_pontryagin_and_converges_at_second_order():
    """With drag ``D1 u|u|`` against the boundary-value solution of the maximum
    principle: the excess cost of piecewise-constant controls is positive and falls by
    about 4 when N doubles (ratio within [3, 5])."""
    L, T = 20.0, 20.0
    reference = pontryagin_surge_optimum(D1, L, T)
    excess = []
    for n in (20, 40):
        result = refine(surge_problem(D1, L, T), RefineOptions(intervals=n, tolerance=1e-10))
        assert result.status == "solved"
        excess.append((result.objective - reference) / reference)
    assert 0 < excess[1] < 2.0 / 40**2
    assert 3.0 < excess[0] / excess[1] < 5.0


# --- 5. an infeasible problem ------------------------------------------------------------


def test_bounds_too_tight_for_the_horizon_is_reported_infeasible():
    """50 m in 10 s with 2 N of thrust: even without drag the vehicle covers at most
    ``a T^2 / 4`` = 1.6 m rest to rest.  The answer is a status, not an exception."""
    vehicle = remus100_paper()
    actuators = coordinate_inputs(vehicle, [1], max_controls=[2.0])
    problem = RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0.0, 0.0, 10.0], LEVEL),
        rest_state([50.0, 0.0, 10.0], LEVEL),
        Horizon.fixed(10.0),
    )
    result = refine(problem, RefineOptions(intervals=20))
    assert result.status == "infeasible"
    assert result.solver_status == "Infeasible_Problem_Detected"
    assert result.max_violation > 1.0
    assert result.verification is None
    # a proof of infeasibility is an answer: no second solve with the other scaling
    assert not any(note.startswith("IPOPT with MUMPS") for note in result.notes)
