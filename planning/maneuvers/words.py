"""Words of trims and maneuvers whose displacements compose to a goal: the Dubins-like
search of the physical planner (Frazzoli, Dahleh & Feron 2005, a maneuver automaton).

Every word starts and ends on the ``straight`` trim.  A *turn block* ``X`` (``port`` or
``starboard``) is the maneuver straight-to-``X``, the turn ``X`` held for ``tau`` s and
the maneuver back: it turns by ``h_in + psi'_X tau + h_out``, where the two maneuvers
alone already turn by ``h_in + h_out`` (37 deg for the hard turns at the REMUS 100's
cruise, 12 deg for the gentle ones), so a block cannot turn less.  A *depth block*
(``dive`` or ``climb``) is the same with a straight dive or climb, its duration fixed
by the depth to change.  The words, in the
start's frame (``G``: the goal's planar pose relative to the start's):

- ``S``: a straight run (and the depth block), when the goal lies on the line ahead;
- ``S X S``: a straight run ``La``, a turn block, a straight run ``Lb``: the heading
  fixes ``tau`` (one value per number of whole loops), the position ``La, Lb`` (a 2x2
  linear system);
- ``X S Y``: a turn block, a straight run ``L``, a turn block: the heading fixes
  ``tau_2`` given ``tau_1``; ``tau_1`` is scanned and the cross-track residual's roots
  refined (false position, all brackets at once), ``L`` is then the along-track distance.

Each solution needs every duration ``>= 0``; the fastest is kept.  Goals too close for
the turns are reached the longer way (the ``X S Y`` words with a whole extra loop), not
refused.  A depth change smaller than one depth block's own (its two maneuvers change
depth too) is made by a dive and a climb block together.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from models.trims import TrimSolution
from planning.maneuvers.library import ManeuverLibrary
from planning.maneuvers.maneuver import Maneuver
from planning.maneuvers.poses import IDENTITY, PlanarPose, wrap_angle

Array = NDArray[np.float64]
Index = NDArray[np.intp]

TURN_SIDES = ("port", "starboard", "gentle port", "gentle starboard")
SCAN_POINTS = 361  # per scanned turn of one loop: 1 deg steps (roots refined after)
CROSS_TRACK_TOLERANCE_M = 1e-7  # a straight-ahead goal's lateral offset, for the ``S`` word
EXTRA_LOOPS = 1  # whole loops a turn may add to its least turn (the longer way)


@dataclass(frozen=True)
class Piece:
    """One part of a word: a trim held for ``duration_s`` (``maneuver`` ``None``), or a
    maneuver (its own duration)."""

    trim_name: str
    trim: TrimSolution
    duration_s: float
    maneuver: Maneuver | None = None

    @property
    def kind(self) -> str:
        return "trim" if self.maneuver is None else "maneuver"

    @property
    def name(self) -> str:
        return self.maneuver.name if self.maneuver is not None else self.trim_name

    @property
    def displacement(self) -> PlanarPose:
        if self.maneuver is not None:
            return self.maneuver.displacement
        return trim_displacement(self.trim, self.duration_s)


def trim_displacement(trim: TrimSolution, duration_s: float) -> PlanarPose:
    """Where ``trim`` held for ``duration_s`` (s) from the origin heading north ends."""
    position, heading = trim.pose_at(duration_s)
    return PlanarPose(float(position[0]), float(position[1]), float(position[2]), heading)


def compose_all(pieces: list[Piece] | tuple[Piece, ...]) -> PlanarPose:
    pose = IDENTITY
    for piece in pieces:
        pose = pose.compose(piece.displacement)
    return pose


@dataclass(frozen=True)
class Word:
    """A solved word: its pieces in order, their total duration (s) and its label."""

    label: str
    pieces: tuple[Piece, ...]

    @property
    def duration_s(self) -> float:
        return float(
            sum(p.duration_s if p.maneuver is None else p.maneuver.duration_s for p in self.pieces)
        )


def _block(library: ManeuverLibrary, name: str, tau_s: float) -> list[Piece]:
    """Straight-to-``name``, ``name`` held ``tau_s``, and back."""
    trims = library.trims
    return [
        Piece("straight", trims["straight"], 0.0, library.maneuver("straight", name)),
        Piece(name, trims[name], tau_s),
        Piece("straight", trims["straight"], 0.0, library.maneuver(name, "straight")),
    ]


def turn_block(library: ManeuverLibrary, name: str, tau_s: float) -> list[Piece]:
    """The block ``name`` (a turn, climb or dive) held ``tau_s`` (s): straight-to-``name``,
    ``name``, and back (its least turn, or depth change, at ``tau_s = 0``)."""
    return _block(library, name, tau_s)


def _straight(library: ManeuverLibrary, duration_s: float) -> Piece:
    return Piece("straight", library.trims["straight"], duration_s)


def depth_blocks(library: ManeuverLibrary, depth_change_m: float) -> list[Piece] | None:
    """Pieces that change the depth by ``depth_change_m`` (m, positive down) exactly;
    ``[]`` for none, ``None`` when the library cannot (no dive or climb trim)."""
    if abs(depth_change_m) < 1e-9:
        return []
    first, other = ("dive", "climb") if depth_change_m > 0 else ("climb", "dive")
    if not library.has(first):
        return None

    def own(name: str) -> float:  # the depth its two maneuvers change alone
        return compose_all(_block(library, name, 0.0)).down_m

    rate = library.trims[first].depth_rate_mps
    tau = (depth_change_m - own(first)) / rate
    if tau >= 0.0:
        return _block(library, first, tau)
    # smaller than one block's own change: the other way first, then this way
    if not library.has(other):
        return None
    back_rate = library.trims[other].depth_rate_mps
    # own(first) + rate tau_1 + own(other) = depth_change with tau_1 >= 0: the other block
    # at its least, this one to make up the rest
    tau_first = (depth_change_m - own(first) - own(other)) / rate
    if tau_first >= 0.0:
        return _block(library, other, 0.0) + _block(library, first, tau_first)
    tau_other = (depth_change_m - own(first) - own(other)) / back_rate
    return _block(library, other, tau_other) + _block(library, first, 0.0)


def _line_velocity(library: ManeuverLibrary) -> Array:
    """The straight run's horizontal velocity at heading 0 (m/s, north and east)."""
    return library.velocity_ned_mps("straight")[:2]


def straight_word(library: ManeuverLibrary, goal: PlanarPose, depth: list[Piece]) -> Word | None:
    """``S``: a straight run then the depth pieces, where the goal lies ahead on the
    straight run's line with the heading the depth pieces end on."""
    after = compose_all(depth)
    if abs(wrap_angle(goal.heading_rad - after.heading_rad)) > 1e-9:
        return None
    v = _line_velocity(library)
    rest = np.array([goal.north_m - after.north_m, goal.east_m - after.east_m])
    speed = float(np.linalg.norm(v))
    along = float(v @ rest) / speed
    cross = float(v[0] * rest[1] - v[1] * rest[0]) / speed
    if along < 0.0 or abs(cross) > CROSS_TRACK_TOLERANCE_M:
        return None
    return Word("S", (_straight(library, along / speed), *depth))


def _loops(library: ManeuverLibrary, side: str) -> float:
    """One whole loop of the turn ``side`` (s)."""
    return 2.0 * math.pi / abs(library.trims[side].turn_rate_rad_s)


def one_turn_words(library: ManeuverLibrary, goal: PlanarPose, depth: list[Piece]) -> list[Word]:
    """``S X S`` for each side: straight ``La``, the depth pieces, the turn block, straight
    ``Lb``."""
    words = []
    v = _line_velocity(library)
    for side in TURN_SIDES:
        if not library.has(side):
            continue
        rate = library.trims[side].turn_rate_rad_s
        fixed = compose_all(depth + _block(library, side, 0.0))
        needed = wrap_angle(goal.heading_rad - fixed.heading_rad)
        # rate tau = needed + 2 pi k, tau >= 0: the least and EXTRA_LOOPS more
        least = (needed / rate) % _loops(library, side)
        for loop in range(EXTRA_LOOPS + 1):
            tau = least + loop * _loops(library, side)
            middle = compose_all(depth + _block(library, side, tau))
            c, s = math.cos(middle.heading_rad), math.sin(middle.heading_rad)
            after_v = np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])
            A = np.column_stack([v, after_v])
            rhs = np.array([goal.north_m - middle.north_m, goal.east_m - middle.east_m])
            if abs(np.linalg.det(A)) < 1e-9 * float(v @ v):
                continue  # parallel lines: the ``S`` and ``X S Y`` words cover it
            la, lb = np.linalg.solve(A, rhs)
            if la < 0.0 or lb < 0.0:
                continue
            pieces = (
                _straight(library, la),
                *depth,
                *_block(library, side, tau),
                _straight(library, lb),
            )
            words.append(Word(f"S {side} S", pieces))
    return words


def _compose_rows(a: Array, b: Array) -> Array:
    """Row-wise :meth:`PlanarPose.compose` of ``(N, 4)`` poses (either may be one row,
    broadcast)."""
    c, s = np.cos(a[:, 3]), np.sin(a[:, 3])
    return np.column_stack(
        np.broadcast_arrays(
            a[:, 0] + c * b[:, 0] - s * b[:, 1],
            a[:, 1] + s * b[:, 0] + c * b[:, 1],
            a[:, 2] + b[:, 2],
            a[:, 3] + b[:, 3],
        )
    )


@dataclass(frozen=True)
class _Blocks:
    """Turn blocks, one a row: the maneuver into the turn and back out of it (``(N, 4)``
    planar displacements), the turn's velocity at heading 0 (``(N, 3)``, m/s, NED) and
    its rate (``(N,)``, rad/s, never 0)."""

    into: Array
    back: Array
    velocity: Array
    rate: Array

    def take(self, index: Index) -> _Blocks:
        return _Blocks(self.into[index], self.back[index], self.velocity[index], self.rate[index])


def _turn_blocks(library: ManeuverLibrary, sides: list[str]) -> _Blocks:
    def row(pose: PlanarPose) -> list[float]:
        return [pose.north_m, pose.east_m, pose.down_m, pose.heading_rad]

    return _Blocks(
        np.array([row(library.maneuver("straight", s).displacement) for s in sides]),
        np.array([row(library.maneuver(s, "straight").displacement) for s in sides]),
        np.array([library.velocity_ned_mps(s) for s in sides]),
        np.array([library.trims[s].turn_rate_rad_s for s in sides]),
    )


def _block_rows(blocks: _Blocks, tau: Array) -> Array:
    """Row ``i``: the turn block ``i`` held ``tau[i]`` (s), as a planar displacement (the
    turn's arc is :func:`trim_displacement`'s closed form)."""
    v, rate = blocks.velocity, blocks.rate
    a = rate * tau
    north = (v[:, 0] * np.sin(a) + v[:, 1] * (np.cos(a) - 1.0)) / rate
    east = (-v[:, 0] * (np.cos(a) - 1.0) + v[:, 1] * np.sin(a)) / rate
    arc = np.column_stack([north, east, v[:, 2] * tau, a])
    return _compose_rows(_compose_rows(blocks.into, arc), blocks.back)


@dataclass(frozen=True)
class _Pairs:
    """What the ``X S Y`` residual needs, one row per scanned ``tau1``: the first and the
    second turn block, the second's least turn (rad) and the depth pieces' displacement
    (one row)."""

    first: _Blocks
    second: _Blocks
    tail_heading_rad: Array
    depth: Array

    def take(self, index: Index) -> _Pairs:
        return _Pairs(
            self.first.take(index),
            self.second.take(index),
            self.tail_heading_rad[index],
            self.depth,
        )


def _residual(
    library: ManeuverLibrary, goal: PlanarPose, pairs: _Pairs, tau1: Array
) -> tuple[Array, Array, Array]:
    """For ``X S Y`` at each ``tau1`` (s, row by row of ``pairs``): the cross-track
    residual (m), the along-track length (m) and ``tau2`` (s, from the heading, with no
    whole turn added; may be negative).

    ``goal = head (x) line(L) (x) tail`` with ``head`` the first block and the depth
    pieces: in ``head``'s end frame the goal less the tail is ``L v``, the straight run's
    velocity times its duration, so its component across ``v`` must vanish.  The tail's
    horizontal displacement is periodic in ``tau2`` with the second turn's period (a
    level turn: its arc's north and east go with the sine and cosine of ``psi'_Y
    tau2``), so the residual and the length are the same for ``tau2`` and ``tau2`` plus
    any whole turns: one evaluation serves every count of them (the search evaluated
    them one count at a time, four to six times over, before)."""
    v = _line_velocity(library)
    speed = float(np.linalg.norm(v))
    head = _compose_rows(_block_rows(pairs.first, tau1), pairs.depth)
    tau2 = (goal.heading_rad - head[:, 3] - pairs.tail_heading_rad) / pairs.second.rate
    tail = _block_rows(pairs.second, tau2)
    # head^-1 (x) goal, row by row
    c, s = np.cos(head[:, 3]), np.sin(head[:, 3])
    dn, de = goal.north_m - head[:, 0], goal.east_m - head[:, 1]
    rest_n, rest_e = c * dn + s * de, -s * dn + c * de
    rn, re = rest_n - tail[:, 0], rest_e - tail[:, 1]
    along = (v[0] * rn + v[1] * re) / speed
    cross = (v[0] * re - v[1] * rn) / speed
    return cross, along, tau2


def _roots(
    f: Callable[[Array], Array], a: Array, b: Array, fa: Array, fb: Array, iterations: int = 40
) -> Array:
    """The roots of ``f`` in each bracket ``[a_i, b_i]`` (``f(a_i)``, ``f(b_i)`` of opposite
    signs), all at once: the Illinois variant of false position (superlinear, never
    leaves its bracket), to ``1e-12`` of the bracket's width."""
    a, b, fa, fb = (np.array(x, dtype=float) for x in (a, b, fa, fb))
    side = np.zeros(a.shape, dtype=np.intp)
    width = np.abs(b - a)
    c = 0.5 * (a + b)
    for _ in range(iterations):
        denominator = fb - fa
        c = np.where(
            denominator != 0.0, b - fb * (b - a) / np.where(denominator != 0.0, denominator, 1.0), c
        )
        fc = f(c)
        left = np.sign(fc) == np.sign(fa)
        # the end kept twice in a row has its value halved (Illinois)
        a, fa = np.where(left, c, a), np.where(left, fc, np.where(side == -1, 0.5 * fa, fa))
        b, fb = np.where(left, b, c), np.where(left, np.where(side == 1, 0.5 * fb, fb), fc)
        side = np.where(left, 1, -1)
        if np.all((np.abs(fc) < 1e-12) | (np.abs(b - a) < 1e-12 * width)):
            break
    return c


def two_turn_words(library: ManeuverLibrary, goal: PlanarPose, depth: list[Piece]) -> list[Word]:
    """``X S Y`` for each pair of sides: the turn block ``X`` (``tau1`` scanned over
    one loop and :data:`EXTRA_LOOPS` more), the depth pieces, a straight run, the turn
    block ``Y`` (``tau2`` from the heading, plus whole turns while it stays within
    ``EXTRA_LOOPS + 1`` periods).

    The cross-track residual does not depend on the whole turns ``k`` of the second
    block (:func:`_residual`), so each pair is scanned and its roots refined once; a
    bracket then gives a word for each ``k`` that keeps ``tau2`` within its range at
    both of its ends (the words, and so the fastest, of a scan and a refinement per
    ``k``).  Every pair's scan is one evaluation of the residual, and every bracket's
    refinement one evaluation an iteration (16 pairs: the per-call cost of numpy, not
    the arithmetic, was most of the search's time)."""
    sides = [s for s in TURN_SIDES if library.has(s)]
    if not sides:
        return []
    v = _line_velocity(library)
    speed = float(np.linalg.norm(v))
    blocks = _turn_blocks(library, sides)
    periods = 2.0 * math.pi / np.abs(blocks.rate)
    least_turns = _block_rows(blocks, np.zeros(len(sides)))[:, 3]
    first_index = np.repeat(np.arange(len(sides)), len(sides))
    second_index = np.tile(np.arange(len(sides)), len(sides))
    n = (EXTRA_LOOPS + 1) * SCAN_POINTS
    # one row per pair and scanned tau1, pair by pair
    taus = np.linspace(0.0, 1.0, n)[None, :] * ((EXTRA_LOOPS + 1) * periods[first_index])[:, None]
    row_first = np.repeat(first_index, n)
    row_second = np.repeat(second_index, n)
    depth_pose = compose_all(depth)
    d = [depth_pose.north_m, depth_pose.east_m, depth_pose.down_m, depth_pose.heading_rad]
    pairs = _Pairs(
        blocks.take(row_first), blocks.take(row_second), least_turns[row_second], np.array([d])
    )
    cross, along_s, base = (
        x.reshape(len(first_index), n) for x in _residual(library, goal, pairs, taus.ravel())
    )
    change = np.sign(cross[:, :-1]) != np.sign(cross[:, 1:])
    # a root whose straight run would go backwards is no word: skip the bracket when both
    # its ends say so by more than a metre
    change &= np.maximum(along_s[:, :-1], along_s[:, 1:]) > -1.0
    # the whole turns k for which tau2 = base + k period2 lies in [0, most] somewhere over
    # a pair's scan, and where it does so at both ends of a bracket
    period2 = periods[second_index]
    most = (EXTRA_LOOPS + 1) * period2
    k_lo = int(np.min(np.floor(-base.max(axis=1) / period2))) - 1
    k_hi = int(np.max(np.ceil((most - base.min(axis=1)) / period2))) + 1
    ks = np.arange(k_lo, k_hi + 1)
    shifted = base[:, None, :] + ks[None, :, None] * period2[:, None, None]
    valid = (shifted >= 0.0) & (shifted <= most[:, None, None])
    usable = valid[:, :, :-1] & valid[:, :, 1:] & change[:, None, :]
    pair_of, start_of = np.nonzero(usable.any(axis=1))
    if not pair_of.size:
        return []
    at = pair_of * n + start_of  # the brackets' left ends, as rows of the scan
    flat_taus, flat_cross = taus.ravel(), cross.ravel()
    bracketed = pairs.take(at)

    def cross_at(t: Array) -> Array:
        return _residual(library, goal, bracketed, t)[0]

    roots = _roots(cross_at, flat_taus[at], flat_taus[at + 1], flat_cross[at], flat_cross[at + 1])
    _, along_r, base_r = _residual(library, goal, bracketed, roots)
    words = []
    for p in range(len(first_index)):
        mine = np.flatnonzero(pair_of == p)
        if not mine.size:
            continue
        first, second = sides[first_index[p]], sides[second_index[p]]
        for row, k in enumerate(ks):
            for b in mine:
                tau2 = float(base_r[b]) + float(k) * float(period2[p])
                if not usable[p, row, start_of[b]] or along_r[b] < 0.0 or tau2 < 0.0:
                    continue
                pieces = (
                    *_block(library, first, float(roots[b])),
                    *depth,
                    _straight(library, float(along_r[b]) / speed),
                    *_block(library, second, tau2),
                )
                words.append(Word(f"{first} S {second}", pieces))
    return words


# the adjustment word's reach: a heading change, a sidestep and a depth change small
# enough for one OCP maneuver of ADJUSTMENT_S from the straight run back onto it
ADJUSTMENT_S = 20.0
ADJUSTMENT_MAX_HEADING_RAD = math.radians(20.0)
ADJUSTMENT_MAX_SIDESTEP_M = 3.0
ADJUSTMENT_MAX_DEPTH_M = 1.0


def adjustment_target(
    library: ManeuverLibrary, goal: PlanarPose
) -> tuple[float, PlanarPose] | None:
    """For ``S A``: the straight run's duration ``La`` (s) and the displacement of the
    adjustment ``A`` (:func:`.maneuver.solve_adjustment`) that ends on the goal, when the
    goal lies near enough to the straight run's line ahead; else ``None``."""
    v = _line_velocity(library)
    speed = float(np.linalg.norm(v))
    along = (v[0] * goal.north_m + v[1] * goal.east_m) / speed
    cross = (v[0] * goal.east_m - v[1] * goal.north_m) / speed
    reach = speed * ADJUSTMENT_S
    if (
        along < reach
        or abs(cross) > ADJUSTMENT_MAX_SIDESTEP_M
        or abs(wrap_angle(goal.heading_rad)) > ADJUSTMENT_MAX_HEADING_RAD
        or abs(goal.down_m) > ADJUSTMENT_MAX_DEPTH_M
    ):
        return None
    la = (along - reach) / speed
    start = trim_displacement(library.trims["straight"], la)
    return la, start.inverse().compose(goal)


def adjustment_word(library: ManeuverLibrary, la_s: float, adjustment: Maneuver) -> Word:
    """``S A``: the straight run for ``la_s`` then the solved adjustment."""
    straight = library.trims["straight"]
    return Word(
        "S adjustment", (_straight(library, la_s), Piece("straight", straight, 0.0, adjustment))
    )


def solve_words(library: ManeuverLibrary, goal: PlanarPose) -> tuple[list[Word], str]:
    """Every word found to ``goal`` (the planar pose relative to the start's), fastest
    first, and why there is none when the list is empty."""
    depth = depth_blocks(library, goal.down_m)
    if depth is None:
        side = "deeper" if goal.down_m > 0 else "shallower"
        return [], (
            f"the goal is {abs(goal.down_m):.3g} m {side} and the library has no "
            f"{'dive' if goal.down_m > 0 else 'climb'} within the control margin at "
            f"{library.options.cruise_rpm:g} rpm"
        )
    words: list[Word] = []
    straight = straight_word(library, goal, depth)
    if straight is not None:
        words.append(straight)
    words += one_turn_words(library, goal, depth)
    words += two_turn_words(library, goal, depth)
    words.sort(key=lambda w: w.duration_s)
    return words, "" if words else "no word of trims and maneuvers reaches the goal"


__all__ = [
    "ADJUSTMENT_S",
    "TURN_SIDES",
    "Piece",
    "Word",
    "adjustment_target",
    "adjustment_word",
    "compose_all",
    "depth_blocks",
    "solve_words",
    "trim_displacement",
    "turn_block",
]
