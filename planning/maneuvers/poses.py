"""Planar poses ``(north, east, down, heading)`` and the symmetry that places a motion
anywhere.

The dynamics of a vehicle in still water, away from the surface and the bottom, do not
change under a horizontal translation, a change of depth or a yaw (heading) about the
vertical: a motion solved once, starting at the origin heading north, is a motion
everywhere after ``x -> (p0 + Rz(psi0) x, psi0 + psi)``.  So a trim or a maneuver is
kept as its displacement, a :class:`PlanarPose` (m, NED; rad, about NED down, positive
to starboard), and composed as rigid motions of the horizontal plane times the depth.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from models.se3 import quaternion_to_rotation, rotation_to_euler_zyx
from models.trajectory import Trajectory

Array = NDArray[np.float64]


@dataclass(frozen=True)
class PlanarPose:
    """A position (m, NED) and a heading (rad, about down, from north to east)."""

    north_m: float
    east_m: float
    down_m: float
    heading_rad: float

    @property
    def position(self) -> Array:
        return np.array([self.north_m, self.east_m, self.down_m])

    def compose(self, other: PlanarPose) -> PlanarPose:
        """``self`` then ``other`` (``other`` in the frame ``self`` ends in)."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return PlanarPose(
            self.north_m + c * other.north_m - s * other.east_m,
            self.east_m + s * other.north_m + c * other.east_m,
            self.down_m + other.down_m,
            self.heading_rad + other.heading_rad,
        )

    def inverse(self) -> PlanarPose:
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return PlanarPose(
            -(c * self.north_m + s * self.east_m),
            -(-s * self.north_m + c * self.east_m),
            -self.down_m,
            -self.heading_rad,
        )

    def heading_difference(self, other: PlanarPose) -> float:
        """``other``'s heading less this one's, wrapped to ``(-pi, pi]`` (rad)."""
        return wrap_angle(other.heading_rad - self.heading_rad)


IDENTITY = PlanarPose(0.0, 0.0, 0.0, 0.0)


def wrap_angle(angle_rad: float) -> float:
    """``angle_rad`` in ``(-pi, pi]``."""
    wrapped = math.remainder(angle_rad, 2.0 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def place_trajectory(trajectory: Trajectory, at: PlanarPose, t0_s: float) -> Trajectory:
    """``trajectory`` (starting at the origin heading north, or anywhere: it is moved
    rigidly) moved by ``at`` and shifted to start at ``t0_s``.  Body velocities and
    commands are unchanged (a symmetry of the dynamics)."""
    c, s = math.cos(at.heading_rad), math.sin(at.heading_rad)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    position = trajectory.position @ rotation.T + at.position
    turned = Rotation.from_euler("z", at.heading_rad) * Rotation.from_quat(
        trajectory.quaternion, scalar_first=True
    )
    quaternion = np.asarray(turned.as_quat(canonical=True, scalar_first=True), dtype=float)
    return Trajectory(
        t_s=trajectory.t_s - trajectory.t_s[0] + t0_s,
        position=position,
        quaternion=quaternion,
        velocity=trajectory.velocity.copy(),
        controls=trajectory.controls.copy(),
    )


def planar_pose_of_state(x: Array) -> PlanarPose:
    """The position and heading of a 13-state (its roll and pitch dropped)."""
    heading = float(rotation_to_euler_zyx(quaternion_to_rotation(x[3:7]))[2])
    return PlanarPose(float(x[0]), float(x[1]), float(x[2]), heading)


__all__ = [
    "IDENTITY",
    "PlanarPose",
    "place_trajectory",
    "planar_pose_of_state",
    "wrap_angle",
]
