"""A ROS ``nav_msgs/Path`` of a route as YAML (``ros-path.yaml``).

ROS 2 message YAML (as ``ros2 topic pub`` takes it): ``header`` (``stamp`` ``sec``,
``nanosec``; ``frame_id``) and ``poses``, a list of ``geometry_msgs/PoseStamped``.
REP 103: the frame is ENU, ``x`` east, ``y`` north, ``z`` up (so ``z = -depth``), and
the body frame FLU (x forward, y left, z up); the orientations are the planned ones,
turned from NED/FRD into ENU/FLU.  ``frame_id`` is ``map``, a local ENU frame whose
origin is the route's (given in the comments at the top, with the route's notes);
stamps are seconds from the start of the route (add the start time before
publishing).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.spatial.transform import Rotation

from missions.route import Route

FRAME_ID = "map"
NED_TO_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])


def _quaternions_xyzw(rotations: np.ndarray) -> np.ndarray:
    """ROS ``(x, y, z, w)`` of ``(N, 3, 3)`` rotation matrices, ``w >= 0``."""
    q = Rotation.from_matrix(rotations).as_quat()
    return np.where(q[:, 3:4] < 0, -q, q)


def _stamp(t: float) -> dict[str, int]:
    # whole nanoseconds first: rounding the fraction alone turned 399.99999999995 s
    # into 399 s and 10^9 ns, wrapped to 399 s
    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return {"sec": int(sec), "nanosec": int(nanosec)}


def _flow(mapping: Mapping[str, object]) -> str:
    return "{" + ", ".join(f"{k}: {v}" for k, v in mapping.items()) + "}"


def ros_path(route: Route) -> str:
    """The YAML document (text; written line by line, one pose in four lines of flow
    mappings: PyYAML's representer took 3 s for 4500 poses)."""
    t0 = float(route.t_s[0])
    q = route.quaternion / np.linalg.norm(route.quaternion, axis=1, keepdims=True)
    r_ned_frd = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()  # (w, x, y, z) -> scipy
    enu = _quaternions_xyzw(NED_TO_ENU @ r_ned_frd @ FLU_TO_FRD)
    o = route.origin
    lines = [
        f"# nav_msgs/Path of {route.name} (auvplan)",
        f"# frame_id '{FRAME_ID}': ENU (REP 103) at latitude {o.latitude_deg:.9f} deg, "
        f"longitude {o.longitude_deg:.9f} deg, z up from the sea surface (z = -depth)",
        "# body frame FLU; stamps are seconds from the start of the route",
        *(f"# {note}" for note in route.notes),
        "header:",
        f"  stamp: {_flow(_stamp(0.0))}",
        f"  frame_id: {FRAME_ID}",
        "poses:",
    ]
    for (north, east, depth), (qx, qy, qz, qw), t in zip(
        route.position_ned, enu, route.t_s, strict=True
    ):
        stamp = _flow(_stamp(float(t) - t0))
        position = {
            "x": round(float(east), 3),
            "y": round(float(north), 3),
            "z": round(-float(depth), 3),
        }
        orientation = {"x": float(qx), "y": float(qy), "z": float(qz), "w": float(qw)}
        lines += [
            f"- header: {{stamp: {stamp}, frame_id: {FRAME_ID}}}",
            "  pose:",
            f"    position: {_flow(position)}",
            f"    orientation: {_flow(orientation)}",
        ]
    return "\n".join(lines) + "\n"
