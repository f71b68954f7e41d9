"""The re-plan of a reduced model (the paper's actuator sets) from a moving start.

A kinematic plan is rest to rest.  A vehicle moving at body velocity ``xi_0`` (m/s,
rad/s, body frame) is first brought to rest along the motion it is on: where
``V = xi_0 / |xi_0|`` is decoupling (``nabla~_V V`` in span Y, :mod:`models.decoupling`),
the curve ``g(t) = g_0 exp(s(t) V)`` with ``s'(t) = |xi_0| (1 - t/T)^2`` is an exact
motion of the forced dynamics (Bullo and Lewis, Thm 13.5) with the controls

    Y sigma = s'' V + s'^2 nabla~_V V,

polynomials of degree 4 in ``t`` (:func:`stop_segment`; ``T`` the least within every
control bound, ``s(T) = |xi_0| T / 3`` the distance run out).  From the pose it stops at,
:func:`planning.planner.plan_motion` plans to the goal as from any rest; the two are
one reference, the tracking feedback is designed along it and the closed-loop cases
start from the given state (:func:`replan_kinematic`).

A start velocity that is not decoupling has no such segment: the answer is
``unreachable`` with its decoupling residual (the motion it is on is no motion the set
can follow exactly, so the kinematic planner cannot take it over; the OCP refinement
can, from the same state).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.decoupling import check_candidate
from models.plant import Plant
from models.se3 import rotation_to_quaternion, se3_exp
from models.trajectory import Trajectory
from planning.controls import segment_control_factors
from planning.planner import Limits, Plan, Status, plan_motion
from tracking import (
    TrackingController,
    TrackingDesignError,
    TrackingOptions,
    TrackingVerification,
    design_tracking,
    verify_tracking,
)

Array = NDArray[np.float64]

REST_SPEED = 1e-12  # a start this slow (m/s and rad/s together) is at rest
STOP_SAMPLE_S = 0.05
# durations tried for the stop, each 10 % longer than the last (s), from 2 s: the
# kinematic time scaling bounds speeds and controls, not accelerations, and a set whose
# bounds are unlimited would otherwise stop in an instant no vehicle flies (an operating
# choice, as the envelope's pitch limit)
STOP_DURATIONS_S = 2.0 * 1.1 ** np.arange(70)


@dataclass(frozen=True)
class StopSegment:
    """The first segment: ``field`` ``V`` (unit, body velocity), the start speed
    ``speed`` (``|xi_0|``), ``duration_s``, ``extent`` (``s(T)``), the pose it ends at
    (4x4) and its ``samples``; ``binding`` the control that sets the duration;
    ``decoupling_residual`` of ``V``."""

    field: Array
    speed: float
    duration_s: float
    extent: float
    end_pose: Array
    samples: Trajectory
    binding: str
    decoupling_residual: float
    alpha: Array  # Y alpha = V (actuator units)
    beta: Array  # Y beta = nabla~_V V

    def controls_at(self, t_s: float) -> Array:
        """The controls (actuator units) at local time ``t_s``: exact, not sampled."""
        tau = np.array([min(max(t_s / self.duration_s, 0.0), 1.0)])
        return _stop_controls(self.alpha, self.beta, self.speed, self.duration_s, tau)[0]


@dataclass(frozen=True)
class KinematicReplan:
    """The answer: ``status`` and ``reason``, the ``stop`` (``None`` from rest), the
    ``plan`` from rest (:func:`plan_motion`), the ``reference`` (stop and plan as one),
    its ``tracking`` and ``tracking_verification`` (flown from the given state), and the
    decoupling analysis of the start (``start_decoupling_residual``, the plan's
    ``missing_directions`` and their names)."""

    status: Status
    reason: str
    stop: StopSegment | None
    plan: Plan | None
    reference: Trajectory | None
    tracking: TrackingController | None
    tracking_verification: TrackingVerification | None
    start_decoupling_residual: float
    unreachable_directions: tuple[str, ...] = ()
    timings_s: dict[str, float] = field(default_factory=dict)


def _stop_controls(alpha: Array, beta: Array, speed: float, T: float, tau: Array) -> Array:
    """``sigma(tau) = s'' alpha + s'^2 beta`` for ``s' = speed (1 - tau)^2`` (rows)."""
    rate = speed * (1.0 - tau) ** 2
    accel = -2.0 * speed * (1.0 - tau) / T
    return np.outer(accel, alpha) + np.outer(rate**2, beta)


def stop_segment(plant: Plant, start_pose: ArrayLike, velocity: ArrayLike) -> StopSegment | str:
    """The segment to rest along the start's motion (:mod:`.kinematic`), or why there is
    none (the start velocity is not decoupling, or no duration keeps the controls within
    their bounds: the drag at that speed needs more than the set has)."""
    xi0 = np.asarray(velocity, dtype=float)
    speed = float(np.linalg.norm(xi0))
    V = xi0 / speed
    check = check_candidate(plant, V)
    if not check.decoupling:
        where = "outside span Y" if not check.in_span else "not decoupling"
        return (
            f"the start velocity is {where} (span residual {check.span_residual:.2g}, "
            f"decoupling residual {check.residual:.2g}): no kinematic motion of this set "
            "brings it to rest"
        )
    alpha, beta, _ = segment_control_factors(
        plant.model_vehicle, plant.actuators.fields, plant.viscous, V
    )
    bounds = np.asarray(plant.actuators.max_controls, dtype=float)
    tau = np.linspace(0.0, 1.0, 401)
    for T in STOP_DURATIONS_S:
        sigma = _stop_controls(alpha, beta, speed, float(T), tau)
        use = np.max(np.abs(sigma), axis=0) / bounds
        if np.all(use <= 1.0):
            break
    else:
        return "no stop within the control bounds: the start is faster than the set can hold"
    T = float(T)
    n = max(2, int(np.ceil(T / STOP_SAMPLE_S)) + 1)
    t = np.linspace(0.0, T, n)
    tau_t = t / T
    s = speed * T * (1.0 - (1.0 - tau_t) ** 3) / 3.0
    g0 = np.asarray(start_pose, dtype=float)
    poses = g0 @ se3_exp(s[:, None] * V)
    samples = Trajectory(
        t_s=t,
        position=poses[:, :3, 3],
        quaternion=np.array([rotation_to_quaternion(g[:3, :3]) for g in poses]),
        velocity=np.outer(speed * (1.0 - tau_t) ** 2, V),
        controls=_stop_controls(alpha, beta, speed, T, tau_t),
    )
    # the least duration tried is an operating floor: then no control sets it
    floor = T == float(STOP_DURATIONS_S[0])
    binding = "minimum duration" if floor else plant.actuators.names[int(np.argmax(use))]
    return StopSegment(
        V, speed, T, float(s[-1]), poses[-1], samples, binding, check.residual, alpha, beta
    )


def _joined(stop: Trajectory, plan: Trajectory) -> Trajectory:
    """The stop then the plan (its times shifted to start where the stop ends; the
    stop's last sample, at rest at the plan's first pose, dropped for the plan's)."""
    t_end = stop.t_s[-1]
    return Trajectory(
        t_s=np.concatenate([stop.t_s[:-1], plan.t_s + t_end]),
        position=np.vstack([stop.position[:-1], plan.position]),
        quaternion=np.vstack([stop.quaternion[:-1], plan.quaternion]),
        velocity=np.vstack([stop.velocity[:-1], plan.velocity]),
        controls=np.vstack([stop.controls[:-1], plan.controls]),
    )


def replan_kinematic(
    plant: Plant, start_pose: ArrayLike, velocity: ArrayLike | None, goal_pose: ArrayLike,
    limits: Limits, tracking: TrackingOptions | None = None,
) -> KinematicReplan:  # fmt: skip
    """Re-plan a reduced model from ``start_pose`` (4x4, NED) moving at ``velocity``
    (body, m/s and rad/s; ``None`` or zero: at rest) to ``goal_pose`` (:mod:`.kinematic`)."""
    timings: dict[str, float] = {}
    options = tracking or TrackingOptions()
    xi0 = np.zeros(6) if velocity is None else np.asarray(velocity, dtype=float)
    if float(np.linalg.norm(xi0)) <= REST_SPEED:
        plan = plan_motion(plant, start_pose, goal_pose, limits, tracking=options)
        return KinematicReplan(plan.status, plan.reason, None, plan, plan.samples, plan.tracking,
                               plan.tracking_verification, 0.0, plan.unreachable_directions,
                               plan.timings_s)  # fmt: skip
    t0 = time.perf_counter()
    stop = stop_segment(plant, start_pose, xi0)
    timings["stop"] = time.perf_counter() - t0
    if isinstance(stop, str):
        residual = check_candidate(plant, xi0).residual
        return KinematicReplan("unreachable", stop, None, None, None, None, None, residual,
                               timings_s=timings)  # fmt: skip
    plan = plan_motion(plant, stop.end_pose, goal_pose, limits, tracking=options)
    timings.update({f"plan {k}": v for k, v in plan.timings_s.items()})
    reason = (f"to rest in {stop.duration_s:.3g} s over {stop.extent:.3g} (the decoupled "
              f"motion the start is on; {stop.binding} sets its duration), "
              f"then: {plan.reason}")  # fmt: skip
    if not plan.planned:
        return KinematicReplan(plan.status, reason, stop, plan, None, None, None,
                               stop.decoupling_residual, plan.unreachable_directions,
                               timings)  # fmt: skip
    reference = _joined(stop.samples, plan.samples)
    t1 = time.perf_counter()
    still = plant.with_current(np.zeros(3)) if plant.has_current else plant
    try:
        controller = design_tracking(still, reference, options.weights)
    except TrackingDesignError as error:
        return KinematicReplan("unflyable", f"{reason}; no feedback: {error.reason}", stop, plan,
                               reference, None, None, stop.decoupling_residual,
                               plan.unreachable_directions, timings)  # fmt: skip
    tracked = verify_tracking(
        still, controller, np.asarray(goal_pose, dtype=float), options.verification,
        unexpected_current_ned=plant.current_ned,
    )  # fmt: skip
    timings["tracking"] = time.perf_counter() - t1
    status: Status = "planned" if tracked.flown else "unflyable"
    return KinematicReplan(status, f"{reason}; from the given state: {tracked.reason}", stop,
                           plan, reference, controller, tracked, stop.decoupling_residual,
                           plan.unreachable_directions, timings)  # fmt: skip


__all__ = ["KinematicReplan", "StopSegment", "replan_kinematic", "stop_segment"]
