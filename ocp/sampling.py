"""A collocation point as trajectories: the grid (the solver's nodes) and the dense
trajectory (the collocation polynomials sampled)."""

from __future__ import annotations

import math

import numpy as np

from models.trajectory import Trajectory
from ocp.guess import InitialGuess
from ocp.scheme import CollocationScheme


def grid_trajectory(point: InitialGuess) -> Trajectory:
    """The grid states and the controls (the last repeated at the end)."""
    N = len(point.controls)
    t = np.linspace(0.0, point.horizon_s, N + 1)
    x = point.states
    controls = np.vstack([point.controls, point.controls[-1:]])
    q = x[:, 3:7] / np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    return Trajectory(t, x[:, 0:3].copy(), q, x[:, 7:13].copy(), controls)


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
    q = x[:, 3:7] / np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    return Trajectory(t, x[:, 0:3], q, x[:, 7:13], point.controls[k])


__all__ = ["dense_trajectory", "grid_trajectory"]
