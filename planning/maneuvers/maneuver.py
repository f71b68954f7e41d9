"""A maneuver: a finite motion of the full dynamics from one trim to another, solved once
by the direct-collocation OCP and placed anywhere by symmetry (:mod:`.poses`).

It starts on trim ``A`` at the origin heading north (its state :func:`models.trims.placed`
there) and ends exactly on trim ``B`` at its displacement ``(north, east, down,
heading)``.  The displacement is not chosen by hand: a first open-loop flight blends
``A``'s commands into ``B``'s over the maneuver's duration (a smoothstep), and where
that flight ends, its depth set back to the start's for a level-to-level maneuver,
``B`` is placed as the OCP's goal.  The OCP (``ocp.refine``: energy objective, fixed
horizon, commands within ``(1 - control_margin)`` of their bounds) then finds the
motion that ends there on the trim exactly, warm-started from the blended flight.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from models.plant import Plant
from models.se3 import quaternion_to_rotation, rotation_to_euler_zyx
from models.trajectory import Trajectory
from models.trims import TrimSolution, placed
from ocp.driver import refine
from ocp.options import RefineOptions
from ocp.problem import Horizon, Objective, PathLimits, RefinementProblem
from planning.maneuvers.poses import PlanarPose

Array = NDArray[np.float64]

# the blended first flight: CVODES-free (scipy's DOP853), tight, sampled this often (s)
GUESS_SAMPLE_S = 0.05


@dataclass(frozen=True)
class ManeuverSpec:
    """What to solve: from trim ``start`` to trim ``end`` in ``duration_s`` (s), keeping
    ``control_margin`` of each bound for the feedback, on ``intervals`` collocation
    intervals.  ``level``: the maneuver ends at the start's depth (both trims level)."""

    name: str
    start: TrimSolution
    end: TrimSolution
    duration_s: float
    control_margin: float = 0.1
    intervals: int = 30
    level: bool = True
    max_cpu_s: float = 30.0  # IPOPT's budget (s of CPU): the OCP's default


@dataclass(frozen=True)
class Maneuver:
    """A solved maneuver: ``trajectory`` from the origin heading north (m, NED; body
    velocities; commands in SI, piecewise constant on the OCP's intervals), its
    ``displacement`` (where ``end``'s trim is placed), the OCP's ``status``, its
    ``objective`` (s at nominal shaft power) and what it cost (``solve_time_s``)."""

    name: str
    start: TrimSolution
    end: TrimSolution
    trajectory: Trajectory
    displacement: PlanarPose
    status: str
    objective: float
    iterations: int
    solve_time_s: float
    end_error: float  # the trajectory's last state against the placed end trim (max abs)

    @property
    def duration_s(self) -> float:
        return float(self.trajectory.t_s[-1] - self.trajectory.t_s[0])

    @property
    def solved(self) -> bool:
        return self.status == "solved"


def _smoothstep(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * (3.0 - 2.0 * s)


def blended_flight(plant: Plant, spec: ManeuverSpec) -> Trajectory:
    """The open-loop flight from ``spec.start`` with the commands blended into
    ``spec.end``'s (DOP853, rtol 1e-10): the OCP's warm start and the source of the
    maneuver's displacement."""
    model = plant.dynamics
    evaluate = model.evaluator()
    start_controls = np.asarray(spec.start.controls, dtype=float)
    end_controls = np.asarray(spec.end.controls, dtype=float)
    current = np.zeros(3)
    duration = spec.duration_s

    def commands(t: float) -> Array:
        s = _smoothstep(t / duration)
        return (1.0 - s) * start_controls + s * end_controls

    flight = solve_ivp(
        lambda t, x: evaluate(x, commands(t), current),
        (0.0, duration),
        spec.start.state,
        method="DOP853",
        rtol=1e-10,
        atol=1e-10,
        dense_output=True,
    )
    samples = max(2, int(math.ceil(duration / GUESS_SAMPLE_S)) + 1)
    t = np.linspace(0.0, duration, samples)
    states = np.asarray(flight.sol(t)).T
    quaternion = states[:, 3:7] / np.linalg.norm(states[:, 3:7], axis=1, keepdims=True)
    return Trajectory(
        t_s=t,
        position=states[:, 0:3],
        quaternion=quaternion,
        velocity=states[:, 7:13],
        controls=np.array([commands(float(tk)) for tk in t]),
    )


def blended_displacement(spec: ManeuverSpec, steps: int = 2000) -> PlanarPose:
    """Where a motion ends whose turn rate, speed and drift angle (the horizontal
    velocity's angle off the heading) blend from ``spec.start``'s to ``spec.end``'s by
    the same smoothstep as the commands: the maneuver's displacement.

    Not the open-loop flight's end: a torpedo's straight run is unstable in yaw, so the
    flight blended from a turn to the straight run goes on turning (31 deg in 5 s out of
    a 7 deg/s turn, against 17.5 deg here) and ends on no trim, and the OCP asked to end
    there on the straight run found no feasible motion."""
    a, b = spec.start, spec.end
    va, vb = a.velocity_ned_mps, b.velocity_ned_mps
    speed_a, speed_b = float(np.hypot(va[0], va[1])), float(np.hypot(vb[0], vb[1]))
    drift_a, drift_b = math.atan2(va[1], va[0]), math.atan2(vb[1], vb[0])
    t = np.linspace(0.0, spec.duration_s, steps + 1)
    s = np.array([_smoothstep(tk / spec.duration_s) for tk in t])
    rate = (1.0 - s) * a.turn_rate_rad_s + s * b.turn_rate_rad_s
    heading = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))])
    speed = (1.0 - s) * speed_a + s * speed_b
    course = heading + (1.0 - s) * drift_a + s * drift_b
    north_rate, east_rate = speed * np.cos(course), speed * np.sin(course)
    down_rate = (1.0 - s) * va[2] + s * vb[2]
    return PlanarPose(
        float(np.trapezoid(north_rate, t)),
        float(np.trapezoid(east_rate, t)),
        float(spec.start.state[2] + (0.0 if spec.level else np.trapezoid(down_rate, t))),
        float(heading[-1]),
    )


def _solved(
    name: str,
    start: TrimSolution,
    end: TrimSolution,
    displacement: PlanarPose,
    problem: RefinementProblem,
    intervals: int,
    warm_start: Trajectory | None,
    started_s: float,
    max_cpu_s: float = 30.0,
) -> Maneuver:
    """The OCP of ``problem`` (energy, fixed horizon, from trim to placed trim) solved
    and its result as a :class:`Maneuver`."""
    options = RefineOptions(
        intervals=intervals, track=False, sample_dt_s=GUESS_SAMPLE_S, max_cpu_s=max_cpu_s
    )
    result = refine(problem, options, warm_start=warm_start)
    trajectory = result.dense
    last = trajectory.states[-1].copy()
    goal = problem.goal
    if float(np.dot(last[3:7], goal[3:7])) < 0.0:  # the same rotation
        last[3:7] = -last[3:7]
    return Maneuver(
        name=name,
        start=start,
        end=end,
        trajectory=trajectory,
        displacement=displacement,
        status=result.status,
        objective=float(result.objective),
        iterations=int(result.iterations),
        solve_time_s=time.perf_counter() - started_s,
        end_error=float(np.max(np.abs(last - goal))),
    )


def _problem(
    plant: Plant, start: TrimSolution, goal: Array, duration_s: float, control_margin: float
) -> RefinementProblem:
    still = plant.with_current(np.zeros(3)) if plant.has_current else plant
    return RefinementProblem(
        still,
        start.state,
        goal,
        Horizon.fixed(duration_s),
        Objective("energy"),
        PathLimits(control_margin=control_margin),
    )


def solve_maneuver(plant: Plant, spec: ManeuverSpec) -> Maneuver:
    """The maneuver of ``spec`` on ``plant`` (still water: a current is not a symmetry
    of a maneuver's timing, the tracking feedback handles it)."""
    t0 = time.perf_counter()
    still = plant.with_current(np.zeros(3)) if plant.has_current else plant
    guess = blended_flight(still, spec)
    displacement = blended_displacement(spec)
    goal = placed(spec.end, displacement.position, displacement.heading_rad)
    problem = _problem(still, spec.start, goal, spec.duration_s, spec.control_margin)
    return _solved(
        spec.name,
        spec.start,
        spec.end,
        displacement,
        problem,
        spec.intervals,
        guess,
        t0,
        spec.max_cpu_s,
    )


def solve_maneuver_from_flight(
    plant: Plant,
    spec: ManeuverSpec,
    flight: Trajectory | None = None,
    displacement: PlanarPose | None = None,
) -> Maneuver:
    """The maneuver of ``spec`` ending where its blended open-loop flight ends (position,
    depth, heading), on ``spec.end``'s trim: for a vehicle with a jammed fin, whose
    heading the remaining commands barely move, the flight settling onto the turn the
    jam holds is the motion to follow, and the OCP only removes what is left of the
    transient (the kinematic blend of :func:`blended_displacement` put the end of a
    recovery onto a jammed turn where no motion reached: 27 s of IPOPT, not solved).
    ``flight`` (and where it ends, ``displacement``): another flight to follow instead
    of the blended one (:mod:`planning.replan.recovery`'s, flown onto the trim)."""
    t0 = time.perf_counter()
    still = plant.with_current(np.zeros(3)) if plant.has_current else plant
    guess = blended_flight(still, spec) if flight is None else flight
    if displacement is None:
        end = guess.states[-1]
        heading = float(rotation_to_euler_zyx(quaternion_to_rotation(end[3:7]))[2])
        displacement = PlanarPose(float(end[0]), float(end[1]), float(end[2]), heading)
    goal = placed(spec.end, displacement.position, displacement.heading_rad)
    problem = _problem(still, spec.start, goal, spec.duration_s, spec.control_margin)
    return _solved(
        spec.name,
        spec.start,
        spec.end,
        displacement,
        problem,
        spec.intervals,
        guess,
        t0,
        spec.max_cpu_s,
    )


def solve_adjustment(
    plant: Plant,
    straight: TrimSolution,
    displacement: PlanarPose,
    duration_s: float,
    control_margin: float = 0.1,
    intervals: int = 30,
) -> Maneuver:
    """A maneuver from the straight run back onto it, ending at ``displacement`` (a small
    sidestep, heading change or depth change: what no word of the library reaches without
    a loop, since each turn block turns at least as far as its two maneuvers do).  Solved
    when asked for (not kept in the library: its displacement is the request's), from the
    forward-flight curve between the two placed trims (``ocp.guess``)."""
    t0 = time.perf_counter()
    goal = placed(straight, displacement.position + straight.state[0:3], displacement.heading_rad)
    problem = _problem(plant, straight, goal, duration_s, control_margin)
    return _solved(
        "straight adjustment", straight, straight, displacement, problem, intervals, None, t0
    )


__all__ = [
    "Maneuver",
    "ManeuverSpec",
    "blended_flight",
    "solve_adjustment",
    "solve_maneuver",
    "solve_maneuver_from_flight",
]
