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

import math

import numpy as np
import yaml

from missions.route import Route
from models.se3 import quaternion_to_rotation

FRAME_ID = "map"
NED_TO_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
FLU_TO_FRD = np.diag([1.0, -1.0, -1.0])


def _quaternion_xyzw(rotation: np.ndarray) -> dict[str, float]:
    """ROS ``(x, y, z, w)`` of a rotation matrix (Shepperd's method, w >= 0)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    return {"x": float(x), "y": float(y), "z": float(z), "w": float(w)}


def _stamp(t: float) -> dict[str, int]:
    sec = math.floor(t)
    return {"sec": int(sec), "nanosec": int(round((t - sec) * 1e9)) % 1_000_000_000}


def ros_path(route: Route) -> str:
    """The YAML document (text)."""
    poses = []
    t0 = float(route.t_s[0])
    for p, q, t in zip(route.position_ned, route.quaternion, route.t_s, strict=True):
        north, east, depth = (float(v) for v in p)
        r_enu_flu = NED_TO_ENU @ quaternion_to_rotation(q / np.linalg.norm(q)) @ FLU_TO_FRD
        poses.append(
            {
                "header": {"stamp": _stamp(float(t) - t0), "frame_id": FRAME_ID},
                "pose": {
                    "position": {"x": round(east, 3), "y": round(north, 3), "z": round(-depth, 3)},
                    "orientation": _quaternion_xyzw(r_enu_flu),
                },
            }
        )
    doc = {"header": {"stamp": _stamp(0.0), "frame_id": FRAME_ID}, "poses": poses}
    o = route.origin
    head = [
        f"# nav_msgs/Path of {route.name} (auvplan)",
        f"# frame_id '{FRAME_ID}': ENU (REP 103) at latitude {o.latitude_deg:.9f} deg, "
        f"longitude {o.longitude_deg:.9f} deg, z up from the sea surface (z = -depth)",
        "# body frame FLU; stamps are seconds from the start of the route",
        *(f"# {note}" for note in route.notes),
    ]
    return "\n".join(head) + "\n" + yaml.safe_dump(doc, sort_keys=False)
