"""Vehicle and actuator models: the paper's numbers, validation, restoring forces."""

from __future__ import annotations

import numpy as np
import pytest

from models import actuators as act
from models.se3 import euler_zyx_to_rotation
from models.vehicle import ModelError, Vehicle, diagonal_vehicle, remus100_paper, vehicle_preset
from tests.oracles import fossen_restoring


def test_remus_preset_has_the_papers_numbers() -> None:
    v = vehicle_preset("remus100-paper")
    assert np.array_equal(np.diag(v.metric), [31.43, 66, 66, 0.0704, 4.88, 4.88])
    assert np.array_equal(v.drag, [3.9, 131, 131, 0.13, 188, 94])
    assert v.mass_kg == 30.5 and v.weight_n == v.buoyancy_n
    assert np.array_equal(v.cg_m, v.cb_m) and not v.has_restoring_forces


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"metric": np.diag([1, 1, 1, 1, 1, -1.0])}, "metric"),
        ({"metric": np.triu(np.ones((6, 6))) + np.eye(6)}, "metric"),
        ({"metric": np.full((6, 6), np.nan)}, "metric"),
        ({"drag": [1, 1, 1, 1, 1, -1.0]}, "drag"),
        ({"drag": [1, 1, 1, 1, 1, np.nan]}, "drag"),
        ({"mass_kg": 0.0}, "mass_kg"),
        ({"cg_m": [0, 0, np.inf]}, "cg_m"),
        ({"weight_n": -1.0}, "weight_n"),
    ],
)
def test_invalid_parameters_are_refused_naming_the_parameter(kwargs: dict, field: str) -> None:
    base = dict(
        name="x",
        mass_kg=1.0,
        metric=np.eye(6),
        drag=np.zeros(6),
        weight_n=1.0,
        buoyancy_n=1.0,
    )
    base.update(kwargs)
    with pytest.raises(ModelError) as info:
        Vehicle(**base)  # type: ignore[arg-type]
    assert info.value.field == field


def test_unknown_preset_names_the_field() -> None:
    with pytest.raises(ModelError, match="unknown preset") as info:
        vehicle_preset("remus-9000")
    assert info.value.field == "vehicle"


def test_restoring_wrench_matches_fossen() -> None:
    rng = np.random.default_rng(3)
    for _ in range(20):
        r_g, r_b = rng.normal(0, 0.05, 3), rng.normal(0, 0.05, 3)
        W, B = 300.0, rng.uniform(280, 320)
        v = diagonal_vehicle(
            "v", 30.0, np.ones(6), np.zeros(6), weight_n=W, buoyancy_n=B, cg_m=r_g, cb_m=r_b
        )
        phi, theta, psi = rng.uniform(-1.2, 1.2, 3)
        ours = v.restoring_wrench(euler_zyx_to_rotation(phi, theta, psi))
        assert np.allclose(ours, fossen_restoring(W, B, r_g, r_b, phi, theta), atol=1e-12)


def test_paper_eq13_pitch_sign_of_x_g_is_unphysical() -> None:
    # C_G 10 cm ahead of C_B, level: the weight ahead pitches the nose down (q' < 0).
    # Paper eq. 13 gives +(x_G W - x_B B)/j2 for the pitch acceleration: nose up.
    v = diagonal_vehicle("v", 30.0, np.ones(6), np.zeros(6), cg_m=[0.1, 0, 0])
    pitch_moment = v.restoring_wrench(np.eye(3))[4]
    assert np.isclose(pitch_moment, -0.1 * v.weight_n, rtol=1e-14)
    paper_eq13_pitch = -((0.0) * 0.0 - (0.1 * v.weight_n) * 1.0 * 1.0)
    assert paper_eq13_pitch == -pitch_moment


def test_righting_moment_opposes_roll() -> None:
    v = vehicle_preset("remus100-righting")  # C_G 2 cm below C_B
    moment = v.restoring_wrench(euler_zyx_to_rotation(0.3, 0.0, 0.0))[3]
    assert moment < 0 and np.isclose(moment, -v.weight_n * 0.02 * np.sin(0.3), rtol=1e-12)


def test_coordinate_inputs_are_columns_of_the_inverse_metric() -> None:
    v = remus100_paper()
    Y = act.coordinate_inputs(v, [1, 5, 6]).fields
    assert np.allclose(Y, np.linalg.inv(v.metric)[:, [0, 4, 5]], rtol=0, atol=1e-15)
    with pytest.raises(ModelError, match="1..6"):
        act.coordinate_inputs(v, [0, 7])
    with pytest.raises(ModelError, match="empty"):
        act.coordinate_inputs(v, [])


def test_torpedo_fields_match_the_papers_formulas() -> None:
    v = remus100_paper()
    m1, m2, _, j1, j2, j3 = np.diag(v.metric)
    phi, psi, theta, alpha, d = 0.2, 0.3, 0.4, 0.5, 0.7
    Y = act.torpedo_inputs(
        v, "torpedo-surge-roll-pitch-yaw", pitch_gain=phi, yaw_gain=psi, roll_gain=theta
    ).fields
    assert np.allclose(Y[:, 0], [1 / m1, 0, 0, 0, 0, 0], atol=1e-15)
    assert np.allclose(Y[:, 1], [1 / m1, 0, 0, 0, phi / j2, 0], atol=1e-15)
    assert np.allclose(Y[:, 2], [1 / m1, 0, 0, 0, 0, psi / j3], atol=1e-15)
    assert np.allclose(Y[:, 3], [1 / m1, 0, 0, -theta / j1, 0, 0], atol=1e-15)
    T5 = act.torpedo_inputs(
        v, "torpedo-surge-rudder", rudder_angle_rad=alpha, rudder_arm_m=d
    ).fields[:, 1]
    paper = [np.cos(alpha) / m1, np.sin(alpha) / m2, 0, 0, 0, -d * np.sin(alpha) / j3]
    assert np.allclose(T5, paper, atol=1e-15)


def test_thrusters_give_force_and_moment_about_the_origin() -> None:
    v = remus100_paper()
    s = act.from_thrusters(v, [act.Thruster("stern", (-0.7, 0.0, 0.0), (0.0, 1.0, 0.0), 20.0)])
    wrench = v.metric @ s.fields[:, 0]
    assert np.allclose(wrench, [0, 1, 0, 0, 0, -0.7], atol=1e-14)
    assert s.max_controls[0] == 20.0


def test_failure_is_removal_and_bad_sets_are_refused() -> None:
    v = remus100_paper()
    full = act.coordinate_inputs(v, range(1, 7))
    crippled = full.without("heave", "roll")
    assert crippled.names == ("surge", "sway", "pitch", "yaw") and crippled.size == 4
    with pytest.raises(ModelError, match="zeros"):
        act.from_fields(np.zeros((6, 1)))
    with pytest.raises(ModelError, match="independent"):
        act.from_fields(np.ones((6, 2)))
    with pytest.raises(ModelError, match="finite"):
        act.from_fields(np.full((6, 1), np.nan))
    with pytest.raises(ModelError, match="positive"):
        full.with_bounds([1, 1, 1, 1, 1, 0])


def test_rigid_body_metric_gives_the_kinetic_energy_of_a_body_off_its_centre() -> None:
    # T = m |nu + Omega x r_G|^2 / 2 + Omega^T I_G Omega / 2, with J_b = I_G + m (|r|^2 I - r r^T)
    from models.vehicle import rigid_body_metric

    rng = np.random.default_rng(4)
    m, r = 12.0, np.array([0.05, -0.02, 0.1])
    I_G = np.diag([0.4, 1.5, 1.6])
    J_b = I_G + m * (r @ r * np.eye(3) - np.outer(r, r))
    G = rigid_body_metric(m, J_b, r)
    Vehicle("offset", m, G, np.zeros(6), 1.0, 1.0, r, r)  # symmetric positive definite
    for _ in range(10):
        nu, om = rng.standard_normal(3), rng.standard_normal(3)
        energy = 0.5 * m * np.sum((nu + np.cross(om, r)) ** 2) + 0.5 * om @ I_G @ om
        xi = np.concatenate([nu, om])
        assert np.isclose(0.5 * xi @ G @ xi, energy, rtol=1e-12)
