"""The ``X S Y`` word search (``planning.maneuvers.words.two_turn_words``) against a
brute-force search written here from first principles.

The truth: planar poses as a complex position and a heading, composed as ``z1 +
exp(i psi1) z2``; a trim's arc as the integral ``(v_n + i v_e) (exp(i r tau) - 1) / (i
r)`` of its velocity turning at rate ``r``; a maneuver's displacement from its last
sample (not its stored ``displacement``); ``tau1`` scanned five times finer than the
search does, every sign change of the cross-track residual refined by scipy's
``brentq``, and ``tau2`` taken for every whole number of the second turn's loops within
the search's range (:data:`~planning.maneuvers.words.EXTRA_LOOPS` more than its
least).  The search's fastest word of each pair must be the brute force's, to 1e-6 s,
and each of its words one of the brute force's (the search evaluates the residual once
for all whole loops of the second turn, where it did so once per loop count before).
"""

from __future__ import annotations

import cmath
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.optimize import brentq

from models.plant import Plant
from models.remus100 import remus100_actuators, remus100_vehicle
from models.se3 import quaternion_to_rotation, rotation_to_euler_zyx
from planning.maneuvers.library import LibraryOptions, ManeuverLibrary, maneuver_library
from planning.maneuvers.maneuver import Maneuver
from planning.maneuvers.poses import PlanarPose
from planning.maneuvers.words import (
    EXTRA_LOOPS,
    SCAN_POINTS,
    TURN_SIDES,
    depth_blocks,
    two_turn_words,
)

FINER = 5  # the brute force's scan, against the search's


@pytest.fixture(scope="module")
def library(tmp_path_factory: pytest.TempPathFactory) -> ManeuverLibrary:
    plant = Plant(remus100_vehicle(), remus100_actuators("remus100-fins"), "viscous")
    # the workers' shared cache folder, as tests/planning/test_maneuvers.py has it
    folder: Path = tmp_path_factory.getbasetemp().parent / "maneuver-library"
    return maneuver_library(plant, LibraryOptions(), cache_dir=folder)


def _end_of(maneuver: Maneuver) -> tuple[complex, float]:
    """A maneuver's last sample relative to its first: complex position (north + i
    east, in the first sample's heading frame) and heading change (rad)."""
    states = maneuver.trajectory.states

    def heading(x: np.ndarray) -> float:
        return float(rotation_to_euler_zyx(quaternion_to_rotation(x[3:7]))[2])

    h0 = heading(states[0])
    offset = complex(states[-1][0] - states[0][0], states[-1][1] - states[0][1])
    return cmath.exp(-1j * h0) * offset, heading(states[-1]) - h0


def _maneuver_pose(library: ManeuverLibrary, start: str, end: str) -> tuple[complex, float]:
    return _end_of(library.maneuver(start, end))


def _then(a: tuple[Any, Any], b: tuple[Any, Any]) -> tuple[Any, Any]:
    """Planar poses composed: ``a`` then ``b`` (complex positions, headings; arrays
    broadcast)."""
    return a[0] + np.exp(1j * a[1]) * b[0], a[1] + b[1]


def _velocity(library: ManeuverLibrary, name: str) -> complex:
    v = library.trims[name].velocity_ned_mps
    return complex(v[0], v[1])


class Blocks:
    """A turn block's displacement for durations ``tau`` (an array), the maneuvers'
    ends read once."""

    def __init__(self, library: ManeuverLibrary) -> None:
        self.library = library
        self.ends = {key: _end_of(m) for key, m in library.maneuvers.items()}

    def block(self, name: str, tau: Any) -> tuple[Any, Any]:
        r = self.library.trims[name].turn_rate_rad_s
        arc = (_velocity(self.library, name) * (np.exp(1j * r * tau) - 1.0) / (1j * r), r * tau)
        return _then(_then(self.ends[("straight", name)], arc), self.ends[(name, "straight")])


def _depth(library: ManeuverLibrary, down_m: float) -> tuple[tuple[complex, float], float]:
    """The depth pieces' planar displacement and duration (s)."""
    pose: tuple[Any, Any] = (0j, 0.0)
    duration = 0.0
    for piece in depth_blocks(library, down_m) or []:
        if piece.maneuver is None:
            assert abs(piece.trim.turn_rate_rad_s) < 1e-12  # a straight climb or dive
            pose = _then(pose, (_velocity(library, piece.trim_name) * piece.duration_s, 0.0))
            duration += piece.duration_s
        else:
            pose = _then(pose, _end_of(piece.maneuver))
            duration += piece.maneuver.duration_s
    return pose, duration


def brute_force(blocks: Blocks, goal: PlanarPose, first: str, second: str) -> list[float]:
    """Durations (s) of every ``first S second`` word to ``goal``, by the module
    docstring's search."""
    library = blocks.library
    v = _velocity(library, "straight")
    target = complex(goal.north_m, goal.east_m)
    depth, depth_s = _depth(library, goal.down_m)
    r1 = library.trims[first].turn_rate_rad_s
    r2 = library.trims[second].turn_rate_rad_s
    period1, period2 = 2 * math.pi / abs(r1), 2 * math.pi / abs(r2)
    tail_least = float(blocks.block(second, 0.0)[1])
    maneuvers_s = sum(
        library.maneuver(*pair).duration_s
        for pair in (
            ("straight", first),
            (first, "straight"),
            ("straight", second),
            (second, "straight"),
        )
    )

    def parts(tau1: Any) -> tuple[Any, Any, Any]:
        head = _then(blocks.block(first, tau1), depth)
        base = (goal.heading_rad - head[1] - tail_least) / r2
        w = np.exp(-1j * head[1]) * (target - head[0]) - blocks.block(second, base)[0]
        along = v.conjugate() * w
        return along.imag / abs(v), along.real / abs(v) ** 2, base

    n = FINER * (EXTRA_LOOPS + 1) * SCAN_POINTS
    taus = np.linspace(0.0, (EXTRA_LOOPS + 1) * period1, n)
    cross = parts(taus)[0]
    durations = []
    for j in np.flatnonzero(np.sign(cross[:-1]) != np.sign(cross[1:])):
        tau1 = brentq(lambda t: float(parts(t)[0]), taus[j], taus[j + 1], xtol=1e-13, rtol=1e-15)
        _, length_s, base = (float(x) for x in parts(tau1))
        if length_s < 0.0:
            continue
        for k in range(-10, 11):
            tau2 = base + k * period2
            if 0.0 <= tau2 <= (EXTRA_LOOPS + 1) * period2:
                durations.append(maneuvers_s + depth_s + tau1 + length_s + tau2)
    return sorted(durations)


GOALS = [
    PlanarPose(100.0, 40.0, 5.0, 0.0),  # the benchmark's transition
    PlanarPose(60.0, 15.0, 0.0, 0.0),  # a lane change
    PlanarPose(30.0, 0.0, 0.0, math.pi),  # a turn-around
    PlanarPose(10.0, 10.0, 0.0, math.pi),  # too close: the longer way
    PlanarPose(-40.0, 20.0, 0.0, -math.pi / 2),  # behind
    PlanarPose(-75.0, -120.0, 0.0, 2.2),
]


@pytest.mark.parametrize("goal", GOALS)
def test_the_search_finds_the_fastest_two_turn_word_of_every_pair(library, goal):
    found = two_turn_words(library, goal, depth_blocks(library, goal.down_m) or [])
    blocks = Blocks(library)
    assert found
    for first in TURN_SIDES:
        for second in TURN_SIDES:
            label = f"{first} S {second}"
            mine = sorted(w.duration_s for w in found if w.label == label)
            truth = brute_force(blocks, goal, first, second)
            assert bool(mine) == bool(truth), (label, mine[:3], truth[:3])
            if not truth:
                continue
            # the fastest the same; every word found is one of the truth's
            assert mine[0] == pytest.approx(truth[0], abs=1e-6), label
            for d in mine:
                assert min(abs(d - t) for t in truth) < 1e-6, (label, d)
