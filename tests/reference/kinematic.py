"""Test harness: follow a body-velocity field ``V`` rest to rest with a cubic time scaling
and the open-loop controls of Bullo & Lewis Thm 13.5 (least squares in the input basis),
then simulate the full dynamics.  Independent of ``planning/`` on purpose."""

from __future__ import annotations

import numpy as np

from models.actuators import ActuatorSet
from models.connection import connection_with_drag
from models.dynamics import DynamicsModel, rest_state, simulate, state_pose
from models.se3 import se3_distance, se3_exp
from models.vehicle import Vehicle


def follow(
    vehicle: Vehicle,
    actuators: ActuatorSet,
    fluid: str,
    V: np.ndarray,
    duration_s: float,
    samples: int = 21,
) -> tuple[float, float, float]:
    """Simulate the motion ``exp(s(t) V)``, ``s`` cubic from 0 to 1 over ``duration_s``.

    Returns the final position error (m), attitude error (rad) against ``exp(V)``, and
    the largest relative residual ``|Y sigma - (s'' V + s'^2 nabla~_V V)|`` left by the
    least-squares controls."""
    T = duration_s
    drag = None if fluid == "ideal" else vehicle.drag
    acc = connection_with_drag(vehicle.metric, drag, V)
    Y = actuators.fields
    pinv = np.linalg.pinv(Y)

    def s_dot(t: float) -> float:
        return 6 * t / T**2 - 6 * t**2 / T**3

    def s_ddot(t: float) -> float:
        return 6 / T**2 - 12 * t / T**3

    def wanted(t: float) -> np.ndarray:
        return s_ddot(t) * V + s_dot(t) ** 2 * acc

    def control(t: float) -> np.ndarray:
        return pinv @ wanted(t)

    t = np.linspace(0, T, samples)
    residual = max(
        np.linalg.norm(Y @ control(x) - wanted(x)) / max(np.linalg.norm(wanted(x)), 1e-300)
        for x in t[1:-1]
    )
    sim = simulate(
        DynamicsModel(vehicle, actuators), rest_state([0, 0, 0], [1, 0, 0, 0]), control, t
    )
    dp, da = se3_distance(state_pose(sim.states[-1]), se3_exp(V))
    return dp, da, float(residual)
