"""The reduced model of a physical plant (planning.reduced) and its kinematic plan as
the refinement's starting guess (issue 12, item 4)."""

from __future__ import annotations

import numpy as np
import pytest

from models import remus100 as remus
from models.actuators import torpedo_wrenches
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, se3_distance, se3_exp, se3_from_parts
from models.vehicle import remus100, remus100_paper, remus100_paper_inertia
from ocp.guess import initial_guess, nominal_commands
from planning.planner import Limits, PlanOptions, plan_motion
from planning.reduced import reduced_plant
from service.schemas.refinements import RefineRequest
from service.usecases.refinement import refinement_problem
from service.usecases.refinement import run as run_refine


def pose(x: float, y: float, z: float, yaw_deg: float) -> np.ndarray:
    return se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.deg2rad(yaw_deg)), [x, y, z])


def test_remus100_fins_reduce_to_the_papers_inputs_on_the_neutral_vehicle() -> None:
    """Propeller -> T1, rudder -> T3, stern planes -> T2, on remus100-paper-inertia: the
    fields are G^-1 times the paper's wrenches (to rounding)."""
    vehicle = remus100()
    reduced = reduced_plant(Plant(vehicle, remus.remus100_actuators("remus100-fins", vehicle)))
    assert reduced is not None
    plant = reduced.plant
    assert plant.vehicle.name == "remus100-paper-inertia" and not plant.vehicle.has_lift
    assert plant.actuators.names == ("propeller", "rudder", "stern_planes")
    assert not plant.actuators.is_physical
    paper = torpedo_wrenches()
    expected = remus100_paper_inertia().metric_inverse @ np.column_stack(
        [paper["T1"], paper["T3"], paper["T2"]]
    )
    np.testing.assert_allclose(plant.actuators.fields, expected, rtol=1e-12, atol=1e-15)
    assert "rudder as T3" in reduced.description


def test_a_jammed_rudder_is_left_out_and_a_plant_the_planner_holds_has_no_reduction() -> None:
    vehicle = remus100()
    jammed = remus.remus100_actuators("remus100-rudder-jammed", vehicle, rudder_jammed_deg=4.0)
    reduced = reduced_plant(Plant(vehicle, jammed))
    assert reduced is not None
    assert reduced.plant.actuators.names == ("propeller", "stern_planes")
    assert "rudder (jammed) left out" in reduced.description
    from models.actuators import torpedo_inputs

    paper = remus100_paper()
    assert reduced_plant(Plant(paper, torpedo_inputs(paper, "torpedo-surge-rudder"))) is None


def test_the_reduced_model_plans_the_turns_the_physical_fins_cannot_plan() -> None:
    """With all fins the reduced model plans a 90 deg turn exactly (its segments
    compose to the goal); without the rudder it has no yaw input and says so."""
    vehicle = remus100()
    start, goal = pose(0, 0, 10, 0), pose(15, 10, 10, 90)
    fins = reduced_plant(Plant(vehicle, remus.remus100_actuators("remus100-fins", vehicle)))
    assert fins is not None
    plan = plan_motion(fins.plant, start, goal, Limits(2.0, 0.5), PlanOptions(verify=False))
    assert plan.planned, plan.reason
    g = start
    for segment in plan.segments:  # the flows of the segments' fields, composed
        g = g @ se3_exp(segment.extent * segment.field)
    dp, da = se3_distance(g, goal)
    assert dp < 1e-8 and da < 1e-8
    no_rudder = reduced_plant(
        Plant(vehicle, remus.remus100_actuators("remus100-no-rudder", vehicle))
    )
    assert no_rudder is not None
    other = plan_motion(no_rudder.plant, start, goal, Limits(2.0, 0.5), PlanOptions(verify=False))
    assert other.status == "unreachable" and "yaw" in other.reason


def _physical_body(goal_position: list[float], yaw_deg: float, **refine: object) -> dict:
    return {
        "vehicle": "remus100",
        "actuators": {"preset": "remus100-fins"},
        "fluid": "viscous",
        "start": {"position": [0.0, 0.0, 10.0], "euler_deg": [0, 0, 0]},
        "goal": {"position": goal_position, "euler_deg": [0, 0, yaw_deg]},
        "limits": {"max_speed_mps": 2.5, "max_angular_rate_radps": 1.0},
        "refine": {"intervals": 20, **refine},
    }


def test_a_physical_refinement_starts_from_the_reduced_plan_and_says_why() -> None:
    """The warm start is the reduced model's plan: its positions, with the physical
    actuators' nominal commands (propeller at its nominal speed, fins at zero) as the
    guess's controls, unscaled by the horizon (they are not forces)."""
    body = _physical_body([15.0, 10.0, 10.0], 90, warm_start="plan", horizon_s=30.0)
    problem, options, warm, note = refinement_problem(RefineRequest.model_validate(body))
    assert warm is not None and note is not None
    assert note.startswith("initial guess: the reduced model's kinematic plan")
    assert "remus100-paper-inertia" in note
    reduced = reduced_plant(problem.plant)
    assert reduced is not None
    plan = plan_motion(reduced.plant, pose(0, 0, 10, 0), pose(15, 10, 10, 90), Limits(2.5, 1.0))
    np.testing.assert_allclose(warm.position, plan.samples.position, atol=1e-12)
    nominal = nominal_commands(problem.actuators)
    assert nominal[0] > 0 and np.all(nominal[1:] == 0)
    guess = initial_guess(problem, options, warm)
    assert guess.horizon_s == pytest.approx(30.0)  # not the plan's duration: scaled
    # within the plan's bounds: the nominal 1500 rpm is the propeller's limit, above the
    # 1350 rpm (90 %) a plan may use under the default control_margin 0.1
    expected = np.minimum(nominal, 0.9 * problem.actuators.max_controls)
    assert expected[0] == pytest.approx(1350.0 * 2.0 * np.pi / 60.0)
    np.testing.assert_allclose(guess.controls, np.tile(expected, (options.intervals, 1)))
    np.testing.assert_allclose(guess.states[-1, 0:3], [15.0, 10.0, 10.0], atol=1e-9)


def test_the_reduced_plan_reaches_the_response_notes_and_trim_ends_do_not_use_it() -> None:
    body = _physical_body([20.0, 0.0, 10.0], 0, warm_start="plan", max_iterations=3)
    out = run_refine(RefineRequest.model_validate(body))
    assert out.warm_started
    assert out.notes[0].startswith("initial guess: the reduced model's kinematic plan")
    trim = _physical_body([0.0, 30.0, 10.0], 180, trim_rpm=1250, horizon_s=40.0)
    _, _, warm, note = refinement_problem(RefineRequest.model_validate(trim))
    assert warm is None and note is not None and "forward-flight curve" in note
    no_rudder = _physical_body([15.0, 10.0, 10.0], 90, warm_start="best")
    no_rudder["actuators"] = {"preset": "remus100-no-rudder"}
    _, _, warm, note = refinement_problem(RefineRequest.model_validate(no_rudder))
    assert warm is None and note is not None and "has no plan either" in note
