"""The finite-horizon LQR: a long horizon on a time-invariant system gives the DARE's
gain, the doubling algorithm is the recursion's 1024-step cost, and a neutral
uncontrollable mode does not make the sweep blow up."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from models.actuators import coordinate_inputs, torpedo_inputs
from models.plant import Plant
from models.vehicle import remus100_paper
from tracking.linearisation import error_jacobians, zero_order_hold
from tracking.lqr import (
    TrackingWeights,
    compress_gains,
    design_grid,
    hold_cost,
    reachable_subspace,
    riccati_sweep,
    riccati_sweep_numpy,
)

H = 0.05  # s


def _straight_run(plant: Plant, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """The ZOH step of the error dynamics along a steady surge (time-invariant: the
    linearisation depends on the velocity only, not on the position)."""
    x = np.array([0, 0, 0, 1, 0, 0, 0, speed, 0, 0, 0, 0, 0.0])
    drag = plant.vehicle.drag[0] * speed**2
    u = np.zeros(plant.actuators.size)
    u[0] = drag / plant.vehicle.metric[0, 0] / plant.actuators.fields[0, 0]
    A, B = error_jacobians(plant.dynamics, x[None, :], u[None, :])
    Phi, Gamma = zero_order_hold(A, B, np.array([H]))
    return Phi[0], Gamma[0]


def test_long_horizon_gain_converges_to_the_dare_gain() -> None:
    vehicle = remus100_paper()
    plant = Plant(vehicle, coordinate_inputs(vehicle, (1, 2, 3, 4, 5, 6)))
    Phi, Gamma = _straight_run(plant, 1.5)
    w = TrackingWeights()
    Q, R = w.state_weight, np.full(6, 1 / 20.0**2)
    steps = 2000  # 100 s: the slowest closed-loop mode is far faster than that
    gains, P0 = riccati_sweep(
        np.repeat(Phi[None], steps, axis=0),
        np.repeat(Gamma[None], steps, axis=0),
        np.full(steps, H),
        Q,
        R,
        np.zeros((12, 12)),
    )
    P = solve_discrete_are(Phi, Gamma, np.diag(Q * H), np.diag(R * H))
    K = np.linalg.solve(np.diag(R * H) + Gamma.T @ P @ Gamma, Gamma.T @ P @ Phi)
    # the recursion converges geometrically: measured after 2000 steps 3.6e-14 of the
    # largest gain and 9.5e-15 of the largest cost-to-go entry; bounds about 10x that
    np.testing.assert_allclose(gains[0], K, rtol=0, atol=4e-13 * np.abs(K).max())
    np.testing.assert_allclose(P0, P, rtol=0, atol=1e-13 * np.abs(P).max())
    # and the doubling algorithm (1024 steps) gives the same cost-to-go
    np.testing.assert_allclose(
        hold_cost(Phi, Gamma, Q * H, R * H), P, rtol=1e-7, atol=1e-7 * np.abs(P).max()
    )


def test_doubling_is_the_recursion_with_an_uncontrollable_neutral_mode() -> None:
    # surge and rudder at rest: roll, pitch and depth are uncontrollable and neutral; the
    # DARE has no stabilising solution, the 1024-step cost-to-go still exists
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"))
    Phi, Gamma = _straight_run(plant, 0.0)
    Q, R = TrackingWeights().state_weight, np.full(2, 1 / 10.0**2)
    steps = 1024
    _, P_sweep = riccati_sweep(
        np.repeat(Phi[None], steps, axis=0),
        np.repeat(Gamma[None], steps, axis=0),
        np.full(steps, H),
        Q,
        R,
        np.zeros((12, 12)),
    )
    P = hold_cost(Phi, Gamma, Q * H, R * H)
    assert np.all(np.isfinite(P))
    np.testing.assert_allclose(P, P_sweep, rtol=1e-8, atol=1e-8 * np.abs(P_sweep).max())
    # the uncontrollable depth only accumulates its running cost, exactly 1024 steps of it
    # (no input moves it and at rest nothing couples it): the horizon, not a blow-up
    assert P[2, 2] == pytest.approx(steps * Q[2] * H, rel=1e-12)


@pytest.mark.parametrize(
    ("inputs", "dimension"),
    [
        # planar: x, y, yaw and u, v, r; depth, roll and pitch (Munk-unstable) are not
        ("torpedo-surge-rudder", 6),
        # roll has no input (C_G = C_B): roll and roll rate are not; and with torques
        # but no side force, v' = -(m1 u / m2) r conserves (m1 u / m2) yaw + v (and the
        # same for pitch and heave) at first order: 8, not 10
        ("torpedo-surge-pitch-yaw", 8),
        ((1, 2, 3, 4, 5, 6), 12),
    ],
)
def test_reachable_subspace_of_a_straight_run(inputs: object, dimension: int) -> None:
    vehicle = remus100_paper()
    actuators = (
        torpedo_inputs(vehicle, inputs)  # type: ignore[arg-type]
        if isinstance(inputs, str)
        else coordinate_inputs(vehicle, inputs)  # type: ignore[arg-type]
    )
    plant = Plant(vehicle, actuators)
    x = np.array([0, 0, 0, 1, 0, 0, 0, 1.5, 0, 0, 0, 0, 0.0])
    A, B = error_jacobians(plant.dynamics, x[None, :], np.zeros((1, actuators.size)))
    T = reachable_subspace(A, B)
    assert T.shape == (12, dimension)
    np.testing.assert_allclose(T.T @ T, np.eye(dimension), atol=1e-12)
    # invariant under A and holding B: the projections leave nothing outside
    outside = np.eye(12) - T @ T.T
    assert np.abs(outside @ B[0]).max() < 1e-12
    assert np.abs(outside @ A[0] @ T).max() < 1e-9 * np.abs(A[0]).max()


def test_uncontrolled_pitching_of_a_planar_torpedo_grows_at_the_munk_rate() -> None:
    """Surge and rudder cannot pitch: along a steady surge at U the pitch-heave pair
    grows at ``U sqrt(m1 (m3 - m1) / (m3 j2))`` (the Munk moment against the pitch
    inertia; quadratic drag has no linear part at rest in w, q).  The design reports
    it, from the projection of A on the unreachable directions."""
    from models.trajectory import Trajectory
    from tracking.lqr import design_tracking

    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"))
    U, n = 1.5, 101
    t = np.linspace(0.0, 5.0, n)
    thrust = vehicle.drag[0] * U**2 / vehicle.metric[0, 0] / plant.actuators.fields[0, 0]
    reference = Trajectory(
        t_s=t,
        position=np.column_stack([U * t, np.zeros(n), np.full(n, 10.0)]),
        quaternion=np.tile([1.0, 0, 0, 0], (n, 1)),
        velocity=np.tile([U, 0, 0, 0, 0, 0], (n, 1)),
        controls=np.tile([thrust, 0.0], (n, 1)),
    )
    controller = design_tracking(plant, reference)
    m1, m3, j2 = vehicle.metric[0, 0], vehicle.metric[2, 2], vehicle.metric[4, 4]
    assert controller.uncontrolled_dimension == 6  # depth, roll, pitch and their rates
    expected = U * np.sqrt(m1 * (m3 - m1) / (m3 * j2))
    assert controller.uncontrolled_growth_per_s == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize(("n", "m"), [(12, 6), (10, 2), (6, 1), (8, 3)])
def test_compiled_sweep_is_the_numpy_recursion(n: int, m: int) -> None:
    # random time-varying steps, some unstable (|eig| up to about 1.3): the compiled
    # kernel and the plain numpy loop do the same arithmetic in another order; measured
    # 3e-15 relative on the gains
    rng = np.random.default_rng(10 * n + m)
    steps = 300
    Phi = np.eye(n) + 0.1 * rng.normal(size=(steps, n, n))
    Gamma = 0.05 * rng.normal(size=(steps, n, m))
    h = rng.uniform(0.01, 0.05, steps)
    Q = np.diag(rng.uniform(1, 100, n))
    R = rng.uniform(0.1, 10, m)
    terminal = np.eye(n) * 3.0
    gains, P = riccati_sweep(Phi, Gamma, h, Q, R, terminal)
    gains_ref, P_ref = riccati_sweep_numpy(Phi, Gamma, h, Q, R, terminal)
    np.testing.assert_allclose(gains, gains_ref, rtol=0, atol=1e-12 * np.abs(gains_ref).max())
    np.testing.assert_allclose(P, P_ref, rtol=0, atol=1e-12 * np.abs(P_ref).max())
    # the diagonal form of Q is the same weight
    gains_d, _ = riccati_sweep(Phi, Gamma, h, np.diag(Q), R, terminal)
    np.testing.assert_array_equal(gains_d, gains)


def test_design_grid_subdivides_each_sample_interval_evenly() -> None:
    ts = np.array([0.0, 0.04, 0.3, 0.31, 1.0])
    grid = design_grid(ts, 0.05)
    # every sample is a grid point, every step at most 0.05 s, and within a sample
    # interval the steps are equal (the fewest that fit): 1, 6, 1 and 14 steps
    assert set(ts) <= set(grid)
    steps = np.diff(grid)
    assert steps.max() <= 0.05 + 1e-15
    expected = [0.04] + [0.26 / 6] * 6 + [0.01] + [0.69 / 14] * 14
    np.testing.assert_allclose(steps, expected, rtol=1e-12)


def test_compress_keeps_each_gain_that_moved_from_the_last_kept() -> None:
    # the definition as a loop, on gains that drift, jump and stay
    rng = np.random.default_rng(3)
    drift = np.cumsum(rng.normal(scale=0.004, size=(500, 2, 12)), axis=0) + 1.0
    drift[200:260] = drift[200]  # steady: nothing kept there
    drift[300] += 5.0  # a one-point jump: kept, and the point after it too
    for change in (0.0, 0.02, 0.3):
        keep, last = [0], drift[0]
        for j in range(1, len(drift)):
            if np.linalg.norm(drift[j] - last) > change * max(np.linalg.norm(last), 1e-12):
                keep.append(j)
                last = drift[j]
        np.testing.assert_array_equal(compress_gains(drift, change), keep)


@pytest.mark.parametrize("gains_at_samples", [True, False])
def test_a_design_in_chunks_is_the_design_at_once(
    monkeypatch: pytest.MonkeyPatch, gains_at_samples: bool
) -> None:
    """A long reference is linearised, discretised and swept a chunk at a time (the
    memory of a 6250 s transect); chained through the cost-to-go, the chunks must give
    the gains of the sweep at once.  The schema's 180 degree turn (about 800 design
    steps) in chunks of 37 steps, a prime, so that no chunk boundary falls on a sample."""
    import tracking.lqr as lqr
    from models.se3 import euler_zyx_to_rotation, se3_from_parts
    from planning.planner import Limits, PlanOptions, plan_motion

    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20, 10]))
    start = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])
    goal = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.pi), [20.0, 10.0, 10.0])
    plan = plan_motion(plant, start, goal, Limits(2.0, 0.5), PlanOptions(verify=False))
    at_once = lqr.design_tracking(plant, plan.samples, gains_at_samples=gains_at_samples)
    monkeypatch.setattr(lqr, "DESIGN_CHUNK", 37)
    chunked = lqr.design_tracking(plant, plan.samples, gains_at_samples=gains_at_samples)
    steps = len(lqr.design_grid(plan.samples.t_s, 0.05)) - 1
    assert steps > 20 * 37  # many chunks
    np.testing.assert_array_equal(chunked.t_s, at_once.t_s)
    scale = np.abs(at_once.gains).max()
    np.testing.assert_allclose(chunked.gains, at_once.gains, rtol=0, atol=1e-12 * scale)
    assert chunked.open_loop_growth_per_s == at_once.open_loop_growth_per_s
    assert chunked.uncontrolled_dimension == at_once.uncontrolled_dimension


def test_a_reference_longer_than_the_design_bound_is_designed_on_coarser_steps(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """At most MAX_DESIGN_STEPS design steps (plus one per sample): a schema-valid plan
    of 1e8 s once asked for a 17 GiB grid.  Here the bound is 60 steps for the 15 s
    straight plan (about 300 steps at 0.05 s): the grid keeps to it, and the closed
    loop with the gains of the coarser design still ends within the default 1 cm."""
    import tracking.lqr as lqr
    from models.se3 import se3_from_parts
    from planning.planner import Limits, PlanOptions, plan_motion
    from tracking import verify_tracking

    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20, 10]))
    start = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])
    goal = se3_from_parts(np.eye(3), [20.0, 0.0, 10.0])
    plan = plan_motion(
        plant, start, goal, Limits(2.0, 0.5), PlanOptions(verify=False, sample_dt_s=0.5)
    )
    grids: list[int] = []
    real_grid = lqr.design_grid

    def spy(ts: np.ndarray, step: float) -> np.ndarray:
        grid = real_grid(ts, step)
        grids.append(len(grid) - 1)
        return grid

    monkeypatch.setattr(lqr, "design_grid", spy)
    fine = lqr.design_tracking(plant, plan.samples)
    monkeypatch.setattr(lqr, "MAX_DESIGN_STEPS", 60)
    coarse = lqr.design_tracking(plant, plan.samples)
    n_samples = len(plan.samples.t_s)
    assert grids[0] >= 15.0 / 0.05  # the default steps
    assert grids[1] <= 60 + n_samples
    assert not np.allclose(coarse.gains[0], fine.gains[0])  # a different design
    flown = verify_tracking(plant, coarse, goal)
    assert flown.flown, flown.reason
