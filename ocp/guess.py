"""Initial guesses of the collocation NLP: from a trajectory (a warm start, e.g. the
kinematic plan) or the straight line from start to goal (a cold start)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from models.actuators import ActuatorSet
from models.dynamics import STATE_SIZE
from models.trajectory import Trajectory
from ocp.options import RefineOptions
from ocp.problem import RefinementProblem
from ocp.scheme import CollocationScheme

Array = NDArray[np.float64]

NX = STATE_SIZE


@dataclass
class InitialGuess:
    """Values for every decision variable: grid states ``(N+1, 13)``, collocation
    states ``(N, d, 13)``, controls ``(N, m)``, horizon (s)."""

    states: Array
    collocation_states: Array
    controls: Array
    horizon_s: float


def _time_grid(horizon_s: float, intervals: int, tau: Array) -> tuple[Array, Array]:
    """Grid times ``(N+1,)`` and collocation times ``(N, d)``."""
    h = horizon_s / intervals
    nodes = np.arange(intervals + 1, dtype=float) * h
    colloc = np.asarray(nodes[:-1, None] + h * tau[None, 1:], dtype=float)
    return nodes, colloc


def straight_line_states(problem: RefinementProblem, times: Array, horizon_s: float) -> Array:
    """A cold-start guess: the position along the straight line and the attitude along
    the slerp from start to goal, both with the rest-to-rest profile ``3 s^2 - 2 s^3``;
    the body velocity is the one of that motion."""
    s_of = np.clip(np.asarray(times, float) / horizon_s, 0.0, 1.0)
    s = 3 * s_of**2 - 2 * s_of**3
    ds = (6 * s_of - 6 * s_of**2) / horizon_s
    b0, b1 = problem.start[0:3], problem.goal[0:3]
    q0, q1 = problem.start[3:7], problem.goal[3:7]
    rotations = Rotation.from_quat(np.array([np.r_[q0[1:], q0[0]], np.r_[q1[1:], q1[0]]]))
    slerp = Slerp([0.0, 1.0], rotations)
    R = slerp(s)
    relative = (rotations[0].inv() * rotations[1]).as_rotvec()  # body-frame rotation vector
    quat = R.as_quat()
    quat = np.column_stack([quat[:, 3], quat[:, :3]])
    quat = _continuous_sign(quat, q0)
    position = b0[None, :] + s[:, None] * (b1 - b0)[None, :]
    v_ned = ds[:, None] * (b1 - b0)[None, :]
    matrices = R.as_matrix()
    nu = np.einsum("kji,kj->ki", matrices, v_ned)
    omega = ds[:, None] * relative[None, :]
    return np.hstack([position, quat, nu, omega])


def forward_flight_states(problem: RefinementProblem, times: Array, horizon_s: float) -> Array:
    """A cold-start guess for a vehicle that flies forward (physical fins give no force at
    rest): the position along the cubic Hermite curve from start to goal whose end
    tangents are the start's and the goal's forward axes, run at a uniform pace; the
    heading and pitch along its tangent, the roll interpolated; the body velocity that
    of the curve, the body rates those of its tangent's turning (finite differences)."""
    t = np.clip(np.asarray(times, float).reshape(-1), 0.0, horizon_s)
    s = t / horizon_s
    b0, b1 = problem.start[0:3], problem.goal[0:3]
    R0 = Rotation.from_quat(np.r_[problem.start[4:7], problem.start[3]])
    R1 = Rotation.from_quat(np.r_[problem.goal[4:7], problem.goal[3]])
    e0, e1 = R0.apply([1.0, 0.0, 0.0]), R1.apply([1.0, 0.0, 0.0])
    # tangent length: the path a mean of the end speeds would run, at least the chord
    speed = 0.5 * (abs(problem.start[7]) + abs(problem.goal[7]))
    scale = max(float(np.linalg.norm(b1 - b0)), speed * horizon_s)
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    position = (
        h00[:, None] * b0
        + h10[:, None] * scale * e0
        + h01[:, None] * b1
        + h11[:, None] * scale * e1
    )
    d00, d10 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1
    d01, d11 = -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
    velocity = (
        d00[:, None] * b0
        + d10[:, None] * scale * e0
        + d01[:, None] * b1
        + d11[:, None] * scale * e1
    ) / horizon_s
    heading = np.unwrap(np.arctan2(velocity[:, 1], velocity[:, 0]))
    pitch = -np.arctan2(velocity[:, 2], np.hypot(velocity[:, 0], velocity[:, 1]))
    roll0 = R0.as_euler("ZYX")[2]
    roll1 = R1.as_euler("ZYX")[2]
    roll = roll0 + s * (roll1 - roll0)
    R = Rotation.from_euler("ZYX", np.column_stack([heading, pitch, roll]))
    nu = R.inv().apply(velocity)
    if len(t) > 1:
        angles = np.gradient(np.column_stack([roll, pitch, heading]), t, axis=0)
    else:
        angles = np.zeros((1, 3))
    # body rates of ZYX angle rates
    sphi, cphi = np.sin(roll), np.cos(roll)
    sth, cth = np.sin(pitch), np.cos(pitch)
    omega = np.column_stack(
        [
            angles[:, 0] - sth * angles[:, 2],
            cphi * angles[:, 1] + sphi * cth * angles[:, 2],
            -sphi * angles[:, 1] + cphi * cth * angles[:, 2],
        ]
    )
    quat = R.as_quat()
    quat = _continuous_sign(np.column_stack([quat[:, 3], quat[:, :3]]), problem.start[3:7])
    return np.hstack([position, quat, nu, omega])


def _cold_states(problem: RefinementProblem, times: Array, horizon_s: float) -> Array:
    """The straight line, or for physical actuators with the vehicle moving forward at
    an end, the forward-flight curve."""
    forward = problem.start[7] > 0 or problem.goal[7] > 0
    if problem.actuators.is_physical and forward:
        return forward_flight_states(problem, times, horizon_s)
    return straight_line_states(problem, times, horizon_s)


def _continuous_sign(quat: Array, reference: Array) -> Array:
    out = quat.copy()
    previous = np.asarray(reference, float)
    for k in range(len(out)):
        if np.dot(out[k], previous) < 0:
            out[k] = -out[k]
        previous = out[k]
    return out


def _states_from_trajectory(trajectory: Trajectory, times: Array, horizon_s: float) -> Array:
    """Trajectory states at ``times`` of the refinement horizon (the trajectory's own
    time rescaled onto ``[0, horizon_s]``; velocities scaled accordingly)."""
    t = np.asarray(trajectory.t_s, float) - float(trajectory.t_s[0])
    duration = float(t[-1]) if t[-1] > 0 else horizon_s
    scale = duration / horizon_s
    tt = np.clip(np.asarray(times, float).reshape(-1) * scale, 0.0, duration)
    position = np.column_stack([np.interp(tt, t, trajectory.position[:, i]) for i in range(3)])
    velocity = scale * np.column_stack(
        [np.interp(tt, t, trajectory.velocity[:, i]) for i in range(6)]
    )
    q = _continuous_sign(np.asarray(trajectory.quaternion, float), trajectory.quaternion[0])
    rotations = Rotation.from_quat(np.column_stack([q[:, 1:], q[:, 0]]))
    if len(t) > 1:
        R = Slerp(t, rotations)(tt)
    else:
        R = Rotation.from_quat(np.tile(rotations.as_quat(), (len(tt), 1)))
    quat = R.as_quat()
    quat = _continuous_sign(np.column_stack([quat[:, 3], quat[:, :3]]), q[0])
    return np.hstack([position, quat, velocity])


def _controls_from_trajectory(
    trajectory: Trajectory, times: Array, horizon_s: float, m: int, *, forces: bool = True
) -> Array:
    t = np.asarray(trajectory.t_s, float) - float(trajectory.t_s[0])
    duration = float(t[-1]) if t[-1] > 0 else horizon_s
    scale = duration / horizon_s
    tt = np.clip(times * scale, 0.0, duration)
    controls = np.asarray(trajectory.controls, float)
    if controls.ndim != 2 or controls.shape[1] != m:
        return np.zeros((len(tt), m))
    # forces scale with accelerations (~ 1 / time^2) where the horizon differs; physical
    # commands (rpm, deflections) are not forces and are kept
    gain = scale**2 if forces else 1.0
    return gain * np.column_stack([np.interp(tt, t, controls[:, a]) for a in range(m)])


def nominal_commands(actuators: ActuatorSet) -> Array:
    """Zero, or for physical actuators the propellers at their nominal speed (rad/s)
    and the fins, which do nothing at rest, at zero: the controls of a cold start, and
    of a warm start planned on another model (the reduced one)."""
    commanded = getattr(actuators, "commanded", None)
    if not actuators.is_physical or commanded is None:
        return np.zeros(actuators.size)
    return np.array([float(getattr(a, "nominal_rad_s", 0.0)) for a in commanded])


def resting_controls(problem: RefinementProblem) -> Array:
    """The controls of a cold start (:func:`nominal_commands`)."""
    return nominal_commands(problem.actuators)


def initial_guess(
    problem: RefinementProblem,
    options: RefineOptions,
    warm_start: Trajectory | None = None,
) -> InitialGuess:
    """Grid and collocation values from a trajectory (warm start) or the straight line
    (cold start).  The horizon is the problem's guess, or for a free horizon without a
    guess the warm start's duration when it lies within the bounds."""
    coll = CollocationScheme.build(options.degree, options.scheme)
    horizon = problem.horizon.initial_s
    if warm_start is not None and problem.horizon.guess_s is None:
        duration = float(warm_start.t_s[-1] - warm_start.t_s[0])
        if problem.horizon.minimum_s <= duration <= problem.horizon.maximum_s:
            horizon = duration
    nodes, colloc = _time_grid(horizon, options.intervals, coll.tau)
    N, d, m = options.intervals, options.degree, problem.actuators.size
    mids = nodes[:-1] + 0.5 * horizon / N
    if warm_start is None:
        states = _cold_states(problem, nodes, horizon)
        cstates = _cold_states(problem, colloc.reshape(-1), horizon)
        controls = np.tile(resting_controls(problem), (N, 1))
    else:
        states = _states_from_trajectory(warm_start, nodes, horizon)
        cstates = _states_from_trajectory(warm_start, colloc.reshape(-1), horizon)
        controls = _controls_from_trajectory(
            warm_start, mids, horizon, m, forces=not problem.actuators.is_physical
        )
        if problem.actuators.is_physical and warm_start.controls.shape[-1] != m:
            controls = np.tile(resting_controls(problem), (N, 1))  # another model's plan
    # within the bounds the plan keeps to (a nominal propeller speed may lie above them
    # when a margin is kept for the feedback)
    bounds = problem.planning_bounds
    controls = np.clip(controls, -bounds, bounds)
    states[0] = problem.start
    return InitialGuess(states, cstates.reshape(N, d, NX), controls, horizon)


__all__ = ["InitialGuess", "initial_guess", "nominal_commands", "straight_line_states"]
