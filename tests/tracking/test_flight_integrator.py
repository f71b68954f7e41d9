"""The compiled closed-loop flights (tracking/flight_integrator.py) against independent
flights: DOP853 (scipy, rtol 1e-10) of the law written in numpy
(:meth:`TrackingController.command`: tracking.errors' numpy error state, the numpy
interpolation, the clip) on the model's own casadi dynamics, restarted at every sample
and gain time; for the reduced model also Kirchhoff's equations of tests/oracles.py,
independent of models.dynamics as well.  CVODES stays the reference the verification
falls back to; the two agree.  The cases are the verification's: nominal, model error,
offset start, a current; on a reduced-model plan and on a physical REMUS 100
refinement (remus100-fins, the 30 m turn of tests/ocp/test_physical_refinement.py)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import tracking.compiled_rhs as compiled_rhs
from models.actuators import torpedo_inputs
from models.dynamics import DynamicsModel
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, se3_from_parts
from models.vehicle import remus100_paper
from planning.planner import Limits, plan_motion
from tests.ci import in_ci
from tests.oracles import fly_closed_loop
from tracking.closed_loop import Flight, simulate_flights
from tracking.errors import error_state, state_from_error
from tracking.flight_integrator import compile_flights, fly_compiled
from tracking.lqr import TrackingController
from tracking.verification import VerificationOptions, _with_settling, perturbed_vehicle

# Skipped without a C compiler, except in CI (CI=true), where .ci/run installs gcc:
# there the compiled flights' tests run and fail, as tests/tracking/test_compiled_rhs.py's
# do, instead of leaving the compiled path untested (issue 30)
pytestmark = pytest.mark.skipif(
    compiled_rhs.compiler() is None and not in_ci(), reason="no C compiler"
)

# the issue's: compiled against DOP853 at rtol 1e-10; measured at most 2.0e-7 m (the
# reduced plan's four cases) and 2.5e-7 m (the physical refinement's)
AGREEMENT_M = 1e-6
# the quaternions' components: measured at most 2.0e-8 (reduced) and 6.4e-8 (physical)
AGREEMENT_Q = 5e-7
RTOL = VerificationOptions().compiled_rtol
START = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])


def cases(plant: Plant, controller: TrackingController, current: Any) -> list[Flight]:
    """The verification's four cases (its offsets and factors, written out here)."""
    x0 = controller.reference.states[0]
    offset = np.zeros(12)
    offset[1], offset[5] = 0.5, np.deg2rad(5.0)
    wrong = DynamicsModel(perturbed_vehicle(plant.vehicle, 1.2, 0.9), plant.actuators)
    still = np.zeros(3)
    return [
        Flight(plant.dynamics, x0, still),
        Flight(wrong, x0, still),
        Flight(plant.dynamics, state_from_error(x0, offset), still),
        Flight(plant.dynamics, x0, np.asarray(current, dtype=float)),
    ]


def dop853_flight(controller: TrackingController, flight: Flight, rtol: float = 1e-10) -> Any:
    """The states at the reference's sample times, flown by DOP853 on ``flight``'s
    dynamics with the numpy law, restarted at each sample and gain time."""
    evaluate = flight.model.evaluator()
    ref = controller.reference
    t = ref.t_s
    cuts = np.union1d(t, controller.t_s[(controller.t_s > t[0]) & (controller.t_s < t[-1])])

    def rhs(tau: float, x: np.ndarray, mid: float) -> np.ndarray:
        # the law of the interval that holds at its middle: the gain and the sample
        # interval on [a, b), so its end point gets the interval's own limits
        x_ref, u_ref = controller.reference_at(min(max(tau, a), b))
        e = error_state(x, x_ref)
        u = np.clip(
            u_ref - controller.gain_at(mid) @ e, -controller.max_controls, controller.max_controls
        )
        return evaluate(x, u, flight.current_ned)

    x = np.asarray(flight.x0, dtype=float).copy()
    states = {float(cuts[0]): x.copy()}
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        sol = solve_ivp(
            rhs, (a, b), x, method="DOP853", rtol=rtol, atol=rtol, args=(0.5 * (a + b),)
        )
        assert sol.success, sol.message
        x = sol.y[:, -1]
        states[float(b)] = x.copy()
    out = np.array([states[float(v)] for v in t])
    out[:, 3:7] /= np.linalg.norm(out[:, 3:7], axis=1, keepdims=True)
    return out


@pytest.fixture(scope="module")
def reduced() -> tuple[Plant, TrackingController]:
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20.0, 10.0])
    plant = Plant(vehicle, actuators, "viscous")
    goal = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.pi), [20.0, 10.0, 10.0])
    plan = plan_motion(plant, START, goal, Limits(2, 0.5))
    assert plan.planned and plan.tracking is not None, plan.reason
    return plant, plan.tracking


@pytest.fixture(scope="module")
def physical() -> tuple[Plant, TrackingController]:
    from ocp.driver import refine
    from ocp.options import RefineOptions
    from tests.ocp.test_physical_refinement import forward_turnaround

    problem = forward_turnaround()
    result = refine(problem, RefineOptions(intervals=50))
    assert result.status == "solved" and result.tracking is not None, result.notes
    return problem.plant, result.tracking


def _agreement(plant: Plant, controller: TrackingController, current: Any) -> list[float]:
    settled = _with_settling(controller, 2.0)
    flights = cases(plant, settled, current)
    assert compile_flights([f.model for f in flights])
    runs = fly_compiled(settled, flights, rtol=RTOL)
    assert runs is not None and all(r.success for r in runs), runs
    gaps = []
    for flight, run in zip(flights, runs, strict=True):
        truth = dop853_flight(settled, flight)
        gap = float(np.linalg.norm(run.states[:, 0:3] - truth[:, 0:3], axis=1).max())
        assert gap < AGREEMENT_M, (flight, gap)
        # the attitude too (the quaternion's components, sign fixed by the flights)
        assert np.abs(run.states[:, 3:7] - truth[:, 3:7]).max() < AGREEMENT_Q
        gaps.append(gap)
    # the cases differ: nothing was flown once and copied
    for run in runs[1:]:
        assert np.linalg.norm(run.states[:, 0:3] - runs[0].states[:, 0:3], axis=1).max() > 1e-3
    return gaps


def test_compiled_flights_of_a_reduced_plan_agree_with_dop853(reduced: Any) -> None:
    plant, controller = reduced
    gaps = _agreement(plant, controller, [0.1, 0.05, 0.0])
    print("reduced, largest gaps (m):", gaps)


def test_compiled_flights_of_a_physical_refinement_agree_with_dop853(physical: Any) -> None:
    plant, controller = physical
    gaps = _agreement(plant, controller, [0.1, 0.05, 0.0])
    print("physical, largest gaps (m):", gaps)


def test_the_nominal_compiled_flight_ends_where_kirchhoffs_equations_do(reduced: Any) -> None:
    # tests/oracles.py: the pose as (R, b), its own law and settling, no models.dynamics
    plant, controller = reduced
    settled = _with_settling(controller, 2.0)
    run = fly_compiled(settled, cases(plant, settled, np.zeros(3))[:1], rtol=RTOL, wait=True)
    assert run is not None and run[0].success
    vehicle = plant.vehicle
    final, _ = fly_closed_loop(
        vehicle.metric, vehicle.drag, plant.actuators.fields, controller, START
    )
    # measured 2.9e-9 m
    assert np.linalg.norm(run[0].states[-1, 0:3] - final[:3, 3]) < 3e-8


def test_compiled_flights_agree_with_cvodes(reduced: Any) -> None:
    # CVODES flown alone per case at rtol 1e-12: the two integrators of the same
    # compiled right-hand side
    plant, controller = reduced
    settled = _with_settling(controller, 2.0)
    flights = cases(plant, settled, [0.1, 0.05, 0.0])
    runs = fly_compiled(settled, flights, rtol=RTOL, wait=True)
    assert runs is not None
    for flight, run in zip(flights, runs, strict=True):
        cvodes = simulate_flights(settled, [flight], rtol=1e-12, atol=1e-12)[0]
        assert cvodes.success
        gap = np.linalg.norm(run.states[:, 0:3] - cvodes.states[:, 0:3], axis=1).max()
        assert gap < 1e-5  # measured 3.3e-9 to 4.4e-6 m over the four cases


def test_a_compiled_flight_that_blows_up_fails_alone(
    reduced: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    import tracking.flight_integrator as flight_integrator

    plant, controller = reduced
    settled = _with_settling(controller, 2.0)
    flights = cases(plant, settled, np.zeros(3))[:2]
    broken = settled.reference.states[0].copy()
    broken[7:13] = np.nan  # the right-hand side is not finite from the start
    flights.append(Flight(plant.dynamics, broken, np.zeros(3)))
    runs = fly_compiled(settled, flights, rtol=RTOL, wait=True)
    assert runs is not None
    assert [r.success for r in runs] == [True, True, False]
    assert np.all(np.isnan(runs[2].states)) and "step size" in runs[2].message
    alone = fly_compiled(settled, flights[:2], rtol=RTOL)
    assert alone is not None
    for a, b in zip(runs[:2], alone, strict=True):
        np.testing.assert_array_equal(a.states, b.states)
    # a step budget too small for any interval: each flight says it ran out
    monkeypatch.setattr(flight_integrator, "MAX_STEPS", 1)
    starved = fly_compiled(settled, flights[:1], rtol=1e-12)
    assert starved is not None and not starved[0].success
    assert "steps in a hold interval" in starved[0].message


def test_the_verification_flies_compiled_and_cvodes_on_request(reduced: Any) -> None:
    from tracking.verification import verify_tracking

    plant, controller = reduced
    goal = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.pi), [20.0, 10.0, 10.0])
    assert compile_flights([plant.dynamics])
    on = verify_tracking(
        plant, controller, goal, VerificationOptions(), unexpected_current_ned=[0.1, 0.05, 0.0]
    )
    off = verify_tracking(
        plant,
        controller,
        goal,
        VerificationOptions(compiled=False),
        unexpected_current_ned=[0.1, 0.05, 0.0],
    )
    assert on.integrator == "compiled" and off.integrator == "cvodes"
    assert [c.name for c in on.cases] == [c.name for c in off.cases]
    for a, b in zip(on.cases, off.cases, strict=True):
        assert a.success and b.success
        # CVODES stacked at rtol 1e-8 against the compiled flights at 1e-9: measured
        # 1.4e-5 m (final errors) and 6.1e-5 m (largest deviations) at most
        assert a.final_position_error_m == pytest.approx(b.final_position_error_m, abs=1e-4)
        assert a.max_deviation_m == pytest.approx(b.max_deviation_m, abs=1e-4)


def test_without_a_compiler_the_verification_flies_cvodes(
    reduced: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    from tracking.verification import verify_tracking

    plant, controller = reduced
    goal = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.pi), [20.0, 10.0, 10.0])
    monkeypatch.setenv("CC", "no-such-compiler-here")
    assert fly_compiled(controller, cases(plant, controller, np.zeros(3)), wait=True) is None
    checked = verify_tracking(plant, controller, goal, VerificationOptions())
    assert checked.integrator == "cvodes" and checked.flown, checked.reason


def test_a_flight_in_chunks_is_the_flight_in_one_piece(
    reduced: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    # the chunks carry the state, the last right-hand side and the step proposals
    # across: the same steps, the same numbers to the bit
    import tracking.flight_integrator as flight_integrator

    plant, controller = reduced
    settled = _with_settling(controller, 2.0)
    flights = cases(plant, settled, [0.1, 0.05, 0.0])
    whole = fly_compiled(settled, flights, wait=True)
    n = len(flight_integrator.flight_times(settled)) - 1
    assert n > 100  # dozens of chunks of 7, and a short last one
    monkeypatch.setattr(flight_integrator, "FLIGHT_CHUNK", 7)
    chunked = fly_compiled(settled, flights)
    assert whole is not None and chunked is not None
    for a, b in zip(whole, chunked, strict=True):
        assert a.success and b.success
        np.testing.assert_array_equal(a.states, b.states)


def test_a_library_that_does_not_load_is_flown_by_cvodes(
    reduced: Any, monkeypatch: pytest.MonkeyPatch, tmp_path: Any
) -> None:
    # a cache shared with a machine of another kind: the file is there, but not a
    # library this process can load
    import tracking.flight_integrator as flight_integrator
    from tests.tracking.test_compiled_rhs import _fresh
    from tracking.closed_loop import _closed_loop_dae
    from tracking.verification import verify_tracking

    plant, controller = reduced
    monkeypatch.setenv("AUVPLAN_RHS_CACHE_DIR", str(tmp_path))
    _fresh(monkeypatch)
    monkeypatch.setattr(flight_integrator, "_libraries", {})
    _, digest = compiled_rhs._generate(_closed_loop_dae((plant.dynamics,)))
    (tmp_path / f"closed_loop_rhs_{digest}.so").write_bytes(b"not a shared object")
    flights = cases(plant, controller, np.zeros(3))[:1]
    assert fly_compiled(controller, flights, wait=True) is None
    goal = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.pi), [20.0, 10.0, 10.0])
    options = VerificationOptions(disturbances=False)
    checked = verify_tracking(plant, controller, goal, options)
    assert checked.integrator == "cvodes" and checked.flown, checked.reason
