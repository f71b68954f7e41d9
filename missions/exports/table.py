"""A sampled trajectory as rows of arrays: what every file writer reads.

A plan, a refinement or a survey leaves the planners as a :class:`TrajectoryTable`:
times, NED positions, attitudes, body velocities and controls, one row per sample.
The writers in :mod:`missions.exports` turn it into files; none of them knows HTTP.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from models.se3 import quaternion_to_rotation, rotation_to_euler_zyx

Array = NDArray[np.float64]

VELOCITY_COLUMNS = ("u_mps", "v_mps", "w_mps", "p_radps", "q_radps", "r_radps")


@dataclass(frozen=True)
class TrajectoryTable:
    """Rows are samples: ``t_s (N,)``, NED ``position (N, 3)`` (m), quaternions
    ``(N, 4)`` ``(w, x, y, z)`` body to NED, body ``velocity (N, 6)``, ``controls (N, m)``
    in ``control_units``.  ``breaks_s`` marks segment boundaries on the figure.
    ``closed_loop_position (N, 3)`` is the nominal closed-loop flight at the samples and
    ``gain_t_s (G,)``, ``gains (G, m, 12)`` the tracking gains, where the response has
    them."""

    t_s: Array
    position: Array
    quaternion: Array
    velocity: Array
    controls: Array
    control_names: tuple[str, ...]
    control_units: tuple[str, ...]
    title: str = ""
    breaks_s: tuple[float, ...] = field(default_factory=tuple)
    closed_loop_position: Array | None = None
    gain_t_s: Array | None = None
    gains: Array | None = None

    @classmethod
    def from_result(
        cls, result: dict[str, Any], units: Sequence[str], title: str
    ) -> TrajectoryTable:
        """The table of a plan or refinement response (its ``samples``); segment starts,
        where the response has segments, become the breaks of the figure."""
        samples = result["samples"]
        names = result["input_names"]
        closed = (result.get("verification") or {}).get("closed_loop") or {}
        flown = closed.get("nominal_position") or None
        tracking = result.get("tracking") or {}
        gains = tracking.get("gains") or None
        return cls.from_lists(
            samples["t_s"],
            samples["position"],
            samples["quaternion"],
            samples["velocity"],
            samples["controls"],
            names,
            units if len(units) == len(names) else None,
            title=title,
            breaks_s=tuple(float(s["t_start_s"]) for s in result.get("segments", [])[1:]),
            closed_loop_position=None if flown is None else np.asarray(flown, dtype=float),
            gain_t_s=None if gains is None else np.asarray(tracking["t_s"], dtype=float),
            gains=None if gains is None else np.asarray(gains, dtype=float),
        )

    @classmethod
    def from_lists(
        cls,
        t_s: Sequence[float],
        position: Sequence[Sequence[float]],
        quaternion: Sequence[Sequence[float]] | None,
        velocity: Sequence[Sequence[float]] | None,
        controls: Sequence[Sequence[float]] | None,
        control_names: Sequence[str],
        control_units: Sequence[str] | None = None,
        **kwargs: Any,
    ) -> TrajectoryTable:
        n = len(t_s)
        m = len(control_names)
        table = cls(
            t_s=np.asarray(t_s, dtype=float).reshape(n),
            position=np.asarray(position, dtype=float).reshape(n, 3),
            quaternion=(
                np.tile([1.0, 0, 0, 0], (n, 1))
                if quaternion is None
                else np.asarray(quaternion, dtype=float).reshape(n, 4)
            ),
            velocity=(
                np.full((n, 6), np.nan)
                if velocity is None
                else np.asarray(velocity, dtype=float).reshape(n, 6)
            ),
            controls=(
                np.zeros((n, 0)) if controls is None else np.asarray(controls, float).reshape(n, m)
            ),
            control_names=tuple(control_names),
            control_units=tuple(control_units) if control_units is not None else ("",) * m,
            **kwargs,
        )
        return table

    @property
    def euler_deg(self) -> Array:
        """``(N, 3)`` ZYX ``(roll, pitch, yaw)`` in degrees."""
        out = np.empty((len(self.t_s), 3))
        for k, q in enumerate(self.quaternion):
            norm = np.linalg.norm(q)
            if not np.isfinite(norm) or norm == 0:
                out[k] = np.nan
                continue
            out[k] = np.degrees(rotation_to_euler_zyx(quaternion_to_rotation(q / norm)))
        return out
