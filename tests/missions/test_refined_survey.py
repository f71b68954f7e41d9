"""The pieces of a refined survey that need no solve: which turns are congruent, how a
refined turn is moved onto a congruent one, and where the moved poses are.  (The solves
themselves, through the API: tests/service/test_refined_survey.py.)"""

from __future__ import annotations

import math

import numpy as np

from missions.refined_survey import congruence_key, congruent, move_trajectory
from models.actuators import torpedo_inputs
from models.plant import Plant
from models.se3 import (
    euler_zyx_to_rotation,
    quaternion_to_rotation,
    se3_compose,
    se3_from_parts,
)
from models.trajectory import Trajectory
from models.vehicle import remus100_paper


def pose(north: float, east: float, yaw: float, depth: float = 10.0) -> np.ndarray:
    return se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, yaw), [north, east, depth])


def plant(current: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Plant:
    vehicle = remus100_paper()
    return Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"), "viscous", current)


def test_translated_turns_are_congruent_and_mirror_images_are_not() -> None:
    still = plant()
    first = congruence_key(still, pose(20, 0, 0), pose(20, 30, math.pi))
    assert congruent(congruence_key(still, pose(20, 60, 0), pose(20, 90, math.pi)), first)
    # a turn rotated about the vertical, with no current, is congruent too
    turned = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, 0.7), [5.0, -3.0, 0.0])
    a, b = se3_compose(turned, pose(20, 0, 0)), se3_compose(turned, pose(20, 30, math.pi))
    assert congruent(congruence_key(still, a, b), first)
    # the mirror image (the next lane to port of the start) is another problem
    assert not congruent(congruence_key(still, pose(0, 30, math.pi), pose(0, 60, 0)), first)


def test_turns_that_differ_by_rounding_are_congruent() -> None:
    """The GeoJSON example's turns on one side differ by 3e-14 m and in a rotation entry
    of -6e-18 against 0: keys rounded to 1e-9 and compared as bytes told ``-0.0`` from
    ``0.0``, and four congruent turns were solved as two problems."""
    still = plant()
    a, b = pose(20, 0, 0), pose(20, 30, math.pi)
    b[0, 1] = 6e-18  # the rounding of a survey's own pose arithmetic
    first = congruence_key(still, a, b)
    moved_a, moved_b = pose(20, 60, 0), pose(20, 90, math.pi)
    moved_b[0, 1] = -6e-18
    moved_b[0, 3] += 3e-14
    assert congruent(congruence_key(still, moved_a, moved_b), first)
    # a millimetre is another turn
    moved_b[0, 3] += 1e-3
    assert not congruent(congruence_key(still, moved_a, moved_b), first)


def test_a_current_breaks_the_congruence_of_turns_headed_differently() -> None:
    """In a current from the east the north-to-south turn and its translate share the
    body-frame current; the same turn rotated by 90 deg does not."""
    east = plant((0.0, -0.2, 0.0))
    first = congruence_key(east, pose(20, 0, 0), pose(20, 30, math.pi))
    assert congruent(congruence_key(east, pose(20, 60, 0), pose(20, 90, math.pi)), first)
    turned = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, math.pi / 2), np.zeros(3))
    a, b = se3_compose(turned, pose(20, 0, 0)), se3_compose(turned, pose(20, 30, math.pi))
    assert not congruent(congruence_key(east, a, b), first)


def test_a_moved_trajectory_is_the_rigid_motion_of_every_pose() -> None:
    rng = np.random.default_rng(3)
    n = 7
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    traj = Trajectory(
        t_s=np.linspace(0.0, 6.0, n),
        position=rng.normal(size=(n, 3)),
        quaternion=q,
        velocity=rng.normal(size=(n, 6)),
        controls=rng.normal(size=(n, 2)),
    )
    motion = se3_from_parts(euler_zyx_to_rotation(0.1, -0.2, 2.5), [3.0, -4.0, 1.0])
    moved = move_trajectory(traj, motion)
    for k in range(n):
        expected = se3_compose(motion, traj.pose(k))  # 4x4 products, independently
        assert np.allclose(moved.position[k], expected[:3, 3], atol=1e-12)
        assert np.allclose(quaternion_to_rotation(moved.quaternion[k]), expected[:3, :3])
    # body velocities, controls and times do not change; the quaternion's sign stays
    # continuous along the samples
    assert np.array_equal(moved.velocity, traj.velocity)
    assert np.array_equal(moved.controls, traj.controls)
    assert np.array_equal(moved.t_s, traj.t_s)
    assert np.all(np.einsum("ij,ij->i", moved.quaternion[1:], moved.quaternion[:-1]) >= 0)


def test_a_surveys_planning_cache_does_not_tell_minus_zero_from_zero() -> None:
    """The survey plans congruent legs once (``missions.survey._key``, rounded bytes): a
    rotation entry of -6e-18 against 6e-18 both round to zero, and must be one key."""
    from missions.survey import _key

    a, b = pose(20, 30, math.pi), pose(20, 30, math.pi)
    a[0, 1], b[0, 1] = 6e-18, -6e-18
    assert _key(a, None) == _key(b, None)
    assert _key(a, a[:3, :3]) == _key(b, b[:3, :3])
    b[0, 3] += 1e-6
    assert _key(a, None) != _key(b, None)
