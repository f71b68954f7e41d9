"""The dynamics function and the simulator against independent truths.

- Free motion against Kirchhoff's equations integrated by a separate RK45 (1e-7).
- Controls from the connection along a prescribed motion reproduce that motion
  when simulated (1e-7 m, 1e-7 rad over 5 s).
- Terminal surge speed sqrt(thrust / D1) (1e-6 relative).
- A constant current drifts the body with the water (Galilean frame), 1e-9 m."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from models.actuators import coordinate_inputs, from_fields
from models.connection import connection_with_drag
from models.dynamics import (
    DynamicsModel,
    IntegrationOptions,
    rest_state,
    simulate,
    simulate_piecewise_polynomial,
)
from models.se3 import quaternion_to_rotation, rotation_to_quaternion, so3_exp
from models.vehicle import Vehicle, remus100_paper, vehicle_preset
from tests.oracles import kirchhoff_velocity_rate, random_spd


def full_model(vehicle: Vehicle) -> DynamicsModel:
    return DynamicsModel(vehicle, coordinate_inputs(vehicle, range(1, 7)))


def test_free_motion_is_kirchhoff_for_a_full_metric() -> None:
    rng = np.random.default_rng(5)
    G = random_spd(rng, condition=10.0)
    vehicle = Vehicle("full", 10.0, G, np.zeros(6), 98.1, 98.1)
    model = full_model(vehicle)
    xi0 = rng.standard_normal(6) * 0.5
    x0 = np.concatenate([[0, 0, 0], [1, 0, 0, 0], xi0])
    t = np.linspace(0, 3, 7)
    sim = simulate(model, x0, lambda _t: np.zeros(6), t)

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        R = s[3:12].reshape(3, 3)
        xi = s[12:]
        return np.concatenate(
            [R @ xi[:3], (R @ _hat(xi[3:])).reshape(-1), kirchhoff_velocity_rate(G, xi)]
        )

    ref = solve_ivp(
        rhs,
        (0, 3),
        np.concatenate([[0, 0, 0], np.eye(3).reshape(-1), xi0]),
        t_eval=t,
        rtol=1e-11,
        atol=1e-12,
        method="RK45",
    )
    assert np.allclose(sim.states[:, 7:], ref.y[12:].T, atol=1e-7)
    assert np.allclose(sim.states[:, :3], ref.y[:3].T, atol=1e-7)
    for k in range(len(t)):
        R = quaternion_to_rotation(sim.states[k, 3:7])
        assert np.allclose(R, ref.y[3:12, k].reshape(3, 3), atol=1e-7)


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def test_controls_from_the_connection_reproduce_the_motion() -> None:
    v = remus100_paper()
    Y = coordinate_inputs(v, range(1, 7)).fields
    model = DynamicsModel(v, from_fields(Y))
    a, b = np.array([0.5, -0.2, 0.1, 0.05, 0.3, -0.4]), np.array([0.2, 0.1, -0.3, 0.2, -0.1, 0.3])

    def xi(t: float) -> np.ndarray:  # a smooth body-velocity history
        return a * np.sin(t) + b * t**2 / 10

    def xi_dot(t: float) -> np.ndarray:
        return a * np.cos(t) + b * t / 5

    def control(t: float) -> np.ndarray:  # Y sigma = xi' + nabla~_xi xi
        return np.linalg.solve(Y, xi_dot(t) + connection_with_drag(v.metric, v.drag, xi(t)))

    t = np.linspace(0, 5, 11)
    sim = simulate(model, rest_state([0, 0, 0], [1, 0, 0, 0]), control, t)
    assert np.allclose(sim.states[:, 7:], np.array([xi(s) for s in t]), atol=1e-7)

    def kinematics(_t: float, s: np.ndarray) -> np.ndarray:
        R = s[3:].reshape(3, 3)
        w = xi(_t)
        return np.concatenate([R @ w[:3], (R @ _hat(w[3:])).reshape(-1)])

    ref = solve_ivp(
        kinematics,
        (0, 5),
        np.concatenate([[0, 0, 0], np.eye(3).reshape(-1)]),
        t_eval=t,
        rtol=1e-11,
        atol=1e-12,
    )
    assert np.allclose(sim.states[:, :3], ref.y[:3].T, atol=1e-7)


def test_terminal_surge_speed() -> None:
    v = remus100_paper()
    model = full_model(v)
    sim = simulate(
        model,
        rest_state([0, 0, 0], [1, 0, 0, 0]),
        lambda _t: np.array([10.0, 0, 0, 0, 0, 0]),
        np.linspace(0, 200, 3),
    )
    assert np.isclose(sim.states[-1, 7], np.sqrt(10 / 3.9), rtol=1e-6)


def test_current_drifts_the_body_with_the_water() -> None:
    v = vehicle_preset("remus100-righting")
    model = full_model(v)
    q = rotation_to_quaternion(so3_exp([0, 0, 0.7]))
    sim = simulate(
        model,
        rest_state([1, 2, 3], q),
        lambda _t: np.zeros(6),
        np.linspace(0, 10, 5),
        current_ned=[0.3, -0.2, 0.0],
    )
    assert np.allclose(sim.states[-1, :3], [1 + 3.0, 2 - 2.0, 3], atol=1e-9)
    assert np.allclose(sim.states[:, 7:], 0, atol=1e-12)  # level and at rest in the water


def test_energy_is_conserved_with_restoring_forces_and_no_drag() -> None:
    # E = xi^T G xi / 2 - W (R r_G + b) . e3 + B (R r_B + b) . e3: with e3 down, weight
    # (force +W e3) has the potential -W z
    rng = np.random.default_rng(9)
    G = random_spd(rng, condition=10.0)
    vehicle = Vehicle(
        "heavy", 10.0, G, np.zeros(6), 100.0, 98.0, np.array([0.01, 0, 0.03]), np.zeros(3)
    )
    model = full_model(vehicle)
    x0 = np.concatenate(
        [[0, 0, 0], rotation_to_quaternion(so3_exp([0.4, -0.3, 0.2])), rng.standard_normal(6) * 0.3]
    )
    sim = simulate(model, x0, lambda _t: np.zeros(6), np.linspace(0, 5, 6))

    def energy(s: np.ndarray) -> float:
        R, b, xi = quaternion_to_rotation(s[3:7]), s[:3], s[7:]
        potential = -100.0 * (R @ vehicle.cg_m + b)[2] + 98.0 * (R @ vehicle.cb_m + b)[2]
        return float(0.5 * xi @ G @ xi + potential)

    energies = [energy(s) for s in sim.states]
    # DOP853 at rtol 1e-10 over 5 s: measured relative drift 5.8e-11 (E = -1.63 J);
    # bound 10x that
    np.testing.assert_allclose(energies, energies[0], rtol=0, atol=6e-10 * abs(energies[0]))


def test_fast_evaluator_is_the_dynamics_function() -> None:
    rng = np.random.default_rng(2)
    v = vehicle_preset("remus100-righting")
    model = full_model(v)
    evaluate = model.evaluator()
    for _ in range(10):
        x, sigma, current = rng.standard_normal(13), rng.standard_normal(6), rng.standard_normal(3)
        expected = model.state_derivative(x, sigma, current)
        assert np.array_equal(evaluate(x, sigma, current), expected)


def test_cvodes_piecewise_polynomial_simulation_is_kirchhoff_with_drag_and_current() -> None:
    """Three segments of random polynomial controls (local time), REMUS with drag and a
    current, against Kirchhoff's equations integrated here with rotation matrices by
    scipy (an independent model and integrator): states at every output time agree to
    1e-7 (m, m/s, and rotation entries); the time grid is the breakpoint start and 64
    points a segment, its end included."""
    vehicle = remus100_paper()
    model = full_model(vehicle)
    G, D, Y = vehicle.metric, vehicle.drag, model.actuators.fields
    rng = np.random.default_rng(8)
    breaks = np.array([0.0, 4.0, 9.5, 12.0])
    coefficients = [rng.standard_normal((6, 4)) * [5.0, 1.0, 0.2, 0.02] for _ in range(3)]
    current = np.array([0.3, -0.2, 0.05])
    q0 = rotation_to_quaternion(so3_exp([0.1, -0.2, 0.5]))
    x0 = np.concatenate([[1.0, 2.0, 3.0], q0, np.zeros(6)])
    sim = simulate_piecewise_polynomial(
        model,
        x0,
        breaks,
        coefficients,
        current_ned=current,
        options=IntegrationOptions(rtol=1e-12, atol=1e-12),
    )
    assert sim.success
    assert sim.t_s.size == 1 + 3 * 64 and sim.t_s[0] == 0.0
    assert np.all(np.isin(breaks, sim.t_s))

    def control(t: float) -> np.ndarray:
        k = min(int(np.searchsorted(breaks, t, side="right")) - 1, 2)
        return coefficients[k] @ (t - breaks[k]) ** np.arange(4)

    def rhs(t: float, s: np.ndarray) -> np.ndarray:
        R = s[3:12].reshape(3, 3)
        xi = s[12:]
        wrench = -D * xi * np.abs(xi) + G @ Y @ control(t)
        return np.concatenate(
            [
                R @ xi[:3] + current,
                (R @ _hat(xi[3:])).reshape(-1),
                kirchhoff_velocity_rate(G, xi, wrench),
            ]
        )

    s = np.concatenate([x0[:3], quaternion_to_rotation(x0[3:7]).reshape(-1), np.zeros(6)])
    for k in range(3):
        inside = (sim.t_s >= breaks[k]) & (sim.t_s <= breaks[k + 1])
        ref = solve_ivp(
            rhs,
            (breaks[k], breaks[k + 1]),
            s,
            t_eval=sim.t_s[inside],
            rtol=1e-12,
            atol=1e-12,
            method="DOP853",
        )
        got = sim.states[inside]
        np.testing.assert_allclose(got[:, :3], ref.y[:3].T, atol=1e-7)
        np.testing.assert_allclose(got[:, 7:], ref.y[12:].T, atol=1e-7)
        for j in range(got.shape[0]):
            R = quaternion_to_rotation(got[j, 3:7])
            np.testing.assert_allclose(R, ref.y[3:12, j].reshape(3, 3), atol=1e-7)
        s = ref.y[:, -1]
    assert np.abs(sim.states[-1, 7:]).max() > 0.1  # the controls did move it


def test_integration_options_set_the_output_grid_not_the_motion() -> None:
    """``IntegrationOptions.points_per_segment`` = 1 returns the states at the
    breakpoints only, and they are those of the default 64-point grid there (both
    CVODES at rtol 1e-12: agree to 1e-8 in m, m/s and quaternion entries); a loose
    tolerance (rtol 1e-3) moves them by more than the tight one's error."""
    model = full_model(remus100_paper())
    rng = np.random.default_rng(11)
    breaks = np.array([0.0, 3.0, 7.0])
    coefficients = [rng.standard_normal((6, 3)) * [5.0, 1.0, 0.2] for _ in range(2)]
    x0 = rest_state([0.0, 0.0, 5.0], [1.0, 0.0, 0.0, 0.0])
    tight = IntegrationOptions(rtol=1e-12, atol=1e-12)
    fine = simulate_piecewise_polynomial(model, x0, breaks, coefficients, options=tight)
    ends = simulate_piecewise_polynomial(
        model,
        x0,
        breaks,
        coefficients,
        options=IntegrationOptions(rtol=1e-12, atol=1e-12, points_per_segment=1),
    )
    loose = simulate_piecewise_polynomial(
        model,
        x0,
        breaks,
        coefficients,
        options=IntegrationOptions(rtol=1e-3, atol=1e-3, points_per_segment=1),
    )
    assert fine.success and ends.success and loose.success
    np.testing.assert_array_equal(ends.t_s, breaks)
    at_breaks = fine.states[np.isin(fine.t_s, breaks)]
    assert at_breaks.shape == ends.states.shape == (3, 13)
    np.testing.assert_allclose(ends.states, at_breaks, rtol=0, atol=1e-8)
    assert np.abs(loose.states - at_breaks).max() > 1e-6


def test_cvodes_blow_up_is_a_failed_result_not_an_exception() -> None:
    model = full_model(remus100_paper())
    huge = [np.full((6, 2), 1e12)]
    sim = simulate_piecewise_polynomial(model, rest_state([0, 0, 0], [1, 0, 0, 0]), [0, 50.0], huge)
    assert not sim.success
    assert "CVODES" in sim.message and ".cpp" not in sim.message  # the flag, not casadi's stack
    assert np.isnan(sim.states[-1]).all()


def test_one_cached_integrator_flown_from_four_threads_at_once() -> None:
    """The segment integrator is cached and shared by every thread of a process;
    casadi integrators are not safe to evaluate concurrently (without the lock this
    test crashed the process in each of three runs).  Four threads, each with its own
    controls, must each get exactly the states a serial run gives."""
    from concurrent.futures import ThreadPoolExecutor

    model = full_model(remus100_paper())
    rng = np.random.default_rng(4)
    blocks = [[rng.standard_normal((6, 3)) * [4.0, 0.5, 0.05]] for _ in range(8)]
    x0 = rest_state([0, 0, 0], [1, 0, 0, 0])

    def fly(k: int) -> np.ndarray:
        states = []
        for _ in range(25):
            states.append(simulate_piecewise_polynomial(model, x0, [0.0, 6.0], blocks[k]).states)
        return np.array(states)

    serial = [fly(k)[0] for k in range(8)]
    with ThreadPoolExecutor(max_workers=4) as pool:
        parallel = list(pool.map(fly, range(8)))
    for k in range(8):
        for run in parallel[k]:
            np.testing.assert_array_equal(run, serial[k])  # deterministic: bit for bit
