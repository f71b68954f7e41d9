"""Property tests of SE(3): group axioms, exp/log, adjoint, bracket, attitude conversions.

Seeded random samples; tolerances are stated per test (double precision, ~1e-12
for compositions of a few matrices of unit size)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from models import se3

TOL = 1e-12
vectors6 = st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6).map(np.array)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    xi = rng.uniform(-2, 2, 6)
    xi[3:] *= 1.4 / max(np.linalg.norm(xi[3:]), 1.0)  # keep the angle below pi
    return se3.se3_exp(xi)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(7)


def test_hat_vee_round_trip_and_cross_product(rng: np.random.Generator) -> None:
    a, b = rng.standard_normal(3), rng.standard_normal(3)
    assert np.allclose(se3.hat(a) @ b, np.cross(a, b), atol=TOL)
    assert np.array_equal(se3.vee(se3.hat(a)), a)  # vee picks the entries hat placed
    xi = rng.standard_normal(6)
    assert np.array_equal(se3.se3_vee(se3.se3_hat(xi)), xi)


def test_group_axioms(rng: np.random.Generator) -> None:
    for _ in range(20):
        g1, g2, g3 = (random_pose(rng) for _ in range(3))
        lhs = se3.se3_compose(se3.se3_compose(g1, g2), g3)
        rhs = se3.se3_compose(g1, se3.se3_compose(g2, g3))
        assert np.allclose(lhs, rhs, atol=1e-11)
        assert np.allclose(se3.se3_compose(g1, se3.se3_inverse(g1)), np.eye(4), atol=TOL)
        assert np.array_equal(se3.se3_compose(np.eye(4), g1), g1)  # 1 x + 0 y is x exactly
        R = g1[:3, :3]
        assert np.allclose(R.T @ R, np.eye(3), atol=TOL) and np.linalg.det(R) > 0


@settings(max_examples=200, deadline=None)
@given(vectors6)
def test_exp_log_round_trip(xi: np.ndarray) -> None:
    # principal branch: rotation angle below pi
    if np.linalg.norm(xi[3:]) >= np.pi - 1e-3:
        xi = xi.copy()
        xi[3:] *= (np.pi - 0.1) / np.linalg.norm(xi[3:])
    g = se3.se3_exp(xi)
    assert np.allclose(se3.se3_log(g), xi, atol=1e-9)


def test_exp_matches_matrix_exponential(rng: np.random.Generator) -> None:
    from scipy.linalg import expm

    for scale in (1e-7, 1e-3, 0.5, 2.0):
        xi = scale * rng.standard_normal(6)
        assert np.allclose(se3.se3_exp(xi), expm(se3.se3_hat(xi)), atol=1e-13)


def test_exp_is_the_flow_of_a_constant_body_velocity(rng: np.random.Generator) -> None:
    xi = rng.standard_normal(6)
    t, h = 0.7, 1e-6
    derivative = (se3.se3_exp((t + h) * xi) - se3.se3_exp((t - h) * xi)) / (2 * h)
    assert np.allclose(derivative, se3.se3_exp(t * xi) @ se3.se3_hat(xi), atol=1e-8)


def test_adjoint_is_a_homomorphism_and_conjugation(rng: np.random.Generator) -> None:
    for _ in range(20):
        g1, g2 = random_pose(rng), random_pose(rng)
        xi = rng.standard_normal(6)
        ad12 = se3.se3_adjoint(se3.se3_compose(g1, g2))
        assert np.allclose(ad12, se3.se3_adjoint(g1) @ se3.se3_adjoint(g2), atol=1e-11)
        conj = se3.se3_vee(g1 @ se3.se3_hat(xi) @ se3.se3_inverse(g1))
        assert np.allclose(se3.se3_adjoint(g1) @ xi, conj, atol=1e-11)


def test_bracket_is_the_matrix_commutator_and_ad(rng: np.random.Generator) -> None:
    a, b = rng.standard_normal(6), rng.standard_normal(6)
    A, B = se3.se3_hat(a), se3.se3_hat(b)
    assert np.allclose(se3.lie_bracket(a, b), se3.se3_vee(A @ B - B @ A), atol=TOL)
    assert np.allclose(se3.ad_matrix(a) @ b, se3.lie_bracket(a, b), atol=TOL)
    # paper eq. 31 written out
    n1, o1, n2, o2 = a[:3], a[3:], b[:3], b[3:]
    eq31 = np.concatenate([np.cross(o1, n2) - np.cross(o2, n1), np.cross(o1, o2)])
    assert np.allclose(se3.lie_bracket(a, b), eq31, atol=TOL)


def test_quaternion_rotation_euler_round_trips(rng: np.random.Generator) -> None:
    for _ in range(50):
        q = se3.normalize_quaternion(rng.standard_normal(4))
        R = se3.quaternion_to_rotation(q)
        q2 = se3.rotation_to_quaternion(R)
        assert np.allclose(q2, q if q[0] >= 0 else -q, atol=1e-12)
        phi, theta, psi = se3.rotation_to_euler_zyx(R)
        assert np.allclose(se3.euler_zyx_to_rotation(phi, theta, psi), R, atol=1e-12)


def test_euler_zyx_convention() -> None:
    # R = Rz(psi) Ry(theta) Rx(phi): a yaw of +90 deg turns body x (forward) to NED east
    R = se3.euler_zyx_to_rotation(0.0, 0.0, np.pi / 2)
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # a pitch of +90 deg (nose up) turns body x to NED up, i.e. -z
    R = se3.euler_zyx_to_rotation(0.0, np.pi / 2, 0.0)
    assert np.allclose(R @ [1, 0, 0], [0, 0, -1], atol=1e-15)


def test_normalize_quaternion_refuses_zero() -> None:
    with pytest.raises(ValueError, match="zero"):
        se3.normalize_quaternion([0, 0, 0, 0])
    with pytest.raises(ValueError, match="unit norm"):
        se3.quaternion_to_rotation([2.0, 0, 0, 0])


def test_so3_exp_and_log_agree_with_scipy_including_near_pi(rng: np.random.Generator) -> None:
    # scipy's Rotation is the independent reference; angles span 0, tiny, generic and pi
    from scipy.spatial.transform import Rotation

    axes = rng.standard_normal((200, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [[0.0, 1e-9, 1e-5], rng.uniform(0, np.pi, 187), np.pi - np.logspace(-12, -1, 10)]
    )
    vectors = axes * angles[:, None]
    ours = se3.so3_exp(vectors)
    assert np.allclose(ours, Rotation.from_rotvec(vectors).as_matrix(), atol=1e-14)
    logs = se3.so3_log(ours)
    ref = Rotation.from_matrix(ours).as_rotvec()
    assert np.allclose(logs, ref, atol=1e-9)  # near pi the angle is ill-conditioned
    for k in range(0, 200, 17):  # single matrices take the same path as stacks
        assert np.allclose(se3.so3_log(ours[k]), logs[k], atol=1e-12)
    assert np.allclose(se3.so3_exp(logs), ours, atol=1e-12)


def _expm_se3(xi: np.ndarray) -> np.ndarray:
    # an independent exponential: scipy's Pade expm of the 4x4 matrix se3_hat(xi)
    from scipy.linalg import expm

    return np.asarray(expm(se3.se3_hat(xi)))


@pytest.mark.parametrize("angle", [0.0, 3e-5, 9.9e-5, 1.01e-4, 3e-4, 0.7, 2.9])
def test_exp_and_log_on_both_sides_of_the_series_threshold(angle: float) -> None:
    # below 1e-4 rad the Rodrigues coefficients are series: against scipy's expm and
    # rotations and the round trip, with a long translation (1000 m) that magnifies any
    # error of a coefficient; measured 2.3e-13 m (expm, round trip) and 4.4e-16 (the
    # rotation), bounds about 10x
    rng = np.random.default_rng(int(angle * 1e6) + 3)
    axis = rng.normal(size=3)
    nu = rng.normal(size=3)
    xi = np.concatenate([1000.0 * nu / np.linalg.norm(nu), angle * axis / np.linalg.norm(axis)])
    g = se3.se3_exp(xi)
    np.testing.assert_allclose(g, _expm_se3(xi), rtol=0, atol=3e-12)
    from scipy.spatial.transform import Rotation

    np.testing.assert_allclose(
        g[:3, :3], Rotation.from_rotvec(xi[3:]).as_matrix(), rtol=0, atol=4e-15
    )
    np.testing.assert_allclose(se3.se3_log(g), xi, rtol=0, atol=3e-12)


@pytest.mark.parametrize("angle", [0.0, 5e-5, 2e-4, 1.0, 3.0, 6.0])
def test_left_jacobian_is_the_mean_rotation_and_its_inverse_inverts_it(angle: float) -> None:
    # V(w) = int_0^1 exp(s hat(w)) ds (the translation of exp along a unit nu), by
    # Gauss-Legendre quadrature of scipy's rotations; and V^-1 V = I (|w| < 2 pi):
    # measured 2.6e-15 and 1.4e-15, bounds about 10x
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(int(angle * 1e5) + 1)
    axis = rng.normal(size=3)
    w = angle * axis / np.linalg.norm(axis)
    s, weights = np.polynomial.legendre.leggauss(30)
    s, weights = 0.5 * (s + 1.0), 0.5 * weights
    mean = np.einsum("k,kij->ij", weights, Rotation.from_rotvec(s[:, None] * w).as_matrix())
    V = se3.so3_left_jacobian(w)
    np.testing.assert_allclose(V, mean, rtol=0, atol=3e-14)
    np.testing.assert_allclose(se3.so3_left_jacobian_inverse(w) @ V, np.eye(3), atol=1.5e-14)


def test_log_near_pi_keeps_the_axis_sign_and_small_angles_their_accuracy() -> None:
    # the axis from the symmetric part near pi (cos < -0.99), with the skew part's sign;
    # away from pi (and at small angles, where the symmetric part loses its accuracy)
    # the skew part: both against scipy's rotation vectors (measured 1.5e-16 of the
    # angle, or of 1e-3 rad below it; bound 1.5e-15)
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(21)
    for angle in (1e-7, 9e-5, 1e-3, 0.5, 2.9, 3.0, 3.1, np.pi - 1e-4):
        axis = rng.normal(size=3)
        w = angle * axis / np.linalg.norm(axis)
        R = Rotation.from_rotvec(w).as_matrix()
        np.testing.assert_allclose(se3.so3_log(R), w, rtol=0, atol=1.5e-15 * max(angle, 1e-3))


def test_distance_is_the_position_gap_and_the_relative_angle() -> None:
    # se3_distance: |p1 - p2| (m) and the angle of R1^T R2 (rad), both from scratch
    rng = np.random.default_rng(22)
    from scipy.spatial.transform import Rotation

    for _ in range(10):
        r1, r2 = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        p1, p2 = rng.normal(size=3) * 10, rng.normal(size=3) * 10
        g1 = se3.se3_from_parts(r1.as_matrix(), p1)
        g2 = se3.se3_from_parts(r2.as_matrix(), p2)
        dp, da = se3.se3_distance(g1, g2)
        assert dp == pytest.approx(float(np.sqrt(np.sum((p1 - p2) ** 2))), rel=1e-14)
        assert da == pytest.approx((r1.inv() * r2).magnitude(), abs=1e-12)


def test_a_quaternion_off_unit_norm_by_more_than_1e_6_is_refused() -> None:
    # quaternion_to_rotation's documented tolerance: unit norm to 1e-6
    q = np.array([1.0, 0.0, 0.0, 0.0])
    se3.quaternion_to_rotation(q * (1 + 0.9e-6))
    with pytest.raises(ValueError, match="unit norm"):
        se3.quaternion_to_rotation(q * (1 + 1.5e-6))


def test_inverse_of_a_stack_is_each_pose_s_inverse(rng: np.random.Generator) -> None:
    # se3_inverse takes stacks of poses (..., 4, 4): each is the matrix inverse
    stack = np.array([random_pose(rng) for _ in range(3)])
    inverses = se3.se3_inverse(stack)
    for g, g_inv in zip(stack, inverses, strict=True):
        np.testing.assert_allclose(g_inv, np.linalg.inv(g), rtol=0, atol=1e-13)


def _left_jacobian_by_series(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # the left Jacobian from its definition, V = sum_k hat(w)^k / (k + 1)!, and its
    # inverse, in 40-digit arithmetic (mpmath): independent of the code's closed forms
    # and of its series alike
    import mpmath as mp

    with mp.workdps(40):
        x, y, z = (mp.mpf(float(c)) for c in w)
        W = mp.matrix([[0, -z, y], [z, 0, -x], [-y, x, 0]])
        V, term, k = mp.zeros(3, 3), mp.eye(3), 0
        while True:
            step = term / mp.factorial(k + 1)
            V += step
            if mp.mnorm(step, 1) < mp.mpf(10) ** -38:
                break
            term, k = term * W, k + 1
        inverse = mp.inverse(V)
        return (
            np.array(V.tolist(), dtype=float),
            np.array(inverse.tolist(), dtype=float),
        )


@pytest.mark.parametrize(
    ("angle", "rtol"),
    [
        # the series side of the 1e-4 rad threshold: measured 2.2e-16 (bound 10x)
        (3e-5, 2e-15),
        (9.9e-5, 2e-15),
        # the closed forms, where (t - sin t) / t^3 and 1 - (t/2) cot(t/2) cancel:
        # measured 7.5e-15 at 0.3 rad, 6.7e-16 at 5 rad (bound 10x the larger)
        (0.3, 8e-14),
        (5.0, 8e-14),
    ],
)
def test_left_jacobian_s_quadratic_coefficient_to_full_precision(angle: float, rtol: float) -> None:
    # with the axis in the x-y plane (w_z = 0), the (0, 1) entry of
    # V = I + a hat(w) + c hat(w)^2 is c w_x w_y alone (hat(w)'s own (0, 1) entry is
    # -w_z = 0), and of V^-1 = I - hat(w) / 2 + c' hat(w)^2 it is c' w_x w_y: each
    # entry, compared relatively, resolves the coefficient of hat(w)^2 to rounding.
    # A general axis hides it under the linear term (1e-4 of the entry below the
    # threshold), and the round trips see it only through a term below 1e-8 of the
    # translation: the series' t^2 terms were changed (sign, factor 2, t^3, 2t) in the
    # mutation run without any test failing
    w = angle * np.array([np.cos(0.7), np.sin(0.7), 0.0])
    V, V_inverse = _left_jacobian_by_series(w)
    np.testing.assert_allclose(se3.so3_left_jacobian(w), V, rtol=rtol, atol=0)
    np.testing.assert_allclose(se3.so3_left_jacobian_inverse(w), V_inverse, rtol=rtol, atol=0)


def test_log_takes_the_skew_part_at_moderate_angles(rng: np.random.Generator) -> None:
    # just above 0.14 rad (cos = 0.99, the mirror of the near-pi switch) the skew part
    # 2 sin(theta) u gives the axis to rounding, while the symmetric part
    # (1 - cos theta) u u^T has lost a factor 1 / (1 - cos theta) ~ 100 of it: against
    # the rotation vector that made R (scipy), measured at most 4.2e-16 of the angle
    # over 300 axes at 0.145 to 1 rad; bound 1.5e-15 (the symmetric part's median is
    # 1.1e-15 to 2.4e-15 at 0.145 to 0.2 rad, its maximum 6e-15 to 7e-15)
    from scipy.spatial.transform import Rotation

    for angle in (0.145, 0.2):
        axes = rng.normal(size=(40, 3))
        w = angle * axes / np.linalg.norm(axes, axis=1, keepdims=True)
        R = Rotation.from_rotvec(w).as_matrix()
        np.testing.assert_allclose(se3.so3_log(R), w, rtol=0, atol=1.5e-15 * angle)
