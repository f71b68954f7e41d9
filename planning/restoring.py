"""The restoring forces balanced in a kinematic plan's feedforward.

The paper's kinematic motions are those of a vehicle with no restoring forces (its
Section 3: "subject to no restoring forces"): the controls of
:mod:`planning.controls` make ``gamma' = s'(t) xi`` exact for
``G xi' = ad_xi^T G xi - D xi|xi| + G Y sigma``.  A vehicle whose centre of gravity is
not its centre of buoyancy (or that is not neutrally buoyant) also feels

    f_restoring(R) = L k,    k = R^T e3 (gravity in the body frame),
    L = [(W - B) I ; [W r_G - B r_B]x]    (6 x 3; N, N m)

(:meth:`models.vehicle.Vehicle.restoring_wrench`).  Along the reference the attitude
``R_ref(t)`` is known, so the extra controls ``dsigma = M k_ref(t)`` with
``Y dsigma = -G^-1 L k_ref`` keep the motion exact on the full dynamics wherever
``G^-1 L k_ref`` lies in span Y: the same motion, with a feedforward that holds the
righting moment off.  ``M = -Y^+ G^-1 L`` is the least-squares solution (Euclidean in
the body accelerations, as :func:`tracking.lqr.hold_controls` balances them at rest);
what span Y does not reach (a roll moment with no roll input) is left as a disturbance
for the feedback, and reported.

For C_G directly below C_B and ``W = B`` the term is ``r_G W e3 x k``: zero while roll
and pitch are zero (a planar plan needs nothing), a pitch moment ``-z_G W sin theta``
when pitched, which a pitch input balances exactly, and a roll moment when rolled.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.actuators import ActuatorSet
from models.dynamics import GravityFeedforward
from models.se3 import se3_compose, se3_exp
from models.vehicle import Vehicle
from planning.timescaling import Profile, profile_polynomial

Array = NDArray[np.float64]


def restoring_matrix(vehicle: Vehicle) -> Array:
    """``L (6, 3)``: the restoring wrench (N, N m; body frame) is ``L k``,
    ``k = R^T e3``."""
    lever = vehicle.weight_n * np.asarray(vehicle.cg_m) - vehicle.buoyancy_n * np.asarray(
        vehicle.cb_m
    )
    cross = np.array(
        [[0.0, -lever[2], lever[1]], [lever[2], 0.0, -lever[0]], [-lever[1], lever[0], 0.0]]
    )
    return np.vstack([(vehicle.weight_n - vehicle.buoyancy_n) * np.eye(3), cross])


def compensation_gain(vehicle: Vehicle, actuators: ActuatorSet) -> tuple[Array, Array]:
    """``M (m, 3)`` with ``dsigma = M k`` (actuator units) and ``P (6, 3)``: ``P k`` is
    the restoring acceleration ``G^-1 L k`` (body frame, m/s^2, rad/s^2) that
    ``Y M k`` leaves (zero where span Y holds it)."""
    Y = np.asarray(actuators.fields, dtype=float)
    acceleration = np.asarray(vehicle.metric_inverse, dtype=float) @ restoring_matrix(vehicle)
    M = -np.linalg.pinv(Y) @ acceleration
    return M, acceleration + Y @ M


def compensation(
    vehicle: Vehicle, actuators: ActuatorSet, rotations: ArrayLike
) -> tuple[Array, float]:
    """The extra controls ``(N, m)`` at attitudes ``rotations (N, 3, 3)`` (body to NED),
    and the largest restoring acceleration they leave over the largest there is (0
    where there is none).  Against the largest, not point by point: at a pose where
    the restoring forces nearly vanish, a rounding-level roll moment is all of them."""
    R = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    k = R[:, 2, :]  # R^T e3, a row per attitude
    M, left = compensation_gain(vehicle, actuators)
    acceleration = k @ (np.asarray(vehicle.metric_inverse) @ restoring_matrix(vehicle)).T
    size = float(np.linalg.norm(acceleration, axis=1).max(initial=0.0))
    rest = float(np.linalg.norm(k @ left.T, axis=1).max(initial=0.0))
    return k @ M.T, rest / size if size > 0.0 else 0.0


def needs_compensation(vehicle: Vehicle, actuators: ActuatorSet) -> bool:
    """Whether the plan's feedforward carries a restoring term: the vehicle has
    restoring forces and its inputs are constant fields (physical actuators are not
    planned kinematically)."""
    return vehicle.has_restoring_forces and not actuators.is_physical


def gravity_feedforward(
    vehicle: Vehicle,
    actuators: ActuatorSet,
    g_start: ArrayLike,
    displacements: Sequence[ArrayLike],
    profile: Profile,
) -> GravityFeedforward:
    """The compensation along segments ``exp(xi_j)`` (``displacements``, body frame,
    one after the other from ``g_start``) as the open-loop replay flies it."""
    M, _ = compensation_gain(vehicle, actuators)
    g = np.asarray(g_start, dtype=float)
    starts, turns = [], []
    for xi in displacements:
        x = np.asarray(xi, dtype=float).reshape(6)
        starts.append(g[:3, :3][2, :].copy())  # R_j^T e3
        turns.append(x[3:6].copy())
        g = se3_compose(g, se3_exp(x))
    return GravityFeedforward(
        gain=M,
        start_directions=tuple(starts),
        rotations=tuple(turns),
        scaling=np.asarray(profile_polynomial(profile).coef, dtype=float),
    )
