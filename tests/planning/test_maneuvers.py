"""The physical vehicle's planner (``planning.maneuvers``) against independent truths:

- a maneuver is a motion of the full dynamics: its piecewise-constant commands, flown
  open loop by scipy's DOP853 on the dynamics function from its first state, follow it
  over its 6 s (turns: measured 5.2e-6 m at most) or 10 s (climbs and dives: 3.2e-4 m),
  anywhere it is placed (the symmetry that lets one maneuver serve every place);
- it starts on its first trim and ends on its second placed at its displacement;
- a word's displacements compose to the goal, by a composition written here with 4x4
  matrices (not the planner's planar poses);
- a plan flown with its own gains by an independent closed loop (the law of
  ``TrackingController.command`` in plain numpy, DOP853 on the dynamics) ends on the goal.

The library is built once for the module, in a cache folder shared by the test workers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.plant import Plant
from models.remus100 import remus100_actuators, remus100_vehicle
from models.se3 import (
    euler_zyx_to_rotation,
    quaternion_to_rotation,
    rotation_to_euler_zyx,
    se3_distance,
    se3_from_parts,
)
from models.trims import placed
from planning.maneuvers.library import LibraryError, LibraryOptions, maneuver_library
from planning.maneuvers.planner import PhysicalPlanOptions, plan_physical, planar
from planning.maneuvers.poses import PlanarPose, place_trajectory
from planning.maneuvers.words import solve_words

START = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])


def pose(north: float, east: float, down: float, heading_deg: float) -> np.ndarray:
    return se3_from_parts(
        euler_zyx_to_rotation(0, 0, math.radians(heading_deg)), [north, east, down]
    )


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(remus100_vehicle(), remus100_actuators("remus100-fins"), "viscous")


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # the workers' shared base: one worker builds, the other loads (files appear whole)
    return tmp_path_factory.getbasetemp().parent / "maneuver-library"


@pytest.fixture(scope="module")
def library(plant, cache_dir):
    return maneuver_library(plant, LibraryOptions(), cache_dir=cache_dir)


def test_the_library_holds_the_trims_and_their_maneuvers(library):
    # at 1250 rpm under the 0.1 margin: both turns, hard and gentle, the dive (0.6 of
    # the steepest, 0.079 m/s: a positively buoyant vehicle dives little) and the climb
    # (0.15 m/s, the cap)
    names = ("straight", "port", "starboard", "gentle port", "gentle starboard", "dive", "climb")
    for name in names:
        assert library.has(name), (name, library.notes)
    for trim in library.trims.values():
        assert trim.status == "trimmed" and trim.residual < 1e-10
        assert trim.least_margin_fraction >= 0.1 - 1e-9  # the margin kept for the feedback
    port, starboard = library.trims["port"], library.trims["starboard"]
    assert port.turn_rate_rad_s < 0 < starboard.turn_rate_rad_s  # about NED down
    gentle = library.trims["gentle port"].turn_rate_rad_s
    assert gentle == pytest.approx(port.turn_rate_rad_s / 3, rel=1e-9)  # 0.2 against 0.6
    assert library.trims["climb"].depth_rate_mps == pytest.approx(-0.15, abs=1e-12)
    assert len(library.maneuvers) == 12 and not library.notes


def test_maneuvers_are_motions_of_the_dynamics_anywhere(plant, library):
    evaluate = plant.dynamics.evaluator()
    checked = 0
    for (start_name, end_name), man in library.maneuvers.items():
        assert man.solved
        first = man.trajectory.states[0]
        assert np.max(np.abs(first - man.start.state)) < 1e-12
        # its last state is the second trim placed at its displacement (the OCP's goal
        # rows, solved to 1e-6; the displacement is read from the last state, so the
        # two agree to rounding: measured 0 m, 1.1e-16 (quaternion), 1.6e-27 (velocity)
        # over the 12 maneuvers; bound 1e-15)
        goal = placed(man.end, man.displacement.position, man.displacement.heading_rad)
        last = man.trajectory.states[-1]
        sign = 1.0 if float(np.dot(last[3:7], goal[3:7])) >= 0 else -1.0
        assert np.max(np.abs(last[0:3] - goal[0:3])) < 1e-15, (start_name, end_name)
        assert np.max(np.abs(sign * last[3:7] - goal[3:7])) < 1e-15
        assert np.max(np.abs(last[7:13] - goal[7:13])) < 1e-15
        # the commands as flown: constant on each interval of the OCP
        t, u = man.trajectory.t_s, man.trajectory.controls
        for at in (PlanarPose(0.0, 0.0, 0.0, 0.0), PlanarPose(120.0, -40.0, 5.0, 2.0)):
            moved = place_trajectory(man.trajectory, at, 0.0)

            def rhs(tt, x, t=t, u=u):
                k = min(max(int(np.searchsorted(t, tt, side="right")) - 1, 0), len(t) - 1)
                return evaluate(x, u[k], np.zeros(3))

            flight = solve_ivp(
                rhs,
                (t[0], t[-1]),
                moved.states[0],
                method="DOP853",
                rtol=1e-11,
                atol=1e-11,
                t_eval=t,
                max_step=0.05,
            )
            assert flight.success
            deviation = np.max(np.linalg.norm(flight.y[:3].T - moved.position, axis=1))
            # measured: the 6 s turn maneuvers at most 5.2e-6 m, the 10 s climbs and dives
            # 3.2e-4 m (an open-loop flight of an unstable straight run magnifies the
            # collocation's 1e-6 over 10 s); allowed 10 times each
            allowed = 5e-5 if man.duration_s < 8.0 else 3e-3
            assert deviation < allowed, (start_name, end_name, deviation)
            checked += 1
    assert checked >= 20


def _compose_4x4(start: np.ndarray, word) -> np.ndarray:
    """The word's end by 4x4 matrices: each piece's end pose relative to its start,
    from its trim's exact helix or the maneuver's last sample (roll and pitch dropped:
    every piece starts and ends on a trim placed at a heading)."""
    g = start.copy()
    for piece in word.pieces:
        if piece.maneuver is None:
            position, heading = piece.trim.pose_at(piece.duration_s)
        else:
            last = piece.maneuver.trajectory.states[-1]
            position = last[0:3]
            heading = float(rotation_to_euler_zyx(quaternion_to_rotation(last[3:7]))[2])
        g = g @ se3_from_parts(euler_zyx_to_rotation(0, 0, heading), position)
    return g


@pytest.mark.parametrize(
    "goal",
    [
        (60.0, 15.0, 10.0, 0.0),  # a lane change
        (100.0, 40.0, 15.0, 0.0),  # aside and 5 m deeper: a dive in the word
        (80.0, 30.0, 10.3, 0.0),  # 0.3 m deeper, less than a dive block's own: climb, dive
        (80.0, -30.0, 6.0, 90.0),  # 4 m shallower: a climb
        (30.0, 0.0, 10.0, 180.0),  # a turn-around 30 m across
        (10.0, 10.0, 10.0, 180.0),  # too close for the turns: the longer way
        (-40.0, 20.0, 10.0, -90.0),  # behind
    ],
)
def test_words_compose_to_the_goal(library, goal):
    g = pose(*goal)
    relative = planar(START).inverse().compose(planar(g))
    words, why = solve_words(library, relative)
    assert words, why
    durations = [w.duration_s for w in words]
    assert durations == sorted(durations)
    for word in words[:3]:
        for piece in word.pieces:
            assert piece.duration_s >= 0.0
        reached = _compose_4x4(START, word)
        dp, da = se3_distance(reached, g)
        # planar poses composed against 4x4 matrices: the same to rounding (measured
        # 3.4e-13 m and 1.1e-15 rad over the 3 fastest words of each goal; bounds ~10x)
        assert dp < 3e-12 and da < 1e-14, (word.label, dp, da)


def test_the_fastest_word_is_not_slower_than_the_path_needs(library):
    # a lane change of 15 m over 60 m: gentle turns, no loop (a hard turn's block alone
    # turns 37 deg, which would need one)
    words, _ = solve_words(library, PlanarPose(60.0, 15.0, 0.0, 0.0))
    speed = float(np.linalg.norm(library.velocity_ned_mps("straight")[:2]))
    assert words[0].duration_s < 1.1 * math.hypot(60.0, 15.0) / speed
    assert "gentle" in words[0].label


def _fly(plant: Plant, controller, duration_s: float) -> np.ndarray:
    """The closed loop by DOP853 with the law evaluated in numpy (not the tracking
    module's CVODES or compiled flights): the state ``duration_s`` after the start."""
    evaluate = plant.dynamics.evaluator()
    ref = controller.reference
    times = np.append(ref.t_s, ref.t_s[-1] + np.linspace(0.0, 2.0, 41)[1:])
    x = ref.states[0].copy()
    for a, b in zip(times[:-1], times[1:], strict=True):
        # the law's command held over each sample interval, as a client runs it
        u = controller.command(float(a), x)
        step = solve_ivp(
            lambda t, y, u=u: evaluate(y, u, np.zeros(3)),
            (a, b),
            x,
            method="DOP853",
            rtol=1e-10,
            atol=1e-10,
        )
        x = step.y[:, -1]
        x[3:7] /= np.linalg.norm(x[3:7])
        if b >= duration_s:
            break
    return x


@pytest.mark.parametrize("goal", [(60.0, 15.0, 10.0, 0.0), (30.0, 0.0, 10.0, 180.0)])
def test_a_plan_flies_with_its_own_gains_in_an_independent_closed_loop(plant, library, goal):
    plan = plan_physical(plant, START, pose(*goal))
    assert plan.planned, plan.reason
    assert plan.tracking_verification is not None and plan.tracking_verification.robust
    # measured 1.8e-15 and 6.4e-14 m, 1.4e-17 and 2.4e-16 rad; bounds ~10x
    assert plan.composition_error[0] < 6e-13 and plan.composition_error[1] < 3e-15
    # ends on the straight trim at the goal: its position (measured 6.4e-14 m), its heading
    end = plan.samples.states[-1]
    assert np.linalg.norm(end[0:3] - np.array(goal[:3])) < 6e-13
    t_end = float(plan.samples.t_s[-1])
    x = _fly(plant, plan.tracking, t_end + 2.0)
    # the goal run on for 2 s along the straight trim's line, as the docs judge it
    v_ned = library.trims["straight"].velocity_ned_mps
    c, s = math.cos(math.radians(goal[3])), math.sin(math.radians(goal[3]))
    run_on = np.array([c * v_ned[0] - s * v_ned[1], s * v_ned[0] + c * v_ned[1], v_ned[2]]) * 2.0
    miss = float(np.linalg.norm(x[0:3] - (np.array(goal[:3]) + run_on)))
    # the planner's own nominal case ended 0.2 to 0.4 mm off; the held-sample law here
    # (each sample's command held over its interval) measured 4.9 mm (the lane change)
    # and 0.6 mm (the turn-around): asserted 1 cm, the goal tolerance
    assert miss < 0.01, miss
    trims_ = [piece for piece in plan.pieces if piece.kind == "trim"]
    assert trims_  # a word has trims: the loop below checks something
    for piece in trims_:
        bounds = plant.actuators.max_controls
        assert np.all(np.abs(piece.commands) <= 0.9 * bounds * (1 + 1e-9))


def test_a_goal_dead_ahead_takes_the_straight_run_and_an_adjustment(plant, library):
    # the straight run drifts 0.011 deg off its heading (the propeller's torque rolls it),
    # so the line ahead misses (100, 0) by 1.9 cm: an adjustment maneuver ends there, no loop
    plan = plan_physical(plant, START, pose(100.0, 0.0, 10.0, 0.0))
    assert plan.planned, plan.reason
    assert plan.word == "S adjustment"
    speed = float(np.linalg.norm(library.velocity_ned_mps("straight")[:2]))
    assert plan.total_duration_s == pytest.approx(100.0 / speed, rel=0.01)


def test_no_library_where_the_cruise_cannot_be_held(plant, cache_dir):
    # 1500 rpm is the propeller's limit: beyond the 90 % a plan may use
    with pytest.raises(LibraryError) as error:
        maneuver_library(plant, LibraryOptions(cruise_rpm=1500.0), cache_dir=cache_dir)
    assert error.value.field == "cruise_rpm" and "propeller" in error.value.reason
    with pytest.raises(LibraryError):
        plan_physical(
            plant,
            START,
            pose(60, 0, 10, 0),
            PhysicalPlanOptions(library=LibraryOptions(cruise_rpm=600.0)),
        )


def test_a_small_depth_change_takes_a_climb_and_a_dive(library):
    # a dive block alone changes the depth by its two maneuvers' own (measured 0.79 m):
    # 0.3 m deeper is then a climb block at its least and a dive block making up the rest
    words, _ = solve_words(library, PlanarPose(80.0, 30.0, 0.3, 0.0))
    names = {piece.trim_name for piece in words[0].pieces}
    assert {"climb", "dive"} <= names
    reached = _compose_4x4(np.eye(4), words[0])
    assert abs(reached[2, 3] - 0.3) < 3e-12  # as the compositions above (3.4e-13 m)


def test_the_library_s_trims_are_the_documented_shares_of_the_envelope(plant, library):
    # docs/remus100.md: the turns "0.6 of the fastest turn within the margin", the
    # gentle ones "0.2 of it", the dive "0.6 of the steepest straight dive", the climb
    # 0.15 m/s (0.6 of the steepest climb, 0.93 m/s, is beyond that cap: the cap holds);
    # the envelope at the cruise rpm and margin scanned here again
    from models.dynamics import DynamicsModel
    from models.trims import envelope

    point = envelope(DynamicsModel(plant.vehicle, plant.actuators), [1250.0], 0.1)[0]
    assert point.starboard is not None and point.port is not None
    assert point.dive is not None and point.climb is not None
    trims = library.trims
    for side in ("port", "starboard"):
        fastest = getattr(point, side).turn_rate_rad_s
        assert trims[side].turn_rate_rad_s == pytest.approx(0.6 * fastest, rel=1e-12)
        gentle = trims[f"gentle {side}"].turn_rate_rad_s
        assert gentle == pytest.approx(0.2 * fastest, rel=1e-12)
    assert trims["dive"].depth_rate_mps == pytest.approx(0.6 * point.dive.depth_rate_mps, rel=1e-12)
    assert 0.6 * -point.climb.depth_rate_mps > 0.15
    assert trims["climb"].depth_rate_mps == pytest.approx(-0.15, abs=1e-12)


def test_the_maneuvers_ride_the_margin_s_bound(plant, library):
    # each maneuver keeps its commands within (1 - 0.1) of their bounds, and the bound
    # is active, not only respected: the climbs and dives ride it with the propeller
    # and the stern planes (measured 4e-6 and 1.6e-5 below 0.9 at the closest; the
    # OCP's interior point stops short of it; bound 1e-4); the rudder reaches 0.52
    bounds = plant.actuators.max_controls
    shares = np.array(
        [np.abs(m.trajectory.controls).max(axis=0) for m in library.maneuvers.values()]
    )
    shares = shares / bounds
    assert np.all(shares <= 0.9 * (1 + 1e-9)), shares
    propeller, _, stern = shares.max(axis=0)  # the commands: propeller, rudder, stern
    assert propeller > 0.9 - 1e-4 and stern > 0.9 - 1e-4, shares


def test_the_straight_word_needs_the_line_and_the_heading(library):
    # words.straight_word: ``S`` where the goal lies ahead on the straight run's line
    # (CROSS_TRACK_TOLERANCE_M, 1e-7 m, across it) with its heading (1e-9 rad): each
    # rule on both sides, the other one met (an "and" of the two: a goal on the line at
    # another heading, or at the heading off the line, is no S)
    from planning.maneuvers.words import straight_word

    v = library.velocity_ned_mps("straight")[:2]
    speed = float(np.linalg.norm(v))
    ahead, across = v / speed, np.array([-v[1], v[0]]) / speed  # the line, its normal

    def goal(along: float, off: float = 0.0, heading: float = 0.0) -> PlanarPose:
        north, east = along * ahead + off * across
        return PlanarPose(float(north), float(east), 0.0, heading)

    word = straight_word(library, goal(100.0), [])
    assert word is not None and word.label == "S"
    assert word.duration_s == pytest.approx(100.0 / speed, rel=1e-12)
    assert straight_word(library, goal(100.0, off=5e-8), []) is not None
    assert straight_word(library, goal(100.0, off=-5e-8), []) is not None
    assert straight_word(library, goal(100.0, off=5e-7), []) is None
    assert straight_word(library, goal(100.0, off=-5e-7), []) is None
    assert straight_word(library, goal(100.0, heading=5e-10), []) is not None
    assert straight_word(library, goal(100.0, heading=-5e-9), []) is None
    assert straight_word(library, goal(100.0, off=5e-7, heading=5e-9), []) is None
    assert straight_word(library, goal(-100.0), []) is None  # behind: no S
