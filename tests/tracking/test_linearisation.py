"""The error-state linearisation against central finite differences of the simulator's
dynamics function, and the ZOH discretisation against scipy's matrix exponential."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from models.actuators import coordinate_inputs, torpedo_inputs
from models.plant import Plant
from models.vehicle import remus100_paper, remus100_righting
from tracking.errors import error_state, state_from_error
from tracking.linearisation import error_jacobians, zero_order_hold, zero_order_hold_numpy


def _plants() -> list[Plant]:
    paper, righting = remus100_paper(), remus100_righting()
    return [
        Plant(paper, coordinate_inputs(paper, (1, 2, 3, 4, 5, 6))),
        Plant(paper, torpedo_inputs(paper, "torpedo-surge-rudder")),
        Plant(righting, torpedo_inputs(righting, "torpedo-surge-pitch-yaw"), "ideal"),
    ]


def _moving_state(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    xi = np.concatenate([[1.5], rng.normal(scale=0.2, size=2), rng.normal(scale=0.2, size=3)])
    return np.concatenate([rng.normal(scale=5, size=3), q, xi])


def _error_rate(
    plant: Plant, x_ref: np.ndarray, u_ref: np.ndarray, e: np.ndarray, du: np.ndarray
) -> np.ndarray:
    """d/dt of the error of the state ``state_from_error(x_ref, e)`` flown with ``u_ref +
    du`` against the reference flown with ``u_ref``, by a central difference in time of
    both motions (the simulator's right-hand side, a step of 1e-6 s)."""
    f = plant.dynamics.state_derivative
    x = state_from_error(x_ref, e)
    dt = 1e-6
    xdot, rdot = f(x, u_ref + du), f(x_ref, u_ref)
    ahead = error_state(x + dt * xdot, x_ref + dt * rdot)
    behind = error_state(x - dt * xdot, x_ref - dt * rdot)
    return (ahead - behind) / (2 * dt)


@pytest.mark.parametrize("k", range(3))
def test_error_jacobians_match_central_differences(k: int) -> None:
    plant = _plants()[k]
    rng = np.random.default_rng(k)
    m = plant.actuators.size
    for _ in range(3):
        x_ref, u_ref = _moving_state(rng), rng.normal(size=m)
        A, B = error_jacobians(plant.dynamics, x_ref[None, :], u_ref[None, :])
        eps = 1e-4
        A_fd = np.empty((12, 12))
        for j in range(12):
            d = np.zeros(12)
            d[j] = eps
            A_fd[:, j] = (
                _error_rate(plant, x_ref, u_ref, d, np.zeros(m))
                - _error_rate(plant, x_ref, u_ref, -d, np.zeros(m))
            ) / (2 * eps)
        B_fd = np.empty((12, m))
        for j in range(m):
            d = np.zeros(m)
            d[j] = eps
            B_fd[:, j] = (
                _error_rate(plant, x_ref, u_ref, np.zeros(12), d)
                - _error_rate(plant, x_ref, u_ref, np.zeros(12), -d)
            ) / (2 * eps)
        # differences of differences: the truncation error is about eps^2 times the third
        # derivatives, the rounding 1e-16 / (dt eps); measured agreement 1e-6 of the scale
        scale = max(1.0, float(np.abs(A).max()))
        np.testing.assert_allclose(A[0], A_fd, atol=1e-5 * scale)
        np.testing.assert_allclose(B[0], B_fd, atol=1e-5 * max(1.0, float(np.abs(B).max())))


def test_error_state_round_trip() -> None:
    rng = np.random.default_rng(4)
    for _ in range(20):
        x_ref = _moving_state(rng)
        e = rng.normal(scale=0.3, size=12)
        np.testing.assert_allclose(error_state(state_from_error(x_ref, e), x_ref), e, atol=1e-12)


def test_zero_order_hold_is_the_matrix_exponential() -> None:
    rng = np.random.default_rng(5)
    A = rng.normal(scale=3.0, size=(7, 12, 12))
    B = rng.normal(size=(7, 12, 2))
    h = np.array([1e-9, 0.01, 0.05, 0.1, 0.5, 1.0, 2.0])
    Phi, Gamma = zero_order_hold(A, B, h)
    # the compiled kernel (each step its own scaling) and the batched numpy form (one
    # scaling for all): the same polynomial, to rounding (measured at most 9.5e-14 of
    # the largest entry of Phi, 2.7e-14 of Gamma's); bound 1e-12, about 10x
    Phi_np, Gamma_np = zero_order_hold_numpy(A, B, h)
    for k in range(len(h)):
        np.testing.assert_allclose(Phi[k], Phi_np[k], rtol=0, atol=1e-12 * np.abs(Phi_np[k]).max())
        np.testing.assert_allclose(
            Gamma[k], Gamma_np[k], rtol=0, atol=1e-12 * np.abs(Gamma_np[k]).max()
        )
    for k in range(len(h)):
        M = np.zeros((14, 14))
        M[:12, :12], M[:12, 12:] = A[k], B[k]
        E = expm(M * h[k])
        # the scaled Taylor polynomial is exact to rounding (squared s times: grows with it)
        np.testing.assert_allclose(Phi[k], E[:12, :12], rtol=1e-9, atol=1e-9 * np.abs(E).max())
        np.testing.assert_allclose(Gamma[k], E[:12, 12:], rtol=1e-9, atol=1e-9 * np.abs(E).max())
