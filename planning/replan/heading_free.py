"""Words to a goal *position* (its heading free): the Dubins "turn, then straight" of the
maneuver library.

The words of :mod:`planning.maneuvers.words` end at a goal pose; with the heading free,
the fastest way to a point ahead or aside is a turn block ``X`` (straight-to-``X``, the
turn held ``tau`` s, back) and a straight run ``L`` along which the goal lies: two unknowns
``(tau, L)`` for the two horizontal equations.  ``tau`` is scanned over one loop (1 deg
steps) for a sign change of the goal's cross-track offset from the line the block ends
on, each root refined by Brent's method to 1e-12 s; ``L`` is then the along-track
distance (a root behind the line's start is no word).  The depth pieces
(:func:`~planning.maneuvers.words.depth_blocks`) come first; a goal dead ahead is the
straight run alone.  Frames: planar poses relative to the start's (m, NED; rad)."""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from planning.maneuvers.library import ManeuverLibrary
from planning.maneuvers.poses import PlanarPose
from planning.maneuvers.words import (
    TURN_SIDES,
    Piece,
    Word,
    compose_all,
    depth_blocks,
    trim_displacement,
)

SCAN_STEPS = 360  # over one loop of each turn
AHEAD_TOLERANCE_M = 1e-7  # a goal this close to the straight run's line is on it


def _block(library: ManeuverLibrary, side: str, tau_s: float) -> list[Piece]:
    straight = library.trims["straight"]
    return [
        Piece("straight", straight, 0.0, library.maneuver("straight", side)),
        Piece(side, library.trims[side], tau_s),
        Piece("straight", straight, 0.0, library.maneuver(side, "straight")),
    ]


def _offsets(library: ManeuverLibrary, end: PlanarPose, goal: PlanarPose) -> tuple[float, float]:
    """The goal's (along, cross) offset (m) from the straight run's line starting at
    ``end``."""
    v = library.velocity_ned_mps("straight")[:2]
    speed = float(np.linalg.norm(v))
    rest = end.inverse().compose(goal)
    along = (v[0] * rest.north_m + v[1] * rest.east_m) / speed
    cross = (v[0] * rest.east_m - v[1] * rest.north_m) / speed
    return float(along), float(cross)


def point_words(library: ManeuverLibrary, goal: PlanarPose) -> list[Word]:
    """Every ``X S`` word (and ``S``) to ``goal``'s position, fastest first
    (:mod:`.heading_free`); ``[]`` where the depth cannot change or none reaches it (a
    goal inside a turn's circle)."""
    depth = depth_blocks(library, goal.down_m)
    if depth is None:
        return []
    head = compose_all(depth)
    speed = float(np.linalg.norm(library.velocity_ned_mps("straight")[:2]))
    straight = library.trims["straight"]
    words = []
    along, cross = _offsets(library, head, goal)
    if along >= 0.0 and abs(cross) <= AHEAD_TOLERANCE_M:
        words.append(Word("S", (*depth, Piece("straight", straight, along / speed))))
    for side in TURN_SIDES:
        if not library.has(side):
            continue
        loop = 2.0 * math.pi / abs(library.trims[side].turn_rate_rad_s)
        into = library.maneuver("straight", side).displacement
        back = library.maneuver(side, "straight").displacement

        def offsets(
            tau: float, side: str = side, into: PlanarPose = into, back: PlanarPose = back
        ) -> tuple[float, float]:
            turn = trim_displacement(library.trims[side], tau)
            return _offsets(library, head.compose(into).compose(turn).compose(back), goal)

        taus = np.linspace(0.0, loop, SCAN_STEPS + 1)
        crosses = np.array([offsets(float(t))[1] for t in taus])
        for k in np.flatnonzero(np.sign(crosses[:-1]) * np.sign(crosses[1:]) < 0):
            tau = float(brentq(lambda t: offsets(t)[1], taus[k], taus[k + 1], xtol=1e-12))
            run = offsets(tau)[0]
            if run < 0.0:
                continue
            pieces = (*depth, *_block(library, side, tau), Piece("straight", straight, run / speed))
            words.append(Word(f"{side} S", pieces))
    words.sort(key=lambda w: w.duration_s)
    return words


__all__ = ["point_words"]
