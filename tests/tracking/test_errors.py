"""The numpy error state against scipy's ``Rotation`` (an independent implementation of
the same formulas): ``e = [R_r^T (p - p_r), log(R_r^T R), nu - nu_r, Omega - Omega_r]``."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from tracking.errors import error_state, state_from_error


def scipy_error_state(x: np.ndarray, x_ref: np.ndarray) -> np.ndarray:
    R_ref = Rotation.from_quat(x_ref[:, 3:7], scalar_first=True)
    R = Rotation.from_quat(x[:, 3:7], scalar_first=True)
    e = np.empty((len(x), 12))
    e[:, 0:3] = R_ref.inv().apply(x[:, 0:3] - x_ref[:, 0:3])
    e[:, 3:6] = (R_ref.inv() * R).as_rotvec()
    e[:, 6:12] = x[:, 7:13] - x_ref[:, 7:13]
    return e


def _states(rng: np.random.Generator, n: int) -> np.ndarray:
    x = rng.normal(size=(n, 13)) * 10.0
    x[:, 3:7] *= rng.uniform(0.1, 10.0, size=(n, 1))  # quaternions not normalised
    return x


def test_agrees_with_scipy_on_random_states() -> None:
    rng = np.random.default_rng(7)
    x, r = _states(rng, 500), _states(rng, 500)
    np.testing.assert_allclose(error_state(x, r), scipy_error_state(x, r), rtol=0, atol=1e-12)


def test_agrees_near_zero_and_near_pi_and_for_either_sign_of_q() -> None:
    rng = np.random.default_rng(8)
    r = _states(rng, 6)
    axes = rng.normal(size=(6, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    for angle in (0.0, 1e-12, 1e-9, 1e-6, 0.3, np.pi - 1e-6, np.pi - 1e-12):
        turn = Rotation.from_rotvec(axes * angle)
        q = (Rotation.from_quat(r[:, 3:7], scalar_first=True) * turn).as_quat(scalar_first=True)
        for sign in (1.0, -1.0):
            x = r.copy()
            x[:, 3:7] = sign * q
            mine, theirs = error_state(x, r), scipy_error_state(x, r)
            if angle < np.pi - 1e-3:
                np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-12)
                np.testing.assert_allclose(mine[:, 3:6], axes * angle, rtol=0, atol=1e-12)
            else:
                # at pi the axis's sign is arbitrary: the rotation and the angle agree
                angles = np.linalg.norm(mine[:, 3:6], axis=1)
                np.testing.assert_allclose(angles, angle, rtol=0, atol=1e-9)
                same = (
                    Rotation.from_rotvec(mine[:, 3:6]) * Rotation.from_rotvec(theirs[:, 3:6]).inv()
                )
                np.testing.assert_allclose(same.magnitude(), 0.0, atol=1e-9)


def test_shapes_broadcast_and_state_from_error_inverts() -> None:
    rng = np.random.default_rng(9)
    r = _states(rng, 5)
    x = _states(rng, 1)[0]
    assert error_state(x, r[0]).shape == (12,)
    np.testing.assert_allclose(
        error_state(x, r), scipy_error_state(np.repeat(x[None], 5, axis=0), r), atol=1e-12
    )
    e = rng.normal(size=12) * 0.5
    back = error_state(state_from_error(r[0], e), r[0])
    np.testing.assert_allclose(back, e, atol=1e-12)


def test_the_symbolic_error_state_is_the_numpy_one() -> None:
    # the closed loop's feedback evaluates error_state_casadi: on random states (the
    # quaternions not normalised, either sign, attitude errors up to near pi) it gives
    # what the numpy form (itself checked against scipy above) gives
    import casadi as ca

    from tracking.errors import error_state_casadi

    x, r = ca.SX.sym("x", 13), ca.SX.sym("r", 13)
    f = ca.Function("e", [x, r], [error_state_casadi(x, r)])
    rng = np.random.default_rng(12)
    xs, rs = _states(rng, 200), _states(rng, 200)
    xs[::2, 3:7] *= -1.0
    mine = np.array([np.asarray(f(a, b)).ravel() for a, b in zip(xs, rs, strict=True)])
    np.testing.assert_allclose(mine, error_state(xs, rs), rtol=0, atol=1e-12)
    # and at zero error, where the rotation vector's ratio is its limit 1 / w, not 0 / 0
    np.testing.assert_allclose(np.asarray(f(rs[0], rs[0])).ravel(), 0.0, atol=1e-15)


def test_state_from_error_builds_the_state_scipy_builds() -> None:
    # p = p_r + R_r e_p, R = R_r exp(e_R) (its quaternion in the reference's hemisphere),
    # xi = xi_r + e_xi: a 13-state, built independently with scipy
    rng = np.random.default_rng(13)
    for k in range(20):
        r = _states(rng, 1)[0]
        r[3:7] /= np.linalg.norm(r[3:7])
        e = rng.normal(size=12) * np.array([3, 3, 3, 0.9, 0.9, 0.9, 1, 1, 1, 1, 1, 1])
        x = state_from_error(r, e)
        assert x.shape == (13,)
        R_ref = Rotation.from_quat(r[3:7], scalar_first=True)
        np.testing.assert_allclose(x[0:3], r[0:3] + R_ref.apply(e[0:3]), rtol=0, atol=1e-12)
        q = (R_ref * Rotation.from_rotvec(e[3:6])).as_quat(scalar_first=True)
        q = q if q @ r[3:7] >= 0 else -q
        np.testing.assert_allclose(x[3:7], q, rtol=0, atol=1e-14)
        assert x[3:7] @ r[3:7] >= 0, k
        np.testing.assert_allclose(x[7:13], r[7:13] + e[6:12], rtol=0, atol=1e-14)


def test_state_from_error_keeps_the_reference_hemisphere_past_pi() -> None:
    # beyond pi the rotation vector is outside the inverse's domain, but the quaternion
    # still lies in the reference's hemisphere (q . q_r >= 0), as the code says: scipy's
    # product alone gives the other one there (measured: q . q_r = cos(angle / 2) < 0)
    rng = np.random.default_rng(14)
    for _ in range(10):
        r = _states(rng, 1)[0]
        r[3:7] /= np.linalg.norm(r[3:7])
        axis = rng.normal(size=3)
        e = np.zeros(12)
        e[3:6] = 4.0 * axis / np.linalg.norm(axis)  # 4 rad
        x = state_from_error(r, e)
        assert x[3:7] @ r[3:7] > 0.0
        expected = Rotation.from_quat(r[3:7], scalar_first=True) * Rotation.from_rotvec(e[3:6])
        same = Rotation.from_quat(x[3:7], scalar_first=True) * expected.inv()
        assert same.magnitude() < 1e-12


def test_the_symbolic_rotation_vector_of_the_identity_is_zero() -> None:
    # at v = 0 the ratio angle / |v| is its limit 2 / w (not 0 / 0): for the identity
    # and a scaled identity, exactly zero
    import casadi as ca

    from tracking.errors import rotation_vector_casadi

    q = ca.SX.sym("q", 4)
    f = ca.Function("r", [q], [rotation_vector_casadi(q)])
    for w in (1.0, 2.0, -0.5):
        np.testing.assert_array_equal(np.asarray(f([w, 0.0, 0.0, 0.0])).ravel(), 0.0)
    # and a quarter turn about z, of either sign and any scale: (0, 0, pi/2)
    for s in (1.0, -3.0):
        q_z = s * np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
        np.testing.assert_allclose(np.asarray(f(q_z)).ravel(), [0, 0, np.pi / 2], atol=1e-15)


def test_agrees_with_scipy_for_quaternions_of_any_scale() -> None:
    # "quaternions need not be normalised": scaled by 1e-3 or 1e3 (the random states
    # above stay within 0.1 to 10), at attitude errors of 1e-3 to 0.3 rad.  The norm
    # must divide out before the small-angle branch (|v| < 1e-8) is chosen: a
    # quaternion of norm 1e-3 taken as it is has |v| of 1e-3 sin(theta / 2), and the
    # branch's 2 v / w is 2 tan(theta / 2) u, off by theta^3 / 12 (8e-8 at 0.01 rad).
    # Against scipy (which normalises) and the rotation vector that made q, measured
    # 2.2e-16 (positions of tens of metres included); bound 3e-15
    rng = np.random.default_rng(10)
    r = _states(rng, 8)
    axes = rng.normal(size=(8, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    for angle in (1e-3, 1e-2, 0.3):
        turn = Rotation.from_rotvec(axes * angle)
        q = (Rotation.from_quat(r[:, 3:7], scalar_first=True) * turn).as_quat(scalar_first=True)
        for scale in (1e-3, 1e3):
            x = r.copy()
            x[:, 3:7] = scale * q
            mine = error_state(x, r)
            np.testing.assert_allclose(mine, scipy_error_state(x, r), rtol=0, atol=3e-15)
            np.testing.assert_allclose(mine[:, 3:6], axes * angle, rtol=0, atol=3e-15)
            # the reference's scale divides out too
            rs = r.copy()
            rs[:, 3:7] *= scale
            np.testing.assert_allclose(error_state(x, rs), mine, rtol=0, atol=3e-15)
