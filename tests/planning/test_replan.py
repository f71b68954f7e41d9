"""The re-plan (``planning.replan``) against independent truths.

- Crippled trims (the rudder jammed at +-2, +-5, +-10 deg): scipy's ``fsolve`` on
  Prestero's equations written in the tests (``tests/models/test_trims.py``'s
  ``prestero_rates``, not the casadi model), started 5 % off the trim, lands on the same
  motion (measured agreement 1e-13; asserted 1e-8 in velocity, attitude, turn rate and
  the stern planes).
- From a cruise state (the straight run at 1250 rpm, its commands in effect) with the
  rudder jammed at +-2 and +-5 deg, to a goal 200 m ahead and 50 m aside: ``planned`` or
  ``unreachable``, never an exception; unreachable answers carry the reason and the
  alternatives; the reference starts at the given state exactly; the loiter alternative
  is flown in closed loop on the jammed plant (the jam is part of its dynamics) and the
  nominal flight ends within 0.05 m of the loiter's point (measured 1.4e-3 m at -2 deg).
- The surface alternative's rise rate against the full model simulated here
  independently (scipy Radau, propeller stopped): 1e-4 m/s.
- Every actuator working, from a turning cruise state: ``planned``, the reference and the
  closed loop start from the given state, the nominal flight ends at the goal.
- Heading-free words (turn, then straight) end on the goal's position and are no slower
  than the fastest pose word at any of 16 headings.
- A goal on the loiter circle (the first answer's nearest point) is planned and flown
  with the jam held.
- The rudder lost is answered as a jam at 0 deg (the same turn); the propeller or the
  stern planes lost: ``unreachable`` with the surface and its rate.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from models.physical_actuators import physical_actuator_set
from models.plant import Plant
from models.remus100 import (
    nominal_speed_mps,
    propeller,
    remus100_actuators,
    remus100_vehicle,
    rudder,
    stern_planes,
)
from models.se3 import euler_zyx_to_rotation, rotation_to_quaternion
from models.trims import solve_trim
from planning.maneuvers.library import maneuver_library
from planning.maneuvers.poses import PlanarPose
from planning.maneuvers.words import compose_all, solve_words
from planning.replan import MovingStart, Replan, replan_physical, surface_rise
from planning.replan.heading_free import point_words
from tests.models.test_trims import prestero_rates

RPM = 1250.0


def pose(north: float, east: float, down: float, roll: float, pitch: float, yaw: float):
    g = np.eye(4)
    g[:3, :3] = euler_zyx_to_rotation(roll, pitch, yaw)
    g[:3, 3] = [north, east, down]
    return g


def jammed(angle_deg: float) -> Plant:
    v = remus100_vehicle()
    return Plant(v, remus100_actuators("remus100-rudder-jammed", v, rudder_jammed_deg=angle_deg))


@pytest.fixture(scope="module", autouse=True)
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    # the library shared with test_maneuvers (same key, same folder)
    with pytest.MonkeyPatch.context() as patch:
        folder = tmp_path_factory.getbasetemp().parent / "maneuver-library"
        patch.setenv("AUVPLAN_MANEUVER_CACHE_DIR", str(folder))
        yield


@pytest.fixture(scope="module")
def cruise():
    v = remus100_vehicle()
    return solve_trim(Plant(v, remus100_actuators("remus100-fins", v)).dynamics, RPM)


def _state(u, v, w, roll, pitch, turn_rate):
    R = euler_zyx_to_rotation(roll, pitch, 0.0)
    x = np.zeros(13)
    x[3:7] = rotation_to_quaternion(R)
    x[7:10] = [u, v, w]
    x[10:13] = R.T @ np.array([0.0, 0.0, turn_rate])
    return x


@pytest.mark.parametrize("jam_deg", [-10.0, -5.0, -2.0, 2.0, 5.0, 10.0])
def test_jammed_rudder_trims_against_an_independent_solve(jam_deg: float) -> None:
    plant = jammed(jam_deg)
    trim = solve_trim(plant.dynamics, RPM)
    assert trim.status == "trimmed", trim.reason
    z_trim = np.r_[trim.state[7:10], trim.roll_rad, trim.pitch_rad, trim.turn_rate_rad_s,
                   trim.controls[1]]  # fmt: skip

    def equations(z: np.ndarray) -> np.ndarray:
        x = _state(*z[:6])
        rates = prestero_rates(7.0, x, RPM, math.radians(jam_deg), z[6])
        R = euler_zyx_to_rotation(z[3], z[4], 0.0)
        return np.r_[rates, (R @ z[0:3])[2]]  # level: no depth rate

    z, info, ok, message = fsolve(equations, z_trim * 1.05, full_output=True, xtol=1e-14)
    assert ok == 1, message
    assert np.max(np.abs(equations(z))) < 1e-10
    assert np.max(np.abs(z - z_trim)) < 1e-8
    # a turn, never a straight run: the jam leaves no heading to hold
    assert abs(trim.turn_rate_rad_s) > math.radians(4.0)
    assert 5.0 < trim.radius_m < 12.0


def _cruise_start(cruise, commands: np.ndarray) -> MovingStart:
    return MovingStart(
        pose(0.0, 0.0, 10.0, cruise.roll_rad, cruise.pitch_rad, 0.0),
        cruise.state[7:13].copy(),
        commands,
    )


def _starts_at_the_given_state(answer: Replan, start: MovingStart) -> None:
    assert answer.plan is not None
    first = answer.plan.samples.states[0]
    assert np.max(np.abs(first[0:3] - start.pose[:3, 3])) < 1e-9
    assert np.max(np.abs(first[7:13] - start.velocity)) < 1e-9
    q = rotation_to_quaternion(start.pose[:3, :3])
    assert min(np.max(np.abs(first[3:7] - q)), np.max(np.abs(first[3:7] + q))) < 1e-9


@pytest.mark.parametrize("jam_deg", [-5.0, -2.0, 2.0, 5.0])
def test_a_replan_with_the_rudder_jammed_plans_or_says_what_remains(cruise, jam_deg) -> None:
    plant = jammed(jam_deg)
    start = _cruise_start(cruise, cruise.controls[[0, 2]])  # propeller, stern planes
    answer = replan_physical(plant, start, pose(200.0, 50.0, 10.0, 0, 0, 0), heading_free=True)
    assert answer.status in ("planned", "unreachable")
    _starts_at_the_given_state(answer, start)
    assert answer.analysis is not None and answer.analysis.failures == (
        f"rudder jammed at {jam_deg:+g} deg",
    )
    assert "straight runs" in answer.analysis.lost
    if answer.status == "unreachable":
        assert "loiter circle" in answer.reason
        kinds = {a.kind: a for a in answer.alternatives}
        assert set(kinds) == {"loiter", "nearest", "surface"}
        assert kinds["surface"].depth_rate_mps is not None and kinds["surface"].depth_rate_mps < 0
        loiter = kinds["loiter"]
        assert loiter.radius_m == pytest.approx(answer.analysis.trims["loiter"].radius_m)
    # flown in closed loop on the jammed plant, from the given state
    tracked = answer.plan.tracking_verification
    assert tracked is not None
    nominal = tracked.cases[0]
    assert nominal.name == "nominal"
    assert nominal.final_position_error_m < 0.05, tracked.reason


def test_the_surface_rate_against_an_independent_simulation(cruise) -> None:
    plant = jammed(5.0)
    x0 = np.r_[0.0, 0.0, 10.0, cruise.state[3:13]]
    rate, _ = surface_rise(plant, x0)
    evaluate = plant.dynamics.evaluator()
    flight = solve_ivp(lambda t, x: evaluate(x, np.zeros(2), np.zeros(3)), (0.0, 120.0), x0,
                       method="Radau", rtol=1e-9, atol=1e-9, t_eval=[100.0, 120.0])  # fmt: skip
    assert rate == pytest.approx((flight.y[2, 1] - flight.y[2, 0]) / 20.0, abs=1e-4)
    assert rate < -0.1  # 7 N positive: it rises (measured 0.235 m/s)


def test_a_replan_with_every_actuator_working_starts_where_the_vehicle_is(cruise) -> None:
    v = remus100_vehicle()
    plant = Plant(v, remus100_actuators("remus100-fins", v))
    # turning at 2 deg/s with 3 deg of rudder in effect, rolled 4 deg
    velocity = cruise.state[7:13].copy()
    velocity[5] += math.radians(2.0)
    start = MovingStart(
        pose(0.0, 0.0, 10.0, math.radians(4.0), cruise.pitch_rad, 0.3),
        velocity,
        cruise.controls + np.array([0.0, math.radians(3.0), 0.0]),
    )
    goal = pose(200.0 * math.cos(0.3) - 50.0 * math.sin(0.3),
                200.0 * math.sin(0.3) + 50.0 * math.cos(0.3), 10.0, 0, 0, 0.3)  # fmt: skip
    answer = replan_physical(plant, start, goal)
    assert answer.status == "planned", answer.reason
    _starts_at_the_given_state(answer, start)
    assert answer.plan is not None and answer.plan.word.startswith("recovery ")
    assert answer.plan.composition_error[0] < 0.05
    tracked = answer.plan.tracking_verification
    assert tracked is not None and tracked.flown, tracked.reason


def _set_of(parts: list) -> Plant:
    v = remus100_vehicle()
    return Plant(v, physical_actuator_set(v, parts, reference_speed_mps=nominal_speed_mps()))


def test_a_lost_rudder_is_answered_as_a_jam_at_zero(cruise) -> None:
    """No rudder: the same forces as one jammed at 0 deg, so the same outermost turn
    (11.8 m at 1250 rpm), and the answer names the rudder lost."""
    plant = _set_of([propeller(), stern_planes()])
    start = _cruise_start(cruise, cruise.controls[[0, 2]])
    answer = replan_physical(plant, start, pose(200.0, 50.0, 10.0, 0, 0, 0), heading_free=True)
    assert answer.status == "unreachable" and answer.analysis is not None
    assert answer.analysis.failures == ("rudder lost",)
    at_zero = solve_trim(jammed(0.0).dynamics, RPM)
    loiter = answer.analysis.trims["loiter"]
    assert loiter.radius_m == pytest.approx(at_zero.radius_m, rel=1e-9)
    assert {a.kind for a in answer.alternatives} == {"loiter", "nearest", "surface"}


def test_without_thrust_or_depth_control_the_answer_is_the_surface(cruise) -> None:
    """The propeller lost: no trim; the stern planes lost: the straight run climbs or
    dives at its trim's rate (no library is built for it).  Both: ``unreachable`` with
    the surface alternative and its rate."""
    goal = pose(200.0, 50.0, 10.0, 0, 0, 0)
    for parts, commands, lost in (
        ([rudder(), stern_planes()], cruise.controls[[1, 2]], "propeller lost"),
        ([propeller(), rudder()], cruise.controls[[0, 1]], "stern planes lost"),
    ):
        answer = replan_physical(_set_of(parts), _cruise_start(cruise, commands), goal)
        assert answer.status == "unreachable"
        assert answer.reason.startswith(lost), answer.reason
        assert [a.kind for a in answer.alternatives] == ["surface"]
        rate = answer.alternatives[0].depth_rate_mps
        assert rate is not None and rate < -0.1


@pytest.mark.parametrize(
    ("goal", "fastest"), [((200.0, 50.0, 0.0), True), ((40.0, -60.0, 0.0), True),
                          ((-30.0, 25.0, 2.0), False)],
)  # fmt: skip
def test_heading_free_words_reach_the_point(goal, fastest) -> None:
    """Turn then straight (``planning.replan.heading_free``): its composition ends on the
    goal's position (1e-9 m); for a goal ahead or aside it is no slower than the fastest
    pose word at any of 16 headings (``planning.maneuvers.words``, a different search).
    Behind and deeper a two-turn pose word is faster (measured 110 s against 129 s): the
    re-plan searches both."""
    v = remus100_vehicle()
    library = maneuver_library(Plant(v, remus100_actuators("remus100-fins", v)))
    target = PlanarPose(goal[0], goal[1], goal[2], 0.0)
    words = point_words(library, target)
    assert words
    reached = compose_all(words[0].pieces)
    assert np.linalg.norm(reached.position - target.position) < 1e-9
    best_pose_word = min(
        solve_words(library, PlanarPose(goal[0], goal[1], goal[2], k * math.pi / 8))[0][
            0
        ].duration_s
        for k in range(16)
    )
    assert (words[0].duration_s <= best_pose_word + 1e-6) == fastest


def test_a_goal_on_the_loiter_circle_is_planned_and_flown_with_the_jam_held(cruise) -> None:
    """The nearest point the first answer offers lies on the loiter circle: asked for it,
    the re-plan answers ``planned`` (recovery, loiter), flown in closed loop on the jammed
    plant from the given state, ending within the tracking tolerance of that point."""
    plant = jammed(5.0)
    start = _cruise_start(cruise, cruise.controls[[0, 2]])
    first = replan_physical(plant, start, pose(200.0, 50.0, 10.0, 0, 0, 0), heading_free=True)
    nearest = next(a for a in first.alternatives if a.kind == "nearest")
    assert nearest.position_m is not None
    goal = pose(*nearest.position_m, 0, 0, 0)
    answer = replan_physical(plant, start, goal, heading_free=True)
    assert answer.status == "planned", answer.reason
    assert answer.plan is not None and answer.plan.word == "recovery loiter"
    _starts_at_the_given_state(answer, start)
    assert np.linalg.norm(answer.plan.samples.position[-1] - nearest.position_m) < 1e-6
    tracked = answer.plan.tracking_verification
    assert tracked is not None and tracked.flown, tracked.reason


@pytest.mark.parametrize(
    "velocity", [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], [1.6, 0.1, 0.0, 0.05, 0.0, 0.1]],
    ids=["at rest", "fast, sliding, rolling and turning"],
)  # fmt: skip
def test_the_recovery_holds_from_far_off_the_trim(velocity) -> None:
    """From rest (the fins without authority, the vehicle rising) and from 1.6 m/s with
    sway, roll and yaw rates, every actuator working: ``planned``, from the given state,
    flown (the recovery flown onto the trim by the LQR, then solved by the OCP)."""
    v = remus100_vehicle()
    plant = Plant(v, remus100_actuators("remus100-fins", v))
    start = MovingStart(pose(0.0, 0.0, 10.0, 0.0, 0.0, 0.0), np.array(velocity), None)
    answer = replan_physical(plant, start, pose(200.0, 50.0, 10.0, 0, 0, 0), heading_free=True)
    assert answer.status == "planned", answer.reason
    _starts_at_the_given_state(answer, start)
    assert answer.plan is not None and answer.plan.word.startswith("recovery ")
    tracked = answer.plan.tracking_verification
    assert tracked is not None and tracked.flown, tracked.reason
