"""Open-loop controls as exact piecewise polynomials, against direct evaluation and the
paper's eq. 43."""

from __future__ import annotations

import numpy as np
import pytest

from models.actuators import from_fields, torpedo_inputs
from models.connection import connection_with_drag
from models.vehicle import remus100_paper
from planning.controls import (
    PiecewisePolynomial,
    sample_times,
    segment_control_coefficients,
    segment_control_factors,
    segment_control_factors_batch,
)
from planning.timescaling import scaling


@pytest.mark.parametrize("profile", ["cubic", "quintic"])
def test_coefficients_reproduce_thm_13_5(profile: str) -> None:
    alpha = np.array([1.5, -0.3])
    beta = np.array([0.2, 0.7])
    T = 12.0
    c = segment_control_coefficients(profile, alpha, beta, T)  # type: ignore[arg-type]
    assert c.shape == (2, 5 if profile == "cubic" else 9)
    t = np.linspace(0.0, T, 101)
    _, ds, dds = scaling(profile, T, t)  # type: ignore[arg-type]
    direct = dds[:, None] * alpha[None, :] + ds[:, None] ** 2 * beta[None, :]
    poly = np.stack([np.polynomial.polynomial.polyval(t, c[a]) for a in range(2)], axis=1)
    np.testing.assert_allclose(poly, direct, rtol=1e-10, atol=1e-13)


def test_piecewise_polynomial_is_zero_outside_and_local_inside() -> None:
    pp = PiecewisePolynomial(
        breakpoints=np.array([0.0, 2.0, 5.0]),
        coefficients=(np.array([[1.0, 1.0]]), np.array([[0.0, 0.0, 1.0]])),
        size=1,
    )
    t = np.array([-1.0, 0.0, 1.0, 2.0, 3.0, 5.0, 6.0])
    np.testing.assert_allclose(pp(t)[:, 0], [0.0, 1.0, 2.0, 0.0, 1.0, 9.0, 0.0])
    assert pp.scalar(1.0).shape == (1,)
    for t_k in t:  # Horner's rule agrees with the vectorised evaluation
        np.testing.assert_allclose(pp.scalar(t_k), pp(t_k), rtol=1e-15, atol=0)


def test_sample_times_include_breakpoints_and_end() -> None:
    t = sample_times(10.0, 3.0, [0.0, 4.5, 10.0])
    np.testing.assert_allclose(t, [0.0, 3.0, 4.5, 6.0, 9.0, 10.0])


def test_paper_eq_43_first_leg_reproduced() -> None:
    # Paper eq. 43, t in [0, 6250): u1 = 6/11920928955 (0.0005 t^4 - 0.59 t^3 + 18281 t^2
    # - 30693 t + 95916748), a 10 km pure surge in 6250 s (cubic).  The paper rounds its
    # coefficients to two or three digits (0.0005 to one), hence the tolerances.
    vehicle = remus100_paper()
    actuators = torpedo_inputs(vehicle, "torpedo-surge-rudder")
    xi = np.array([10_000.0, 0, 0, 0, 0, 0])
    alpha, beta, residual = segment_control_factors(vehicle, actuators.fields, True, xi)
    assert residual < 1e-14
    c = segment_control_coefficients("cubic", alpha, beta, 6250.0)
    paper = 6 / 11920928955 * np.array([95916748, -30693, 18281, -0.59, 0.0005])
    np.testing.assert_allclose(c[0, :3], paper[:3], rtol=2e-3)
    np.testing.assert_allclose(c[0, 4], paper[4], rtol=0.1)
    # The drag part D1 (s' L)^2 = D1 36 L^2 / T^2 (tau^2 - 2 tau^3 + tau^4) fixes the
    # t^3 coefficient at -2/T times the t^2 one: -5.85, not the paper's printed -0.59
    # (a factor of ten off; its t^2 and t^4 terms agree with first principles).
    assert c[0, 3] == pytest.approx(-2.0 / 6250.0 * c[0, 2], rel=1e-12)
    assert c[0, 3] / paper[3] == pytest.approx(9.9, rel=0.01)
    assert np.all(c[1] == 0.0)  # no rudder on a straight transect (eq. 44)
    # the constant term is m1 * 6 L / T^2 (N): what accelerates the vehicle from rest
    assert c[0, 0] == pytest.approx(31.43 * 6 * 1e4 / 6250.0**2, rel=1e-12)


@pytest.mark.parametrize("drag", [False, True])
def test_batched_control_factors_solve_y_alpha_and_y_beta(drag: bool) -> None:
    """Each row of the batch against the connection of models.connection: ``Y alpha = xi``
    and ``Y beta = nabla~_xi xi`` (to 1e-12 relative) for fields in span Y, and the
    residual is the part of ``nabla~_xi xi`` outside span Y."""
    vehicle = remus100_paper()
    rng = np.random.default_rng(2)
    Y = rng.standard_normal((6, 6))
    actuators = from_fields(Y, names=[f"u{k}" for k in range(6)])
    xis = rng.standard_normal((7, 6))
    alpha, beta, residual = segment_control_factors_batch(vehicle, actuators.fields, drag, xis)
    for n, xi in enumerate(xis):
        acc = connection_with_drag(vehicle.metric, vehicle.drag if drag else None, xi)
        np.testing.assert_allclose(Y @ alpha[n], xi, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(Y @ beta[n], acc, rtol=1e-12, atol=1e-12 * np.abs(acc).max())
        assert residual[n] < 1e-12  # six independent fields span everything
    # two fields: the residual is the relative least-squares miss
    two = Y[:, :2]
    _, beta2, residual2 = segment_control_factors_batch(vehicle, two, drag, xis)
    for n, xi in enumerate(xis):
        acc = connection_with_drag(vehicle.metric, vehicle.drag if drag else None, xi)
        best, *_ = np.linalg.lstsq(two, acc, rcond=None)
        np.testing.assert_allclose(beta2[n], best, rtol=1e-10, atol=1e-12 * np.abs(acc).max())
        miss = np.linalg.norm(two @ best - acc) / np.linalg.norm(acc)
        assert residual2[n] == pytest.approx(miss, rel=1e-9)
