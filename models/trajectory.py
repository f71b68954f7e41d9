"""A sampled trajectory, shared by the kinematic planner and the OCP, and its check
by simulation of the full forced dynamics.

Positions are NED (m), quaternions ``(w, x, y, z)`` body to NED, velocities body
frame ``(nu, Omega)`` relative to the water (m/s, rad/s), controls in the
actuators' units, times in s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.dynamics import SimulationResult, state_pose
from models.se3 import quaternion_to_rotation, se3_distance, se3_from_parts

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Trajectory:
    """Rows are samples: ``t_s (N,)``, ``position (N, 3)``, ``quaternion (N, 4)``,
    ``velocity (N, 6)``, ``controls (N, m)``."""

    t_s: Array
    position: Array
    quaternion: Array
    velocity: Array
    controls: Array

    def __post_init__(self) -> None:
        n = len(self.t_s)
        for name in ("position", "quaternion", "velocity", "controls"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name} must have one row per sample ({n})")

    @property
    def states(self) -> Array:
        """``(N, 13)`` states ``(b, q, xi)`` as the dynamics function takes them."""
        return np.hstack([self.position, self.quaternion, self.velocity])

    def pose(self, k: int) -> Array:
        return se3_from_parts(quaternion_to_rotation(self.quaternion[k]), self.position[k])


@dataclass(frozen=True)
class Verification:
    """How a simulation of the open-loop controls compares with the plan.

    ``final_position_error_m`` and ``final_attitude_error_rad`` compare the simulated
    final pose with the goal; ``max_deviation_m`` is the largest distance between
    simulated and planned positions at the samples; ``simulation`` holds the states."""

    final_position_error_m: float
    final_attitude_error_rad: float
    max_deviation_m: float
    final_speed_mps: float
    success: bool
    message: str
    simulated: Array


def compare_with_plan(
    sim: SimulationResult, planned_position: ArrayLike, goal_pose: ArrayLike
) -> Verification:
    """The :class:`Verification` of a simulation against the planned positions at the
    simulation's times ``(N, 3)`` (m, NED) and the goal (4x4)."""
    if not sim.success or not np.all(np.isfinite(sim.states)):
        nan = float("nan")
        return Verification(nan, nan, nan, nan, False, sim.message, sim.states)
    planned = np.asarray(planned_position, dtype=float)
    dp, da = se3_distance(state_pose(sim.states[-1]), goal_pose)
    deviation = float(np.max(np.linalg.norm(sim.states[:, 0:3] - planned, axis=1)))
    speed = float(np.linalg.norm(sim.states[-1, 7:10]))
    return Verification(dp, da, deviation, speed, True, sim.message, sim.states)
