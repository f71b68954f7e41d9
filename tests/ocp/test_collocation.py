"""The transcription: collocation coefficients, cache, warm start, limits, solvers,
status reporting.  Small solves (N <= 40)."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from models.actuators import coordinate_inputs, torpedo_inputs
from models.dynamics import rest_state
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, rotation_to_quaternion
from models.vehicle import diagonal_vehicle, remus100_paper, remus100_righting
from ocp.cache import cached_nlp, clear_cache
from ocp.driver import refine
from ocp.guess import initial_guess
from ocp.options import RefineOptions
from ocp.problem import Horizon, Objective, PathLimits, ProblemError, RefinementProblem
from ocp.scheme import CollocationScheme
from ocp.solution import RefinementResult
from ocp.structure import structure_key

LEVEL = np.array([1.0, 0.0, 0.0, 0.0])
M1 = 31.43


TWENTY_SECONDS = Horizon.fixed(20.0)


def surge(
    length=20.0,
    horizon=TWENTY_SECONDS,
    bound=None,
    drag=3.9,
    current_ned=(0, 0, 0),
    fluid="viscous",
    **kwargs,
):
    vehicle = diagonal_vehicle(
        "surge", 30.5, (M1, 66.0, 66.0, 0.0704, 4.88, 4.88), (drag, 131, 131, 0.13, 188, 94)
    )
    actuators = coordinate_inputs(vehicle, [1], max_controls=None if bound is None else [bound])
    return RefinementProblem(
        Plant(vehicle, actuators, fluid, current_ned),
        rest_state([0, 0, 10], LEVEL),
        rest_state([length, 0, 10], LEVEL),
        horizon,
        **kwargs,
    )


# --- collocation coefficients -------------------------------------------------------


@pytest.mark.parametrize("name", ["radau", "legendre"])
@pytest.mark.parametrize("degree", [1, 2, 3, 5])
def test_scheme_is_exact_on_polynomials(name, degree):
    s = CollocationScheme.build(degree, name)
    tau = s.tau
    for k in range(degree + 1):
        # derivative of tau^k at the collocation points, value at 1, integral over [0, 1]
        derivative = s.C.T @ tau**k
        expected = k * tau ** max(k - 1, 0) if k > 0 else np.zeros_like(tau)
        np.testing.assert_allclose(derivative[1:], expected[1:], atol=1e-10)
        assert s.D @ tau**k == pytest.approx(1.0, abs=1e-12)
        assert s.B @ tau**k == pytest.approx(1.0 / (k + 1), abs=1e-12)
    assert s.ends_on_point == (name == "radau")
    np.testing.assert_allclose(s.basis_at(tau), np.eye(degree + 1), atol=1e-12)


# --- cache -------------------------------------------------------------------------------


def test_second_request_of_a_structure_reuses_the_built_nlp():
    clear_cache()
    options = RefineOptions(intervals=12)
    first = refine(surge(20.0), options)
    second = refine(surge(15.0, Horizon.fixed(18.0), current_ned=[0.05, 0.0, 0.0]), options)
    assert not first.cache_hit and first.build_time_s > 0
    assert second.cache_hit and second.build_time_s == 0.0
    assert second.status == "solved"
    assert second.grid.position[-1, 0] == pytest.approx(15.0, abs=1e-6)
    # the cached NLP answers exactly as a freshly built one
    clear_cache()
    fresh = refine(surge(15.0, Horizon.fixed(18.0), current_ned=[0.05, 0.0, 0.0]), options)
    assert fresh.objective == pytest.approx(second.objective, rel=1e-9)


def test_structure_key_ignores_parameter_values_not_structure():
    options = RefineOptions(intervals=12)
    base = structure_key(surge(20.0, bound=30.0), options)
    assert structure_key(surge(5.0, Horizon.fixed(9.0), bound=50.0), options) == base
    assert structure_key(surge(20.0, drag=4.0), options) != base  # other vehicle
    assert structure_key(surge(20.0), RefineOptions(intervals=13)) != base
    free = surge(20.0, Horizon(5.0, 30.0), objective=Objective("time"))
    assert structure_key(free, options) != base


def test_an_ideal_fluid_plant_refines_the_drag_free_vehicle():
    # RefinementProblem takes the plant's fluid: the NLP, the re-simulation and the
    # tracking all act on plant.model_vehicle.  Truth: without drag, m1 u' = sigma, the
    # energy optimum rest to rest over L in T is sigma linear, J = 12 m1^2 L^2 / T^3.
    options = RefineOptions(intervals=12)
    ideal = surge(fluid="ideal")
    explicit = RefinementProblem(
        Plant(ideal.vehicle, ideal.actuators, "viscous"), ideal.start, ideal.goal, ideal.horizon
    )
    assert np.all(ideal.vehicle.drag == 0) and np.all(ideal.plant.vehicle.drag > 0)
    clear_cache()
    a = refine(ideal, options)
    clear_cache()
    b = refine(explicit, options)
    assert a.status == b.status == "solved"
    L, T = 20.0, 20.0
    # piecewise-constant controls on 12 intervals: measured 0.70 % above the optimum
    assert a.objective == pytest.approx(12 * M1**2 * L**2 / T**3, rel=7e-2)
    # the two routes to the drag-free dynamics agree (measured: bit for bit)
    assert a.objective == pytest.approx(b.objective, rel=1e-12)
    assert a.verification is not None and b.verification is not None
    assert a.verification.final_position_error_m == pytest.approx(
        b.verification.final_position_error_m, rel=1e-9, abs=1e-12
    )
    assert a.tracking_verification is not None and b.tracking_verification is not None
    na, nb = a.tracking_verification.nominal, b.tracking_verification.nominal
    assert na.final_position_error_m == pytest.approx(nb.final_position_error_m, abs=1e-12)
    # with its drag the same request costs more (measured 1.94 times as much)
    assert refine(surge(), options).objective > 1.5 * a.objective


# --- goals, warm start, schemes ------------------------------------------------------------


def test_goal_attitude_up_to_quaternion_sign():
    options = RefineOptions(intervals=12)
    a = refine(surge(), options)
    flipped = surge()
    goal = flipped.goal.copy()
    goal[3:7] *= -1
    b = refine(
        RefinementProblem(flipped.plant, flipped.start, goal, flipped.horizon),
        options,
    )
    assert b.status == "solved"
    assert b.objective == pytest.approx(a.objective, rel=1e-8)


def test_warm_start_from_a_trajectory_saves_iterations():
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    problem = RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0, 0, 10], LEVEL),
        rest_state([0, 10, 10], rotation_to_quaternion(euler_zyx_to_rotation(0, 0, np.pi))),
        Horizon.fixed(40.0),
    )
    options = RefineOptions(intervals=20)
    cold = refine(problem, options)
    warm = refine(problem, options, warm_start=cold.dense)
    assert cold.status == warm.status == "solved"
    assert warm.warm_started and not cold.warm_started
    assert warm.iterations < cold.iterations
    assert warm.objective == pytest.approx(cold.objective, rel=1.5e-7)  # measured 1.4e-8


def test_cold_guess_is_the_straight_line_with_slerped_attitude():
    problem = surge(20.0)
    guess = initial_guess(problem, RefineOptions(intervals=10))
    np.testing.assert_allclose(guess.states[0], problem.start, atol=1e-12)
    np.testing.assert_allclose(guess.states[-1], problem.goal, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(guess.states[:, 3:7], axis=1), 1.0)
    assert np.all(np.diff(guess.states[:, 0]) > 0)
    assert guess.collocation_states.shape == (10, 3, 13)


def test_legendre_and_radau_agree():
    radau = refine(surge(), RefineOptions(intervals=20))
    legendre = refine(surge(), RefineOptions(intervals=20, scheme="legendre"))
    assert legendre.status == "solved"
    assert legendre.objective == pytest.approx(radau.objective, rel=3e-6)  # measured 3.1e-7


# --- objectives and limits -----------------------------------------------------------------


def test_time_optimal_double_integrator_is_bang_bang():
    """No drag, ``|sigma| <= F``: ``T* = 2 sqrt(L m1 / F)``, switching at T*/2 (a grid
    point for even N, so the piecewise-constant optimum is the continuous one)."""
    L, F = 20.0, 10.0
    problem = surge(
        L, Horizon(5.0, 60.0, guess_s=30.0), bound=F, drag=0.0, objective=Objective("time")
    )
    result = refine(problem, RefineOptions(intervals=20))
    assert result.status == "solved"
    assert result.horizon_s == pytest.approx(2 * np.sqrt(L * M1 / F), rel=1e-4)
    u = result.controls_on_intervals[:, 0]
    np.testing.assert_allclose(u[:10], F, atol=1e-3)
    np.testing.assert_allclose(u[10:], -F, atol=1e-3)


def test_control_margin_keeps_a_share_of_the_bound_for_the_feedback():
    """With ``control_margin`` 0.25 the plan keeps to ``0.75 F``: the same bang-bang
    optimum on the smaller bound, ``T* = 2 sqrt(L m1 / (0.75 F))``, while the tracking
    feedback designed on it keeps the whole bound ``F`` (its clip)."""
    L, F, margin = 20.0, 10.0, 0.25
    problem = surge(
        L,
        Horizon(5.0, 60.0, guess_s=30.0),
        bound=F,
        drag=0.0,
        objective=Objective("time"),
        limits=PathLimits(control_margin=margin),
    )
    np.testing.assert_array_equal(problem.planning_bounds, [0.75 * F])
    result = refine(problem, RefineOptions(intervals=20))
    assert result.status == "solved"
    assert result.horizon_s == pytest.approx(2 * np.sqrt(L * M1 / (0.75 * F)), rel=1e-4)
    u = result.controls_on_intervals[:, 0]
    np.testing.assert_allclose(u[:10], 0.75 * F, atol=1e-3)
    np.testing.assert_allclose(u[10:], -0.75 * F, atol=1e-3)
    assert result.tracking is not None
    np.testing.assert_array_equal(result.tracking.max_controls, [F])
    assert any("within 75% of each bound" in note for note in result.notes), result.notes


def test_a_problem_infeasible_only_within_the_margin_says_so():
    """17 s lies between the least durations on the whole bound (15.9 s) and on 0.75 of
    it (18.3 s): solved without the margin, infeasible with it, and the notes say which
    knob frees it."""
    horizon, F = Horizon.fixed(17.0), 10.0
    whole = refine(surge(20.0, horizon, bound=F, drag=0.0), RefineOptions(intervals=20))
    assert whole.status == "solved"
    kept = surge(20.0, horizon, bound=F, drag=0.0, limits=PathLimits(control_margin=0.25))
    result = refine(kept, RefineOptions(intervals=20))
    assert result.status == "infeasible"
    assert any("infeasible within 75% of the bounds" in note for note in result.notes)


@pytest.mark.parametrize("margin", [-0.1, 1.0, float("nan")])
def test_control_margin_outside_zero_to_one_is_refused(margin: float) -> None:
    with pytest.raises(ProblemError, match="must be in"):
        PathLimits(control_margin=margin)


def test_control_rate_bound_holds():
    free = refine(surge(), RefineOptions(intervals=20))
    problem = surge(limits=PathLimits(max_control_rates=(2.0,)))
    limited = refine(problem, RefineOptions(intervals=20))
    assert limited.status == "solved"
    h = limited.horizon_s / 20
    rates = np.abs(np.diff(limited.controls_on_intervals[:, 0])) / h
    # and it is active, not only respected (a bound applied tighter would pass "<="):
    # measured 2 + 4.2e-9
    assert rates.max() == pytest.approx(2.0, abs=5e-8)
    assert np.abs(np.diff(free.controls_on_intervals[:, 0])).max() / h > 2.0  # it was active
    assert limited.objective > free.objective


def test_speed_limit_holds():
    free = refine(surge(), RefineOptions(intervals=20))
    assert np.abs(free.grid.velocity[:, 0]).max() > 1.3
    limited = refine(surge(limits=PathLimits(max_speed_mps=1.3)), RefineOptions(intervals=20))
    assert limited.status == "solved"
    # at the limit, not below it (measured 1.3 + 1.5e-9)
    assert np.abs(limited.grid.velocity[:, 0]).max() == pytest.approx(1.3, abs=2e-8)


def test_depth_band_holds():
    vehicle = remus100_righting()
    actuators = coordinate_inputs(vehicle, [1, 5, 6], max_controls=[20.0, 10.0, 10.0])
    problem = RefinementProblem(
        Plant(vehicle, actuators),
        rest_state([0, 0, 10], LEVEL),
        rest_state([15, 0, 15], LEVEL),
        Horizon.fixed(30.0),
        limits=PathLimits(depth_band_m=(9.0, 15.0)),
    )
    result = refine(problem, RefineOptions(intervals=30))
    assert result.status == "solved"
    # unbounded, the same descent overshoots to 15.065 m: the band's floor is active
    # (measured 15 + 1.4e-7)
    assert result.grid.position[:, 2].max() == pytest.approx(15.0, abs=2e-6)
    assert result.final_position_error_m < 2.5e-3  # re-simulated: measured 2.2e-4 m


def test_depth_band_top_is_active() -> None:
    # the mirror: a climb from 15 m to 10 m overshoots to 9.93 m unbounded; in the band
    # [10, 16] it rides the band's top (measured 10 - 9.5e-8)
    vehicle = remus100_righting()
    actuators = coordinate_inputs(vehicle, [1, 5, 6], max_controls=[20.0, 10.0, 10.0])

    def climb(band: tuple[float, float] | None) -> RefinementResult:
        problem = RefinementProblem(
            Plant(vehicle, actuators),
            rest_state([0, 0, 15], LEVEL),
            rest_state([15, 0, 10], LEVEL),
            Horizon.fixed(30.0),
            limits=PathLimits(depth_band_m=band),
        )
        return refine(problem, RefineOptions(intervals=30))

    free, banded = climb(None), climb((10.0, 16.0))
    assert free.status == banded.status == "solved"
    assert free.grid.position[:, 2].min() < 10.0 - 0.05
    assert banded.grid.position[:, 2].min() == pytest.approx(10.0, abs=1e-6)
    assert banded.final_position_error_m < 2.5e-3  # re-simulated: measured 2.2e-4 m


# --- solvers and statuses ----------------------------------------------------------------------


@pytest.mark.parametrize(
    "field, value",
    [
        ("intervals", 0),
        ("degree", 10),
        ("tolerance", 0.0),
        ("ipopt_mumps_scaling", 5),
        ("ipopt_fallback_scaling", 5),
        ("mu_init", 0.0),
        ("mu_init", float("inf")),
    ],
)
def test_options_out_of_range_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"^{field}:"):
        RefineOptions(**{field: value})


def test_ipopt_gets_the_mumps_scaling_of_the_options():
    assert RefineOptions().solver_settings()["ipopt"]["mumps_scaling"] == 0
    chosen = RefineOptions(ipopt_mumps_scaling=77).solver_settings()
    assert chosen["ipopt"]["mumps_scaling"] == 77


def test_mu_init_reaches_both_solvers_and_only_when_set():
    assert "mu_init" not in RefineOptions().solver_settings()["ipopt"]
    assert "mu_init" not in RefineOptions(solver="fatrop").solver_settings()["fatrop"]
    assert RefineOptions(mu_init=1e-3).solver_settings()["ipopt"]["mu_init"] == 1e-3
    fatrop = RefineOptions(solver="fatrop", mu_init=1e-3).solver_settings()
    assert fatrop["fatrop"]["mu_init"] == 1e-3


def test_iteration_and_time_limits_are_statuses():
    problem = surge(bound=50.0)
    few = refine(problem, RefineOptions(intervals=12, max_iterations=1))
    assert few.status == "iteration_limit"
    assert few.solver_status == "Maximum_Iterations_Exceeded"
    slow = refine(problem, RefineOptions(intervals=12, max_cpu_s=1e-6))
    assert slow.status == "time_limit"


def test_fatrop_detects_the_stage_structure_and_reports_its_solver():
    """FATROP builds on the stage-wise ordering (else "specified structure of A does not
    correspond") and solves the bounded surge (in 5 iterations, of 30 allowed)."""
    problem = surge(bound=50.0)
    options = RefineOptions(intervals=12, solver="fatrop", max_iterations=30)
    result = refine(problem, options)
    assert result.solver == "fatrop"
    assert result.status == "solved" and result.solver_status == "0"
    assert result.max_violation < 1e-6  # primal feasible whatever the dual did
    nlp, hit = cached_nlp(problem, options)
    assert hit
    assert len(nlp.solvers) >= 1


def test_result_pickles_and_dense_trajectory_is_consistent():
    result = refine(surge(), RefineOptions(intervals=12, sample_dt_s=0.25))
    back = pickle.loads(pickle.dumps(result))
    assert back.objective == result.objective
    dense = result.dense
    assert np.diff(dense.t_s).max() <= 0.25 + 1e-12
    np.testing.assert_allclose(dense.position[-1], result.grid.position[-1], atol=1e-12)
    np.testing.assert_allclose(dense.position[0], result.grid.position[0], atol=1e-12)
    # dense positions agree with the re-simulation (a symmetric motion: tiny errors)
    assert result.verification is not None
    assert result.verification.max_deviation_m < 1e-3


def test_too_few_controls_for_the_goal_is_a_status_not_an_exception():
    """12 goal conditions need at least 12 control values (here N m = 6)."""
    result = refine(surge(bound=50.0), RefineOptions(intervals=6))
    assert result.status in {"failed", "infeasible", "iteration_limit"}
    assert result.solver_status == "Not_Enough_Degrees_Of_Freedom"


def test_refine_runs_in_a_worker_process():
    """What the web service does: problem and result cross a process boundary."""
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    problem = surge(bound=50.0)
    options = RefineOptions(intervals=12)
    with ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn")) as pool:
        remote = pool.submit(refine, problem, options).result(timeout=120)
    local = refine(problem, options)
    assert remote.status == "solved"
    assert remote.objective == pytest.approx(local.objective, rel=1e-9)
