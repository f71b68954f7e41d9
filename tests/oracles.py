"""Independent truths for the tests, written from textbook equations, not from models/.

Kirchhoff's equations of a rigid body in a fluid (paper eqs. 3-4 and 18-21),
with momenta ``(P, Pi) = G (nu, Omega)`` in the body frame:

    P'  = P x Omega + f,        Pi' = Pi x Omega + P x nu + tau,

for any symmetric positive-definite G (a full metric couples P and Pi).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def kirchhoff_momentum_rate(metric: Array, xi: Array, wrench: Array | None = None) -> Array:
    """``d/dt (P, Pi)`` of Kirchhoff's equations under an external body wrench."""
    mom = metric @ xi
    P, Pi = mom[:3], mom[3:]
    nu, om = xi[:3], xi[3:]
    rate = np.concatenate([np.cross(P, om), np.cross(Pi, om) + np.cross(P, nu)])
    return rate if wrench is None else rate + wrench


def kirchhoff_velocity_rate(metric: Array, xi: Array, wrench: Array | None = None) -> Array:
    """``xi'`` from Kirchhoff: ``G^{-1} d/dt (P, Pi)``."""
    return np.linalg.solve(metric, kirchhoff_momentum_rate(metric, xi, wrench))


def paper_eq9_acceleration(diagonal: Array, xi: Array, xi_dot: Array) -> Array:
    """Paper eq. 9 for ``G = diag(m1, m2, m3, j1, j2, j3)``:
    ``(nu' + M^-1 (Omega x M nu), Omega' + J^-1 (Omega x J Omega + nu x M nu))``."""
    M, J = diagonal[:3], diagonal[3:]
    nu, om = xi[:3], xi[3:]
    return np.concatenate(
        [
            xi_dot[:3] + np.cross(om, M * nu) / M,
            xi_dot[3:] + (np.cross(om, J * om) + np.cross(nu, M * nu)) / J,
        ]
    )


def fossen_restoring(
    weight: float, buoyancy: float, r_g: Array, r_b: Array, phi: float, theta: float
) -> Array:
    """The restoring wrench ``-g(eta)`` of Fossen (Handbook of Marine Craft Hydrodynamics,
    2011, eq. 4.6) at roll ``phi`` and pitch ``theta``.  Paper eq. 13 (times G) is the
    same except for the sign of the ``x_G W - x_B B`` term of the pitch moment."""
    sf, cf, st, ct = np.sin(phi), np.cos(phi), np.sin(theta), np.cos(theta)
    xg, yg, zg = r_g
    xb, yb, zb = r_b
    W, B = weight, buoyancy
    return np.array(
        [
            -(W - B) * st,
            (W - B) * ct * sf,
            (W - B) * ct * cf,
            (yg * W - yb * B) * ct * cf - (zg * W - zb * B) * ct * sf,
            -((zg * W - zb * B) * st + (xg * W - xb * B) * ct * cf),
            (xg * W - xb * B) * ct * sf + (yg * W - yb * B) * st,
        ]
    )


def random_spd(rng: np.random.Generator, size: int = 6, condition: float = 50.0) -> Array:
    """A random symmetric positive-definite matrix with eigenvalues in [1, condition]."""
    q, _ = np.linalg.qr(rng.standard_normal((size, size)))
    return (q * rng.uniform(1.0, condition, size)) @ q.T


def fly_closed_loop(
    metric: Array,
    drag: Array,
    fields: Array,
    controller: Any,
    start_pose: Array,
    *,
    current_ned: Array | None = None,
    drift_ned: Array | None = None,
    settle_s: float = 2.0,
    rtol: float = 1e-10,
) -> tuple[Array, Array]:
    """Fly a :class:`tracking.lqr.TrackingController` on Kirchhoff's equations with drag
    (pose as ``(R, b)``, ``R' = R hat(Omega)``, ``b' = R nu + c``), independent of
    ``models.dynamics`` and of the casadi closed loop: the command is the controller's
    numpy law ``clip(u_r - K e)``, DOP853 restarted at every sample and gain time (the
    law kinks or jumps there).  After the reference's end it is the last pose at rest in
    the water, drifting with ``drift_ned`` (the current the plan was made in; the flight's
    own current is ``current_ned``).  Returns the final pose (4x4) and body velocity."""
    from scipy.integrate import solve_ivp
    from scipy.spatial.transform import Rotation

    from models.se3 import hat, se3_from_parts

    c = np.zeros(3) if current_ned is None else np.asarray(current_ned, dtype=float)
    drift = np.zeros(3) if drift_ned is None else np.asarray(drift_ned, dtype=float)

    from tracking.errors import error_state

    def rhs(t: float, x: Array, K: Array) -> Array:
        R = x[3:12].reshape(3, 3)
        xi = x[12:]
        q = Rotation.from_matrix(R).as_quat(scalar_first=True)
        if t <= t_end:
            x_ref, u_ref = controller.reference_at(t)
        else:
            x_ref, u_ref = rest_end.copy(), controller.hold_controls
            x_ref[:3] += drift * (t - t_end)
        e = error_state(np.concatenate([x[:3], q, xi]), x_ref)
        u = np.clip(u_ref - K @ e, -controller.max_controls, controller.max_controls)
        wrench = -drag * xi * np.abs(xi) + metric @ fields @ u
        return np.concatenate(
            [R @ xi[:3] + c, (R @ hat(xi[3:])).ravel(), kirchhoff_velocity_rate(metric, xi, wrench)]
        )

    ref = controller.reference
    t_end = float(ref.t_s[-1])
    rest_end = np.concatenate([ref.states[-1, :7], np.zeros(6)])
    cuts = np.union1d(np.append(ref.t_s, ref.t_s[-1] + settle_s), controller.t_s)
    x = np.concatenate([start_pose[:3, 3], start_pose[:3, :3].ravel(), np.zeros(6)])
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        K = controller.gains[int(controller.gain_index(a))]  # the gain that holds on [a, b)
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=rtol, atol=rtol, args=(K,))
        x = sol.y[:, -1]
    return se3_from_parts(x[3:12].reshape(3, 3), x[:3]), x[12:]
