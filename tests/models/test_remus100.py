"""The physical REMUS 100 (``models.remus100``) against independent truths.

- Kirchhoff from the metric reproduces Prestero's added-mass and rigid-body cross
  terms as his equations of motion write them (exact to rounding, 1e-9; ``M_rp`` and
  ``N_pq`` to 2 %: measured 1.0 %, the published 4.86 implies ``K_pd = -0.0141``
  where the coefficient tables give -0.0704).
- With drag and lift off and no command, kinetic plus potential energy is conserved
  (measured relative drift 3e-11 over 20 s; asserted 1e-8).
- Rudder left and right give mirrored motions (measured 1e-13; asserted 1e-9), the
  propeller's torque removed (it breaks the symmetry).
- The straight-run speed against rpm solves thrust = axial drag, ``T(n, u) = -X_uu u^2``
  (root found by brentq; simulated speed within 1e-6 relative).
- Fins do nothing at rest; a jammed rudder is the commanded one held at its angle.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from scipy.optimize import brentq

from models.actuators import coordinate_inputs
from models.dynamics import DynamicsModel, rest_state, simulate
from models.physical_actuators import RPM_PER_RAD_S, physical_actuator_set
from models.remus100 import (
    DRAG,
    nominal_speed_mps,
    propeller,
    remus100_actuators,
    remus100_vehicle,
    rudder,
    stern_planes,
)
from models.se3 import quaternion_to_rotation, rotation_to_quaternion, so3_exp
from models.vehicle import vehicle_preset
from tests.oracles import kirchhoff_velocity_rate

U, V, W, P, Q, R = range(6)


def kirchhoff_force(G: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """``ad*_xi G xi`` by the numpy oracle: the force whose rate the oracle returns."""
    return G @ kirchhoff_velocity_rate(G, xi)


def product_coefficient(G: np.ndarray, i: int, j: int, k: int) -> float:
    """The coefficient of ``xi_j xi_k`` in component i of a quadratic form (exact for a
    quadratic: by polarisation on unit vectors)."""
    e = np.eye(6)
    f = lambda x: kirchhoff_force(G, x)[i]  # noqa: E731
    if j == k:
        return float(f(e[j]))
    return float(f(e[j] + e[k]) - f(e[j]) - f(e[k]))


def test_kirchhoff_reproduces_prestero_cross_terms() -> None:
    v = remus100_vehicle()
    m, zg = v.mass_kg, v.cg_m[2]
    Ixx, Iyy, Izz = 0.177, 3.45, 3.45
    # Prestero's equations of motion (as [A] REMUS.m writes them), the Kirchhoff part:
    # published added-mass cross terms with the rigid-body terms beside them
    expected = {
        (U, W, Q): -35.5 - m,  # (X_wq - m) w q
        (U, Q, Q): -1.93,  # X_qq q^2 (x_g = 0)
        (U, V, R): 35.5 + m,  # (X_vr + m) v r
        (U, R, R): -1.93,  # X_rr r^2
        (U, P, R): -m * zg,  # -m z_g p r
        (V, W, P): 35.5 + m,  # (Y_wp + m) w p
        (V, U, R): -0.93 - m,  # (Y_ura - m) u r, Y_ura = X_ud
        (V, Q, R): -m * zg,  # -m z_g q r
        (V, P, Q): 1.93,  # Y_pq p q
        (W, U, Q): 0.93 + m,  # (Z_uqa + m) u q, Z_uqa = -X_ud
        (W, V, P): -35.5 - m,  # (Z_vp - m) v p
        (W, P, P): m * zg,
        (W, Q, Q): m * zg,
        (W, R, P): 1.93,  # Z_rp r p
        (P, Q, R): -(Izz - Iyy),
        (P, W, P): -m * zg,
        (P, U, R): m * zg,
        (Q, V, R): m * zg,
        (Q, W, Q): -m * zg,
        (Q, U, Q): 1.93,  # M_uqa = -Z_qd
        (Q, U, W): 34.57,  # the Munk moment M_uwa = -(Z_wd - X_ud)
        (Q, V, P): -1.93,  # M_vp v p
        (R, W, P): -1.93,  # N_wp w p
        (R, U, R): 1.93,  # N_ura = Y_rd
        (R, U, V): -34.57,  # the Munk moment N_uva = -(X_ud - Y_vd)
    }
    loose = {(Q, R, P): 4.86 - (Ixx - Izz), (R, P, Q): -4.86 - (Iyy - Ixx)}  # M_rp, N_pq
    G = v.metric
    for (i, j, k), value in expected.items():
        got = product_coefficient(G, i, j, k)
        assert got == pytest.approx(value, abs=1e-9), (i, j, k, got, value)
    for (i, j, k), value in loose.items():
        got = product_coefficient(G, i, j, k)
        assert got == pytest.approx(value, rel=0.02), (i, j, k, got, value)
    # and nothing else: every other product vanishes (Prestero's list is complete)
    listed = {(i, *sorted((j, k))) for (i, j, k) in (*expected, *loose)}
    for i, j, k in itertools.product(range(6), range(6), range(6)):
        if j <= k and (i, j, k) not in listed:
            assert abs(product_coefficient(G, i, j, k)) < 1e-9, (i, j, k)


def test_lift_holds_the_combined_coefficients_minus_their_added_mass_part() -> None:
    v = remus100_vehicle()
    L = v.lift
    # Y_uv and Z_uw have no Kirchhoff part; the others lose it (Munk: 34.57)
    assert L[V, U, V] == pytest.approx(-28.6) and L[W, U, W] == pytest.approx(-28.6)
    assert L[Q, U, W] + 34.57 == pytest.approx(24.0, abs=1e-9)
    assert L[R, U, V] - 34.57 == pytest.approx(-24.0, abs=1e-9)
    assert L[V, U, R] == pytest.approx(5.22 + 0.93) and L[W, U, Q] == pytest.approx(-5.22 - 0.93)
    assert L[Q, U, Q] == pytest.approx(-2.0 - 1.93) and L[R, U, R] == pytest.approx(-2.0 - 1.93)
    assert np.count_nonzero(L) == 8


def energy(vehicle, x: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    xi = x[7:13]
    k = quaternion_to_rotation(x[3:7])[2, :]
    lever = vehicle.weight_n * vehicle.cg_m - vehicle.buoyancy_n * vehicle.cb_m
    potential = -(vehicle.weight_n - vehicle.buoyancy_n) * x[2] - lever @ k
    return float(0.5 * xi @ vehicle.metric @ xi + potential)


def test_energy_is_conserved_with_drag_and_lift_off() -> None:
    v = remus100_vehicle().without_viscous_forces()
    assert not v.has_lift
    model = DynamicsModel(v, coordinate_inputs(v, range(1, 7)))
    rng = np.random.default_rng(12)
    x0 = np.concatenate(
        [[0, 0, 5], rotation_to_quaternion(so3_exp([0.3, -0.2, 0.5])), rng.normal(0, 0.4, 6)]
    )
    sim = simulate(model, x0, lambda _t: np.zeros(6), np.linspace(0, 20, 11), rtol=1e-12,
                   atol=1e-12)  # fmt: skip
    energies = np.array([energy(v, x) for x in sim.states])
    assert np.max(np.abs(energies - energies[0])) <= 1e-8 * abs(energies[0])
    # the viscous vehicle loses energy (a check that the test can fail)
    viscous = DynamicsModel(remus100_vehicle(), coordinate_inputs(v, range(1, 7)))
    lossy = simulate(viscous, x0, lambda _t: np.zeros(6), np.linspace(0, 20, 11))
    assert energy(remus100_vehicle(), lossy.states[-1]) < energies[0] - 1e-3


def symmetric_set(level: bool = False):  # type: ignore[no-untyped-def]
    """W = B and no propeller torque (mirror-symmetric); ``level``: C_G at C_B too (no
    surge-pitch coupling in the metric, so a straight run stays in the surge axis:
    the model is unstable in pitch at speed, the Munk moment outweighing z_g W)."""
    v = dataclasses.replace(remus100_vehicle(), buoyancy_n=299.0)
    if level:
        metric = v.metric.copy()
        metric[0, 4] = metric[4, 0] = metric[1, 3] = metric[3, 1] = 0.0
        v = dataclasses.replace(v, metric=metric, cg_m=np.zeros(3))
    parts = [propeller(nominal_torque_nm=0.0), rudder(), stern_planes()]
    return v, physical_actuator_set(v, parts, reference_speed_mps=nominal_speed_mps())


def test_rudder_left_and_right_mirror() -> None:
    v, actuators = symmetric_set()
    model = DynamicsModel(v, actuators)
    x0 = np.r_[0, 0, 10, 1, 0, 0, 0, nominal_speed_mps(), 0, 0, 0, 0, 0]
    omega = 1500 / RPM_PER_RAD_S
    t = np.linspace(0, 20, 21)
    delta = np.radians(10)
    left = simulate(model, x0, lambda _t: np.array([omega, -delta, 0.0]), t).states
    right = simulate(model, x0, lambda _t: np.array([omega, delta, 0.0]), t).states
    # mirror in the x-z plane: y, v, p, r and the quaternion's x and z parts change sign
    flip = np.ones(13)
    flip[[1, 4, 6, 8, 10, 12]] = -1
    assert np.max(np.abs(left - right * flip)) < 1e-9
    assert abs(right[-1, 1]) > 5.0  # it does turn (measured 14 m to starboard)


def steady_speed(rpm: float) -> float:
    """Root of thrust = axial drag at ``rpm`` (independent of the simulator)."""
    prop = propeller()
    omega = rpm / RPM_PER_RAD_S
    return float(brentq(lambda u: float(prop.thrust(omega, u)) + DRAG["X_uu"] * u * u, 1e-6, 10))


@pytest.mark.parametrize("rpm", [750.0, 1500.0])
def test_straight_run_speed_against_rpm(rpm: float) -> None:
    v, actuators = symmetric_set(level=True)
    model = DynamicsModel(v, actuators)
    command = np.array([rpm / RPM_PER_RAD_S, 0.0, 0.0])
    sim = simulate(model, rest_state([0, 0, 10], [1, 0, 0, 0]), lambda _t: command,
                   np.linspace(0, 400, 3))  # fmt: skip
    assert sim.states[-1, 7] == pytest.approx(steady_speed(rpm), rel=1e-6)
    if rpm == 1500.0:  # the thesis's operating point: X_prop = -X_uu u^2
        assert sim.states[-1, 7] == pytest.approx(np.sqrt(3.86 / 1.62), rel=1e-6)


def test_fins_do_nothing_at_rest_and_a_jammed_rudder_is_a_held_one() -> None:
    v = vehicle_preset("remus100")
    fins = remus100_actuators("remus100-fins", v)
    model = DynamicsModel(v, fins)
    x = rest_state([0, 0, 10], [1, 0, 0, 0])
    still = model.state_derivative(x, [0.0, 0.0, 0.0])
    deflected = model.state_derivative(x, [0.0, 0.3, -0.3])
    assert np.array_equal(still, deflected)
    jammed = DynamicsModel(v, remus100_actuators("remus100-rudder-jammed", v, rudder_jammed_deg=7))
    moving = np.r_[0, 0, 10, 1, 0, 0, 0, 1.4, 0.05, -0.02, 0.01, 0.02, -0.03]
    held = model.state_derivative(moving, [150.0, np.radians(7), 0.1])
    assert np.allclose(jammed.state_derivative(moving, [150.0, 0.1]), held, atol=1e-12)
    no_rudder = remus100_actuators("remus100-no-rudder", v)
    assert no_rudder.names == ("propeller", "stern_planes")


def test_at_a_rest_end_only_the_propeller_acts_so_no_rest_to_rest_turn() -> None:
    """docs/paper-notes.md, section 11: at rest the fin fields vanish; s'' V must lie in
    the span of the inputs that act at rest, here the propeller's (thrust with its roll
    torque), so no turn (a V with yaw) is rest to rest.  Residuals: the second singular
    value of the input Jacobian at rest is 0 (exactly: measured 0.0), the yaw turn's
    distance from the propeller's field is 99.8 % of its length (asserted > 50 %)."""
    v, _ = symmetric_set()
    fins = physical_actuator_set(v, [propeller(), rudder(), stern_planes()],
                                 reference_speed_mps=nominal_speed_mps())  # fmt: skip
    model = DynamicsModel(v, fins)
    import casadi as ca

    sigma = ca.SX.sym("sigma", 3)
    rest = rest_state([0, 0, 10], [1, 0, 0, 0])
    jac = ca.Function("B", [sigma], [ca.jacobian(model.function(rest, sigma, [0, 0, 0]), sigma)])
    B = np.asarray(jac([1500 / RPM_PER_RAD_S, 0.0, 0.0]))[7:13]
    singular = np.linalg.svd(B, compute_uv=False)
    assert singular[0] > 1e-3 and singular[1] <= 1e-14 * singular[0]
    column = B[:, 0] / np.linalg.norm(B[:, 0])
    prop = propeller()
    omega = 1500 / RPM_PER_RAD_S
    ratio = float(prop.torque(omega, 0.0)) / float(prop.thrust(omega, 0.0))
    expected = np.linalg.solve(v.metric, [1.0, 0, 0, -ratio, 0, 0])
    assert np.allclose(column, expected / np.linalg.norm(expected), atol=1e-12)
    turn = np.array([1.0, 0, 0, 0, 0, 0.2])
    residual = turn - column * (column @ turn)
    assert np.linalg.norm(residual) > 0.5 * np.linalg.norm(turn)
    # from rest at full rpm the full rudder changes nothing: the start of any motion
    # is the propeller's (its yaw acceleration comes with the roll torque, via G)
    xdot = model.state_derivative(rest, [omega, np.radians(20), 0.0])
    assert np.array_equal(xdot, model.state_derivative(rest, [omega, 0.0, 0.0]))
    assert xdot[7] > 0.0
    # and the positively buoyant remus100 has no rest equilibrium at all
    real = DynamicsModel(remus100_vehicle(), remus100_actuators("remus100-fins"))
    assert real.state_derivative(rest, [0.0, 0.0, 0.0])[9] < -0.05
