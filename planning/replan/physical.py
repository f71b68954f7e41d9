"""The re-plan of the physical vehicle: from where the vehicle is (moving, its commands
in effect) and the actuator set as it now is (a fin pair jammed or lost, the propeller
lost), to a goal, or the answer that says what can no longer be reached and what the
safe alternative is.

Frames and units: poses 4x4 (rotation body to NED, position NED in m); the start's body
velocity ``(u, v, w, p, q, r)`` in m/s and rad/s (body frame); commands SI inside (rad/s,
rad), in the actuator set's order; headings about NED down from north (rad).

The physical vehicle (:func:`replan_physical`):

- every plan from a moving start begins with a *recovery*: an OCP maneuver from the given
  state onto the trim the rest of the plan starts on (the straight run with every
  actuator working, the loiter turn with the rudder jammed), ending where the vehicle
  flown onto the trim by an LQR on its roll, pitch and velocity settles, warm-started
  from that flight (:mod:`.recovery`).  The closed-loop flights start from the given
  state: it is the reference's first sample;
- with every actuator working, the word of trims and maneuvers of
  :mod:`planning.maneuvers` follows (a goal with its heading free: the fastest of a turn
  block and a straight run to the point, :mod:`.heading_free`, and the pose words at
  eight headings);
- with the rudder jammed (or lost) there is no straight run: every remaining trim turns
  the same way on a circle of nearly the same radius at every rpm and depth rate
  (:func:`crippled_analysis`, ``docs/replanning.md``).  A goal on the loiter circle is
  reached on it; any other is ``unreachable``, with the motions lost, the goals still
  reachable, and the alternatives: the loiter circle (flown in closed loop), its point
  nearest the goal, and the surface (the propeller stopped, the positively buoyant
  vehicle rises: the rate simulated on the full model).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from models.physical_actuators import (
    DEG_PER_RAD,
    FinPair,
    PhysicalActuatorSet,
    Propeller,
    physical_actuator_set,
)
from models.plant import Plant
from models.remus100 import rudder
from models.se3 import euler_zyx_to_rotation, rotation_to_euler_zyx, rotation_to_quaternion
from models.trims import TrimSolution, solve_trim
from planning.maneuvers.library import LibraryError, ManeuverLibrary, maneuver_library
from planning.maneuvers.maneuver import (
    Maneuver,
)
from planning.maneuvers.planner import (
    PhysicalPlan,
    PhysicalPlanOptions,
    fly_words,
    planar,
    unreachable_plan,
)
from planning.maneuvers.poses import PlanarPose, wrap_angle
from planning.maneuvers.words import Piece, Word, compose_all, solve_words, trim_displacement
from planning.replan.heading_free import point_words
from planning.replan.recovery import solve_recovery

Array = NDArray[np.float64]
ReplanStatus = Literal["planned", "unflyable", "unreachable"]
AlternativeKind = Literal["loiter", "nearest", "surface"]

RECOVERY_INTERVALS_PER_S = 5.0  # as the library's maneuvers
# onto a jammed turn: 26 IPOPT iterations on 60 intervals (1.9 s warm), 27 on 36 (1.2 s),
# the loiter's closed loop as good
CRIPPLED_INTERVALS_PER_S = 3.0
HEADING_CANDIDATES = 8  # a free heading: the bearing to the goal and 45 deg steps
ON_CIRCLE_TOLERANCE_M = 0.5  # a goal this close to the loiter circle is on it
SURFACE_SIMULATION_S = 120.0  # propeller stopped: the rise settles within a minute
RPM_SCAN = (1150.0, 1250.0, 1350.0, 1450.0)  # the crippled trims' radii against rpm


@dataclass(frozen=True)
class MovingStart:
    """Where the vehicle is: ``pose`` (4x4, NED), its body ``velocity`` ``(u, v, w, p, q,
    r)`` (m/s, rad/s; ``None``: on the trim the plan starts on) and the ``commands`` in
    effect (SI, the set's order; ``None``: the trim's)."""

    pose: Array
    velocity: Array | None = None
    commands: Array | None = None

    def local_state(self) -> Array:
        """The state (13) at the origin with the start's roll and pitch and heading 0:
        the recovery is solved there and placed at the start (:mod:`.poses`)."""
        roll, pitch, _ = rotation_to_euler_zyx(np.asarray(self.pose, dtype=float)[:3, :3])
        x = np.zeros(13)
        x[3:7] = rotation_to_quaternion(euler_zyx_to_rotation(float(roll), float(pitch), 0.0))
        assert self.velocity is not None
        x[7:13] = self.velocity
        return x


@dataclass(frozen=True)
class Alternative:
    """A safe alternative where the goal cannot be reached: ``kind`` ``loiter`` (the
    circle the vehicle can hold), ``nearest`` (the reachable point nearest the goal) or
    ``surface`` (the propeller stopped); ``position_m`` (NED) where it is or ends,
    ``radius_m``, ``turn_rate_rad_s``, ``depth_rate_mps`` (positive down) and
    ``duration_s`` where they apply; ``flown``: its closed loop was flown and held."""

    kind: AlternativeKind
    description: str
    position_m: Array | None = None
    radius_m: float | None = None
    turn_rate_rad_s: float | None = None
    depth_rate_mps: float | None = None
    duration_s: float | None = None
    flown: bool | None = None


@dataclass(frozen=True)
class CrippledAnalysis:
    """What the actuator set as it now is still does: ``failures`` (what is jammed or
    missing), ``lost`` and ``remaining`` (motions, in words), ``trims`` (name to trim,
    the remaining ones measured), ``radii_m`` (rpm to the level turn's radius) and
    ``reachable`` (which goals remain reachable)."""

    failures: tuple[str, ...]
    lost: tuple[str, ...]
    remaining: tuple[str, ...]
    trims: dict[str, TrimSolution] = field(default_factory=dict)
    radii_m: dict[float, float] = field(default_factory=dict)
    reachable: str = ""


@dataclass(frozen=True)
class Replan:
    """The re-plan's answer: ``status``, ``reason``, the ``plan`` (the physical plan, its
    reference starting at the given state; ``None`` where none was composed), the
    ``analysis`` of a crippled set, the ``alternatives`` and what it cost."""

    status: ReplanStatus
    reason: str
    plan: PhysicalPlan | None
    analysis: CrippledAnalysis | None
    alternatives: tuple[Alternative, ...]
    timings_s: dict[str, float]


def recovery_maneuver(
    plant: Plant, start: MovingStart, target: TrimSolution, control_margin: float,
    intervals_per_s: float = RECOVERY_INTERVALS_PER_S,
) -> Maneuver:  # fmt: skip
    """The OCP maneuver from the moving ``start`` (solved at the origin, heading 0, and
    placed at the start) onto ``target``'s trim, ending where the vehicle flown onto the
    trim by an LQR on its roll, pitch and velocity settles, warm-started from that flight
    (:mod:`planning.replan.recovery`)."""
    return solve_recovery(plant, start.local_state(), target, control_margin, intervals_per_s)


def _heading_candidates(relative: PlanarPose) -> list[float]:
    """A free heading's candidates (rad, relative to the start's): the bearing to the
    goal and :data:`HEADING_CANDIDATES` - 1 more, equally spaced."""
    bearing = math.atan2(relative.east_m, relative.north_m)
    step = 2.0 * math.pi / HEADING_CANDIDATES
    return [wrap_angle(bearing + k * step) for k in range(HEADING_CANDIDATES)]


def _with_recovery(recovery: Maneuver, trim: TrimSolution, words: list[Word]) -> list[Word]:
    head = Piece("recovery", trim, 0.0, recovery)
    return [Word(f"recovery {w.label}", (head, *w.pieces)) for w in words]


def _plan_working(
    plant: Plant, library: ManeuverLibrary, start: MovingStart, goal: Array,
    heading_free: bool, options: PhysicalPlanOptions, timings: dict[str, float],
) -> PhysicalPlan:  # fmt: skip
    """Every actuator working: the recovery onto the straight run (from a moving start),
    then the fastest words (:mod:`planning.maneuvers.words`)."""
    at = planar(start.pose)
    straight = library.trims["straight"]
    recovery = None
    if start.velocity is not None:
        t0 = time.perf_counter()
        recovery = recovery_maneuver(plant, start, straight, library.options.control_margin)
        timings["recovery"] = time.perf_counter() - t0
        if not recovery.solved:
            return unreachable_plan(library, at, planar(goal), (
                f"no recovery from the given state onto the straight run at "
                f"{library.options.cruise_rpm:g} rpm in {recovery.duration_s:.3g} s: the OCP ended "
                f"{recovery.status}"), timings)  # fmt: skip
    after = at if recovery is None else at.compose(recovery.displacement)
    target = planar(goal)
    relative = after.inverse().compose(target)
    t1 = time.perf_counter()
    words: list[tuple[Word, PlanarPose]] = []
    if heading_free:  # turn, then straight to the point (:mod:`.heading_free`)
        words = [(w, after.compose(compose_all(w.pieces))) for w in point_words(library, relative)]
    # and the pose words, at the goal's heading or, free, at eight where no point word was
    # found or the goal lies behind (there a two-turn pose word beat the point's turn and
    # run: 110 s against 129 s; ahead and aside it never did, tests/planning/test_replan.py,
    # and the eight searches took 1.6 to 2 s of a 2.8 s warm re-plan)
    behind = relative.north_m < 0.0
    headings = (
        [relative.heading_rad] if not heading_free
        else _heading_candidates(relative) if behind or not words else []
    )  # fmt: skip
    why = ""
    for heading in headings:
        rel = dataclasses.replace(relative, heading_rad=heading)
        found, why = solve_words(library, rel)
        words += [(w, after.compose(rel)) for w in found[:1]]
    timings["search"] = time.perf_counter() - t1
    if not words:
        return unreachable_plan(library, at, target, why, timings)
    word, reached = min(words, key=lambda pair: pair[0].duration_s)
    chosen = [word] if recovery is None else _with_recovery(recovery, straight, [word])
    return fly_words(plant, library, at, reached, chosen, options, timings)


def failures_of(actuators: PhysicalActuatorSet) -> tuple[str, ...]:
    """What the set lacks against the working REMUS 100 (propeller, rudder, stern
    planes): ``"rudder jammed at +5 deg"``, ``"rudder lost"``, ``"propeller lost"``."""
    out = [
        f"{'rudder' if a.plane == 'rudder' else 'stern planes'} jammed at {a.jammed_deg:+g} deg"
        for a in actuators.jammed
    ]
    planes = {a.plane for a in actuators.parts if isinstance(a, FinPair)}
    out += [f"{name} lost" for plane, name in (("rudder", "rudder"), ("stern", "stern planes"))
            if plane not in planes]  # fmt: skip
    if not any(isinstance(a, Propeller) for a in actuators.parts):
        out.append("propeller lost")
    return tuple(out)


def surface_rise(plant: Plant, x0: Array, stern_rad: float = 0.0) -> tuple[float, Array]:
    """The propeller stopped (and any commanded stern planes at ``stern_rad``, other
    commands at zero) from ``x0``: the depth rate (m/s, NED down: negative rising) over
    the last 20 s of :data:`SURFACE_SIMULATION_S` on the full model (DOP853), and the
    state where it ends."""
    actuators = plant.actuators
    assert isinstance(actuators, PhysicalActuatorSet)
    sigma = np.zeros(actuators.size)
    for i, a in enumerate(actuators.commanded):
        if isinstance(a, FinPair) and a.plane == "stern":
            sigma[i] = stern_rad
    evaluate = plant.dynamics.evaluator()
    current = np.zeros(3)
    flight = solve_ivp(lambda t, x: evaluate(x, sigma, current), (0.0, SURFACE_SIMULATION_S),
                       x0, method="DOP853", rtol=1e-8, atol=1e-8, dense_output=True)  # fmt: skip
    late = np.asarray(flight.sol(np.array([SURFACE_SIMULATION_S - 20.0, SURFACE_SIMULATION_S])))
    rate = float((late[2, 1] - late[2, 0]) / 20.0)
    return rate, np.asarray(late[:, 1], dtype=float)


def _surface_alternative(plant: Plant, start: MovingStart, x0: Array) -> Alternative:
    rate, _ = surface_rise(plant, x0)
    depth = float(np.asarray(start.pose)[2, 3])
    if rate >= 0.0:
        return Alternative("surface", f"with the propeller stopped the vehicle does not rise "
                           f"(depth rate {rate:+.3g} m/s): it is not positively buoyant",
                           depth_rate_mps=rate)  # fmt: skip
    seconds = depth / -rate if depth > 0 else 0.0
    actuators = plant.actuators
    assert isinstance(actuators, PhysicalActuatorSet)
    lost = not any(isinstance(a, Propeller) for a in actuators.parts)
    stopped = "with the propeller lost" if lost else "stop the propeller"
    return Alternative(
        "surface",
        f"{stopped}: the vehicle (positively buoyant) rises at {-rate:.3g} m/s and "
        f"reaches the surface from {depth:.3g} m in about {seconds:.0f} s",
        depth_rate_mps=rate, duration_s=seconds,
    )  # fmt: skip


def crippled_analysis(
    plant: Plant, rpm: float, control_margin: float, failures: tuple[str, ...] | None = None
) -> CrippledAnalysis:
    """The remaining trims of a set whose rudder is jammed or lost: the level turn at
    ``rpm`` (the loiter) and at :data:`RPM_SCAN`, the straight dive and climb at the jam
    (helices), each kept where it trims within ``control_margin``."""
    actuators = plant.actuators
    assert isinstance(actuators, PhysicalActuatorSet)
    model = plant.dynamics
    failures = failures_of(actuators) if failures is None else failures
    trims: dict[str, TrimSolution] = {}
    radii: dict[float, float] = {}
    first = solve_trim(model, rpm)
    for value in sorted({*RPM_SCAN, rpm}):
        # from the trim at the asked rpm: the same (outermost) turn, continued
        trim = first if value == rpm else solve_trim(model, value, near=first)
        if trim.status == "trimmed" and trim.least_margin_fraction >= control_margin - 1e-9:
            radii[value] = trim.radius_m
            if value == rpm:
                trims["loiter"] = trim
    has_stern = any(isinstance(a, FinPair) and a.plane == "stern" for a in actuators.commanded)
    for name, depth_rate in (("dive helix", 0.1), ("climb helix", -0.15)):
        if has_stern and "loiter" in trims:
            helix = solve_trim(model, rpm, depth_rate_mps=depth_rate, near=trims["loiter"])
            if helix.status == "trimmed" and helix.least_margin_fraction >= control_margin - 1e-9:
                trims[name] = helix
    loiter = trims.get("loiter")
    if loiter is None:
        return CrippledAnalysis(failures, ("every trim at this rpm within the margin",), (),
                                trims, radii, "no goal: no trim remains")  # fmt: skip
    side = "starboard" if loiter.turn_rate_rad_s > 0 else "port"
    other = "port" if side == "starboard" else "starboard"
    spread = [t.radius_m for t in trims.values()] + list(radii.values())
    lost = ("straight runs", f"turns to {other}", f"turns of a radius other than "
            f"{min(spread):.3g} to {max(spread):.3g} m")  # fmt: skip
    remaining = tuple(
        f"{name}: turning to {side} at {abs(t.turn_rate_rad_s) * DEG_PER_RAD:.3g} deg/s, "
        f"radius {t.radius_m:.3g} m, depth rate {round(t.depth_rate_mps, 6) + 0.0:+.3g} m/s"
        for name, t in trims.items()
    )
    reach = (f"points on the loiter circle (radius {loiter.radius_m:.3g} m about its centre) "
             f"at its depth; the helices change the depth on circles of other radii, and a run "
             f"out of the circle needs a trim of another radius: those remaining differ by "
             f"{max(spread) - min(spread):.2g} m")  # fmt: skip
    return CrippledAnalysis(failures, lost, remaining, trims, radii, reach)


def _circle_centre(at: PlanarPose, trim: TrimSolution) -> Array:
    """The horizontal centre (m, NED) of ``trim``'s circle placed at ``at``."""
    v = trim.velocity_ned_mps
    rate = trim.turn_rate_rad_s
    local = np.array([-v[1] / rate, v[0] / rate])
    c, s = math.cos(at.heading_rad), math.sin(at.heading_rad)
    return np.array([at.north_m + c * local[0] - s * local[1],
                     at.east_m + s * local[0] + c * local[1]])  # fmt: skip


def _loiter_phase(at: PlanarPose, trim: TrimSolution, goal: Array) -> float:
    """The time (s) on ``trim``'s circle from ``at`` to the point nearest ``goal``."""
    centre = _circle_centre(at, trim)
    start = math.atan2(at.east_m - centre[1], at.north_m - centre[0])
    end = math.atan2(goal[1] - centre[1], goal[0] - centre[0])
    rate = trim.turn_rate_rad_s
    return float(((end - start) / rate) % (2.0 * math.pi / abs(rate)))


def _crippled_library(trim: TrimSolution, options: PhysicalPlanOptions) -> ManeuverLibrary:
    """A library of one trim (the loiter, named ``straight`` where the sampling and the
    planner's goal poses look for the trim the plan ends on) and no maneuver: a
    crippled plan builds only the maneuvers it flies (the recovery)."""
    return ManeuverLibrary(options.library, {"straight": trim}, {})


def _plan_crippled(
    plant: Plant, start: MovingStart, goal: Array, options: PhysicalPlanOptions,
    timings: dict[str, float], failures: tuple[str, ...],
) -> Replan:  # fmt: skip
    """A jammed or lost rudder: the recovery onto the loiter turn, the loiter to the goal
    if it lies on the circle; else ``unreachable`` with the analysis and alternatives."""
    margin = options.library.control_margin
    # the flights are judged at the reference's end: the verification's settling goes on
    # along a straight line, and a plan on a jammed rudder ends turning
    verification = dataclasses.replace(options.tracking.verification, settle_s=0.0)
    options = dataclasses.replace(
        options, tracking=dataclasses.replace(options.tracking, verification=verification)
    )
    t0 = time.perf_counter()
    analysis = crippled_analysis(plant, options.library.cruise_rpm, margin, failures)
    timings["trims"] = time.perf_counter() - t0
    x0 = _placed_state(start)
    loiter = analysis.trims.get("loiter")
    surface = _surface_alternative(plant, start, x0)
    if loiter is None:
        return Replan("unreachable", f"{', '.join(analysis.failures)}: no trim remains at "
                      f"{options.library.cruise_rpm:g} rpm within the margin", None, analysis,
                      (surface,), timings)  # fmt: skip
    library = _crippled_library(loiter, options)
    at = planar(start.pose)
    pieces: list[Piece] = []
    if start.velocity is not None:
        t1 = time.perf_counter()
        recovery = recovery_maneuver(
            plant, start, loiter, margin, intervals_per_s=CRIPPLED_INTERVALS_PER_S
        )
        timings["recovery"] = time.perf_counter() - t1
        if recovery.solved:
            pieces.append(Piece("recovery", loiter, 0.0, recovery))
            at = at.compose(recovery.displacement)
    centre = _circle_centre(at, loiter)
    goal_position = np.asarray(goal, dtype=float)[:3, 3]
    off_circle = abs(float(np.hypot(*(goal_position[:2] - centre))) - loiter.radius_m)
    depth_miss = abs(goal_position[2] - at.down_m)
    tau = _loiter_phase(at, loiter, goal_position)
    word = Word("recovery loiter" if pieces else "loiter",
                (*pieces, Piece("loiter", loiter, tau)))  # fmt: skip
    reached = at.compose(trim_displacement(loiter, tau))
    plan = fly_words(plant, library, planar(start.pose), reached, [word], options, timings)
    if off_circle <= ON_CIRCLE_TOLERANCE_M and depth_miss <= ON_CIRCLE_TOLERANCE_M:
        return Replan(plan.status, f"{', '.join(analysis.failures)}: the goal lies on the "
                      f"loiter circle; {plan.reason}", plan, analysis, (), timings)  # fmt: skip
    lap = 2.0 * math.pi / abs(loiter.turn_rate_rad_s)
    loiter_alt = Alternative(
        "loiter", f"hold the {loiter.radius_m:.3g} m circle about ({centre[0]:.1f}, "
        f"{centre[1]:.1f}) m at {at.down_m:.3g} m depth, {lap:.0f} s a lap"
        + ("" if plan.tracking_verification is None else
           f"; flown in closed loop to its nearest point: {plan.tracking_verification.reason}"),
        position_m=np.r_[centre, at.down_m], radius_m=loiter.radius_m,
        turn_rate_rad_s=loiter.turn_rate_rad_s, depth_rate_mps=0.0, duration_s=lap,
        flown=plan.planned,
    )  # fmt: skip
    nearest = Alternative(
        "nearest", f"the reachable point nearest the goal: ({reached.north_m:.1f}, "
        f"{reached.east_m:.1f}, {reached.down_m:.1f}) m, {math.hypot(off_circle, depth_miss):.1f}"
        f" m from it, after {plan.total_duration_s:.0f} s", position_m=reached.position,
        duration_s=plan.total_duration_s, flown=plan.planned,
    )  # fmt: skip
    reason = (f"{', '.join(analysis.failures)}: lost {', '.join(analysis.lost)}; the goal is "
              f"{off_circle:.1f} m off the loiter circle and {depth_miss:.1f} m off its depth. "
              f"Reachable: {analysis.reachable}")  # fmt: skip
    return Replan("unreachable", reason, plan, analysis, (loiter_alt, nearest, surface), timings)


def _placed_state(start: MovingStart) -> Array:
    """The start's full state (13) in NED: its pose and its body velocity (zero where
    none is given)."""
    g = np.asarray(start.pose, dtype=float)
    x = np.zeros(13)
    x[0:3] = g[:3, 3]
    x[3:7] = rotation_to_quaternion(g[:3, :3])
    if start.velocity is not None:
        x[7:13] = start.velocity
    return x


LEVEL_TOLERANCE_MPS = 1e-3  # a straight run climbing or diving slower than this is level


def _depth_lost(
    plant: Plant, start: MovingStart, options: PhysicalPlanOptions, failures: tuple[str, ...]
) -> Replan | None:
    """Stern planes jammed or lost: the straight run at the cruise rpm climbs or dives at
    the rate its trim has (no command holds the depth).  ``unreachable`` with that rate
    and the surface where it is not level; ``None`` where it is (the library then
    plans).  No maneuver library is built for a set that cannot hold a depth."""
    rpm = options.library.cruise_rpm
    straight = solve_trim(plant.dynamics, rpm)
    surface = _surface_alternative(plant, start, _placed_state(start))
    if straight.status == "trimmed" and abs(straight.depth_rate_mps) <= LEVEL_TOLERANCE_MPS:
        return None
    if straight.status == "trimmed":
        way = "dives" if straight.depth_rate_mps > 0 else "climbs"
        what = (f"the straight run at {rpm:g} rpm {way} at {abs(straight.depth_rate_mps):.3g} "
                f"m/s (pitch {straight.pitch_rad * DEG_PER_RAD:+.3g} deg)")  # fmt: skip
        remaining: tuple[str, ...] = (what,)
    else:
        what, remaining = f"no straight run at {rpm:g} rpm: {straight.reason}", ()
    analysis = CrippledAnalysis(
        failures, ("level runs: no command holds the depth",), remaining,
        {"straight": straight} if straight.status == "trimmed" else {},
        reachable="no goal at a held depth; the surface",
    )  # fmt: skip
    return Replan("unreachable", f"{', '.join(failures)}: {what}", None, analysis, (surface,), {})


def _with_idle_rudder(plant: Plant) -> Plant:
    """The plant of a set without a rudder, with one jammed at 0 deg added: the same forces
    (a fin at zero deflection has no lift in the model), so the same dynamics, but its
    trims are then solved as a jam's (:func:`models.trims.solve_trim`: the outermost
    turn, the one the vehicle settles into; the turn-rate-free solve of the set without
    one lands on the inner, unstable branch: 66 m at 1250 rpm against 11.8 m).  The
    schema's fin pairs carry the REMUS 100's coefficients: so does this one."""
    actuators = plant.actuators
    assert isinstance(actuators, PhysicalActuatorSet) and actuators.vehicle is not None
    parts = (*actuators.parts, rudder(jammed_deg=0.0))
    with_rudder = physical_actuator_set(
        actuators.vehicle, parts, reference_speed_mps=actuators.reference_speed_mps
    )
    return dataclasses.replace(plant, actuators=with_rudder)


def replan_physical(
    plant: Plant, start: MovingStart, goal_pose: ArrayLike, heading_free: bool = False,
    options: PhysicalPlanOptions | None = None,
) -> Replan:  # fmt: skip
    """Re-plan on the physical vehicle (:mod:`planning.replan`) from the moving ``start``
    to ``goal_pose`` (4x4, NED; its heading ignored where ``heading_free``).

    ``planned``/``unflyable`` as :func:`~planning.maneuvers.planner.plan_physical`;
    ``unreachable`` always with a reason and, for a crippled set, its analysis and the
    alternatives.  Never raises for a set the actuator schema can state."""
    options = options or PhysicalPlanOptions()
    actuators = plant.actuators
    assert isinstance(actuators, PhysicalActuatorSet)
    timings: dict[str, float] = {}
    goal = np.asarray(goal_pose, dtype=float)
    failures = failures_of(actuators)
    if "propeller lost" in failures:
        analysis = CrippledAnalysis(
            failures, ("all thrust: no trim, no forward motion",), (),
            reachable="no goal under way: the vehicle only drifts",
        )  # fmt: skip
        surface = _surface_alternative(plant, start, _placed_state(start))
        return Replan("unreachable", "propeller lost: no trim exists without thrust", None,
                      analysis, (surface,), timings)  # fmt: skip
    rudder_ok = any(isinstance(a, FinPair) and a.plane == "rudder" for a in actuators.commanded)
    if "rudder lost" in failures:
        return _plan_crippled(_with_idle_rudder(plant), start, goal, options, timings, failures)
    if not rudder_ok:
        return _plan_crippled(plant, start, goal, options, timings, failures)
    if any("stern planes" in f for f in failures):
        depth_lost = _depth_lost(plant, start, options, failures)
        if depth_lost is not None:
            return depth_lost
    try:
        t0 = time.perf_counter()
        library = maneuver_library(plant, options.library)
        timings["library"] = time.perf_counter() - t0
    except LibraryError as error:
        analysis = CrippledAnalysis(failures, (error.reason,), ())
        surface = _surface_alternative(plant, start, _placed_state(start))
        return Replan("unreachable", f"{', '.join(failures) or 'the set'}: {error.reason}",
                      None, analysis, (surface,), timings)  # fmt: skip
    plan = _plan_working(plant, library, start, goal, heading_free, options, timings)
    working = CrippledAnalysis(failures, (), ()) if failures else None
    return Replan(plan.status, plan.reason, plan, working, (), timings)


__all__ = [
    "Alternative",
    "CrippledAnalysis",
    "MovingStart",
    "Replan",
    "crippled_analysis",
    "failures_of",
    "recovery_maneuver",
    "replan_physical",
    "surface_rise",
]
