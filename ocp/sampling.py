"""A collocation point as trajectories: the grid (the solver's nodes) and the dense
trajectory (the collocation polynomials sampled)."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from models.trajectory import Trajectory
from ocp.guess import InitialGuess
from ocp.scheme import CollocationScheme

Array = NDArray[np.float64]


# Components of a refined trajectory that stay within this of zero (velocities,
# quaternion parts) or of their start (depth) over the whole motion are rounding of an
# exact symmetry (a planar turn keeps depth, roll and pitch); they are set to it
_ROUNDOFF = 1e-10


def snap_rounding(x: Array) -> Array:
    """States ``(N, 13)`` with rounding-level departures from an exact symmetry removed.

    Why: a planar manoeuvre of a torpedo steered by surge and rudder is open-loop
    unstable out of its plane (the Munk moment pitches it at speed) and no input acts
    there.  The solver's solution leaves 1e-15 of depth, pitch and heave in it, which a
    simulation amplifies by ``exp(1.5 / s)``: 12 m off after a 30 m turn-around.
    Exactly planar, the full dynamics stay planar (the equations are symmetric)."""
    out = np.array(x, dtype=float)
    for j in range(out.shape[1]):
        column = out[:, j]
        if j in (0, 1, 2):  # positions: constant to rounding
            if np.ptp(column) < _ROUNDOFF * max(1.0, float(np.abs(column).max())):
                out[:, j] = column[0]
        elif np.abs(column).max() < _ROUNDOFF:
            out[:, j] = 0.0
    q = out[:, 3:7]
    out[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return out


def grid_trajectory(point: InitialGuess) -> Trajectory:
    """The grid states and the controls (the last repeated at the end)."""
    N = len(point.controls)
    t = np.linspace(0.0, point.horizon_s, N + 1)
    x = snap_rounding(point.states)
    controls = np.vstack([point.controls, point.controls[-1:]])
    return Trajectory(t, x[:, 0:3].copy(), x[:, 3:7].copy(), x[:, 7:13].copy(), controls)


def dense_trajectory(point: InitialGuess, scheme: CollocationScheme, dt_s: float) -> Trajectory:
    """The collocation polynomials sampled every ``dt_s`` (and at the end)."""
    N = len(point.controls)
    T = point.horizon_s
    h = T / N
    count = max(int(math.ceil(T / dt_s)), N) + 1
    t = np.linspace(0.0, T, count)
    k = np.minimum((t / h).astype(int), N - 1)
    tau = t / h - k
    basis = scheme.basis_at(tau)  # (count, d+1)
    values = np.stack(
        [np.vstack([point.states[i], point.collocation_states[i]]) for i in range(N)]
    )  # (N, d+1, 13)
    x = np.einsum("kr,krn->kn", basis, values[k])
    x[-1] = point.states[-1]
    x = snap_rounding(x)
    return Trajectory(t, x[:, 0:3], x[:, 3:7], x[:, 7:13], point.controls[k])


__all__ = ["dense_trajectory", "grid_trajectory", "snap_rounding"]
