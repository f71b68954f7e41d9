"""The recovery: from a moving start onto a trim, the first piece of every re-plan of the
physical vehicle.

Where the motion from an arbitrary state onto a trim ends cannot be chosen by hand: a
torpedo's straight run is directionally unstable, and from rest or at 1.6 m/s with a
yaw rate a kinematic guess of the end put the OCP's goal where no motion reached (it
ended infeasible or at its time limit on 8, 16 and 24 s horizons).  So the vehicle is
first *flown* onto the trim: an LQR on the eight states the trim holds constant, roll,
pitch and the body velocity ``(phi, theta, u, v, w, p, q, r)`` (not the heading or the
position: the dynamics do not change with them, :func:`models.trims.reduced_linearisation`),
commands clipped to ``(1 - control_margin)`` of their bounds, until those states are
within :data:`SETTLED` of the trim's (at least :data:`MIN_S`, at most :data:`MAX_S`).
Where that flight ends, the trim is placed (its position, depth and heading), and the
OCP (energy, fixed horizon, the margin) finds the motion that ends there on the trim
exactly, warm-started from the flight, which already nearly is one; where the OCP does
not end within :data:`RECOVERY_CPU_S`, the settled flight is the recovery (it ends within
:data:`SETTLED` of the trim; the tracking feedback takes up the rest).  A set whose
remaining commands cannot stabilise the trim (no solution of the Riccati equation) flies
the trim's commands open loop instead.

Frames and units: states ``(b, q, xi)`` (NED m, quaternion body to NED, body m/s and
rad/s); commands SI (rad/s, rad).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.linalg import LinAlgError, solve_continuous_are

from models.physical_actuators import Propeller
from models.plant import Plant
from models.se3 import quaternion_to_rotation, rotation_to_euler_zyx
from models.trajectory import Trajectory
from models.trims import TrimSolution, placed, reduced_attitude, reduced_linearisation
from planning.maneuvers.maneuver import Maneuver, ManeuverSpec, solve_maneuver_from_flight
from planning.maneuvers.poses import PlanarPose

Array = NDArray[np.float64]

MIN_S = 6.0  # a recovery at least this long: the maneuvers' own length
MAX_S = 30.0
CHUNK_S = 2.0  # the flight is checked for having settled this often
SAMPLE_S = 0.05
# settled: roll and pitch within 1e-3 rad, velocities within 1e-3 m/s and rad/s of the trim
SETTLED = 1e-3
# the LQR's scales: a deviation of 0.1 (rad, m/s, rad/s) costs as much as a full command
STATE_SCALE = 0.1
PROPELLER_FLOOR = 0.3
# the OCP's budget (s of CPU): a recovery solves in 0.3 to 2 s warm; past this the flight
# itself is the recovery (:func:`solve_recovery`)
RECOVERY_CPU_S = 8.0


def _gain(plant: Plant, trim: TrimSolution) -> Array | None:
    """The LQR gain on ``(phi, theta, xi)`` about ``trim`` (commands per unit of state,
    SI), or ``None`` where the Riccati equation has no stabilising solution."""
    A, B = reduced_linearisation(plant.dynamics, trim.state, trim.controls)
    bounds = np.asarray(plant.actuators.max_controls, dtype=float)
    Q = np.eye(8) / STATE_SCALE**2
    R = np.diag(1.0 / bounds**2)
    try:
        P = solve_continuous_are(A, B, Q, R)
    except (LinAlgError, ValueError):
        return None
    K = np.linalg.solve(R, B.T @ P)
    closed = np.linalg.eigvals(A - B @ K)
    return K if np.all(closed.real < 0) else None


def settling_flight(
    plant: Plant, x0: Array, trim: TrimSolution, control_margin: float
) -> tuple[Trajectory, bool]:
    """The flight from ``x0`` onto ``trim`` (:mod:`.recovery`): the trajectory (sampled
    every :data:`SAMPLE_S`, its commands those flown) and whether it settled."""
    K = _gain(plant, trim)
    bounds = (1.0 - control_margin) * np.asarray(plant.actuators.max_controls, dtype=float)
    # the propeller forward, at least PROPELLER_FLOOR of the trim's: the LQR asked -1350
    # rpm to slow a 1.6 m/s start, and the OCP warm-started there (or at 0 rpm) ran to its
    # iteration limit about n = 0, where the propeller law (n|n|, max(n, 0)) has no
    # derivative; the REMUS does not reverse in its missions
    lower = -bounds.copy()
    commanded = getattr(plant.actuators, "commanded", ())
    for i, part in enumerate(commanded):
        if isinstance(part, Propeller):
            lower[i] = PROPELLER_FLOOR * abs(float(trim.controls[i]))
    target = np.r_[reduced_attitude(trim.state), trim.state[7:13]]
    evaluate = plant.dynamics.evaluator()
    current = np.zeros(3)

    def commands(x: Array) -> Array:
        if K is None:
            return np.asarray(trim.controls, dtype=float)
        error = np.r_[reduced_attitude(x), x[7:13]] - target
        return np.clip(trim.controls - K @ error, lower, bounds)

    times, states = [0.0], [np.asarray(x0, dtype=float)]
    settled = False
    t = 0.0
    while t < MAX_S - 1e-9:
        flight = solve_ivp(lambda _, x: evaluate(x, commands(x), current), (t, t + CHUNK_S),
                           states[-1], method="DOP853", rtol=1e-9, atol=1e-9,
                           dense_output=True)  # fmt: skip
        grid = np.linspace(t, t + CHUNK_S, int(round(CHUNK_S / SAMPLE_S)) + 1)[1:]
        chunk = np.asarray(flight.sol(grid)).T
        chunk[:, 3:7] /= np.linalg.norm(chunk[:, 3:7], axis=1, keepdims=True)
        times += list(grid)
        states += list(chunk)
        t += CHUNK_S
        last = states[-1]
        off = np.r_[reduced_attitude(last), last[7:13]] - target
        if t >= MIN_S - 1e-9 and float(np.max(np.abs(off))) <= SETTLED:
            settled = True
            break
    x = np.asarray(states)
    trajectory = Trajectory(
        t_s=np.asarray(times), position=x[:, 0:3], quaternion=x[:, 3:7], velocity=x[:, 7:13],
        controls=np.array([commands(row) for row in x]),
    )  # fmt: skip
    return trajectory, settled


def solve_recovery(
    plant: Plant, x0: Array, trim: TrimSolution, control_margin: float,
    intervals_per_s: float,
) -> Maneuver:  # fmt: skip
    """The recovery maneuver from ``x0`` (13, at the origin heading north: it is placed
    at the start by :mod:`planning.maneuvers.poses`) onto ``trim`` (:mod:`.recovery`)."""
    still = plant.with_current(np.zeros(3)) if plant.has_current else plant
    flight, settled = settling_flight(still, x0, trim, control_margin)
    duration = float(flight.t_s[-1])
    end = flight.states[-1]
    heading = float(rotation_to_euler_zyx(quaternion_to_rotation(end[3:7]))[2])
    displacement = PlanarPose(float(end[0]), float(end[1]), float(end[2]), heading)
    spec = ManeuverSpec(
        "recovery", _moving_start(trim, x0, flight), trim, duration, control_margin,
        max(4, math.ceil(intervals_per_s * duration)), level=False, max_cpu_s=RECOVERY_CPU_S,
    )  # fmt: skip
    solved = solve_maneuver_from_flight(still, spec, flight, displacement)
    if solved.solved or not settled:
        return solved
    # the flight itself: a motion of the full dynamics within the margin, ending within
    # SETTLED of the trim (the feedback takes up the rest), where the OCP did not end
    end_error = float(np.max(np.abs(end - placed(trim, end[0:3], heading))))
    return dataclasses.replace(
        solved, trajectory=flight, status="solved", objective=float("nan"), iterations=0,
        end_error=end_error,
    )  # fmt: skip


def _moving_start(trim: TrimSolution, x0: Array, flight: Trajectory) -> TrimSolution:
    """The moving start as the maneuver's ``start`` (its state and first commands; not an
    equilibrium)."""
    return dataclasses.replace(
        trim, status="moving", reason="", state=np.asarray(x0, dtype=float),
        controls=np.asarray(flight.controls[0], dtype=float),
    )  # fmt: skip


__all__ = ["settling_flight", "solve_recovery"]
