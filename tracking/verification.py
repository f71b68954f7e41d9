"""Closed-loop verification of a reference with its feedback, nominally and under
disturbances.

Cases (flown in one call of the compiled integrator,
:func:`tracking.flight_integrator.fly_compiled`, where the plants' right-hand sides are
compiled, else together in one CVODES run of
:func:`tracking.closed_loop.simulate_flights`):

* ``nominal``: the plant the reference was designed on, from the reference's start.
* ``model_error``: drag ``+20 %`` and added mass ``-10 %`` (``VerificationOptions``
  sets both), the same controller.
* ``initial_offset``: the nominal plant from a start displaced sideways by
  ``initial_offset_m`` (body ``y``) and yawed by ``initial_offset_rad`` (directions
  every torpedo actuator set here can correct; depth is not, for a planar set).
* ``current``: the nominal plant in a current the reference did not assume (the
  request's current, for a kinematic plan planned in still water).
* ``box_drag_..._inertia_...``: the corners and the centre of the uncertainty box
  (``VerificationOptions.uncertainty``, :mod:`tracking.uncertainty`: drag x0.75 to
  x1.3, translational inertia with its added mass x0.92 to x1.08 by default), each a
  model of its own flown with the same controller from the reference's start.

Then the margin (:class:`tracking.uncertainty.Margin`): the largest fraction of the box
(shrunk or grown about the nominal model, to twice the box at most) whose every corner
ends within the box tolerance (0.5 m and 5 deg after the settling time), by bisection on
the worst corner, the others flown again where the bisection ends (so that every corner
of the reported margin was flown).  ``robust`` means the requested box holds: its
corners and its centre end within the box tolerance, and the offset and current cases
within :data:`FRAGILE_M`.

Each run goes on for ``settle_s`` (2 s) after the reference ends, at rest at its last
pose with the controls that hold it there (``TrackingController.hold_controls``) and
the last gain, as a client does (the law holds the last gain after the end): a
vehicle arrives when it is at the goal, not at the instant the reference does.
Each case reports the position and attitude error against the goal after the settling
time and, apart, at the end of the reference, the largest deviation from the
reference (at the samples), the peak command as a fraction of its bound and the
fraction of time spent saturated.  Only the nominal case decides whether
a plan is flown (``TrackingTolerance``); the others are information for the user.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.dynamics import state_pose
from models.plant import Plant
from models.se3 import se3_distance
from models.trajectory import Trajectory
from models.vehicle import ModelError, Vehicle
from tracking.closed_loop import ClosedLoopRun, Flight, simulate_flights
from tracking.errors import error_state, state_from_error
from tracking.lqr import TrackingController, continued_state, ends_moving
from tracking.uncertainty import (
    MARGIN_RESOLUTION,
    BoxPoint,
    BoxTolerance,
    Margin,
    UncertaintyBox,
    added_mass_part,
    perturbation,
    point_perturbation,
)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class TrackingTolerance:
    """How far the nominal closed loop may end from the goal: ``position_m`` (m) and
    ``attitude_rad`` (rad).  The defaults are what a vehicle needs to arrive, a
    centimetre and a tenth of a degree."""

    position_m: float = 0.01
    attitude_rad: float = float(np.deg2rad(0.1))

    def __post_init__(self) -> None:
        for name in ("position_m", "attitude_rad"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ModelError(f"tracking.tolerance.{name}", "must be a positive finite number")


@dataclass(frozen=True)
class VerificationOptions:
    """Which disturbance cases to run and how large they are."""

    tolerance: TrackingTolerance = field(default_factory=TrackingTolerance)
    disturbances: bool = True
    drag_factor: float = 1.2
    added_mass_factor: float = 0.9
    initial_offset_m: float = 0.5
    initial_offset_rad: float = float(np.deg2rad(5.0))
    settle_s: float = 2.0
    # CVODES; against rtol 1e-11, the schema's 3-segment plan flown from a 0.5 m offset
    # ends 1e-7 m apart and is at most 3e-6 m apart on the way.  rtol 1e-7 took half
    # the steps, but a fully actuated plan in the ideal fluid (no drag to damp the
    # integration error) then ended 1.8e-4 m from an independent DOP853 flight
    rtol: float = 1e-8
    # the compiled integrator (tracking.flight_integrator: Dormand-Prince 5(4) in numba
    # over the compiled C right-hand side), where the plants' library is built; CVODES at
    # ``rtol`` otherwise.  Its own tolerance: against an independent DOP853 flight (rtol
    # 1e-10) the test plans' cases, reduced and physical, end within 1e-6 m
    # (tests/tracking/test_flight_integrator.py)
    compiled: bool = True
    compiled_rtol: float = 1e-9
    # the uncertainty box whose corners and centre are flown (None: not flown, no margin)
    # and where its models must end; ``margin``: search the margin (the flights it takes)
    uncertainty: UncertaintyBox | None = field(default_factory=UncertaintyBox)
    box_tolerance: BoxTolerance = field(default_factory=BoxTolerance)
    margin: bool = True
    # the margin's flights (compiled): the worst corner's end is decided against half a
    # metre; at 1e-6 it moved by 1e-7 m against 1e-9 on a rudder turn, for 0.74 of the time
    margin_rtol: float = 1e-6


@dataclass(frozen=True)
class CaseResult:
    """One closed-loop run against the reference.

    ``final_position_error_m`` / ``final_attitude_error_rad``: the simulated pose against
    the goal after the settling time; ``end_position_error_m``: at the end of the
    reference; ``max_deviation_m``: the largest distance from the reference
    position at the samples; ``peak_control_fraction``: the largest ``|u_a| /
    max_controls_a`` (``nan`` when no input is bounded); ``saturated_fraction``: the
    fraction of the duration in which some command was clipped (by sample intervals);
    ``states``: the simulated states at the samples; ``peak_rate_fraction``: the
    largest ``|u_k+1 - u_k| / (t_k+1 - t_k)`` of the commands at the samples over the
    input's rate limit (``nan`` when no input has one).  The closed loop does not
    enforce a rate limit (it would be a state of the loop, a servo model the data do
    not give): this says how far the law's commands stay within it."""

    name: str
    success: bool
    message: str
    final_position_error_m: float
    final_attitude_error_rad: float
    end_position_error_m: float
    max_deviation_m: float
    peak_control_fraction: float
    saturated_fraction: float
    states: Array
    peak_rate_fraction: float = float("nan")


@dataclass(frozen=True)
class TrackingVerification:
    """All cases (``nominal`` first), whether the nominal one met ``tolerance``, and why
    not; ``timings_s`` has ``design`` (set by the caller) and ``simulation``;
    ``integrator``: which flew them."""

    cases: tuple[CaseResult, ...]
    tolerance: TrackingTolerance
    flown: bool
    reason: str
    timings_s: dict[str, float]
    # which flew the cases: "compiled" (tracking.flight_integrator) or "cvodes"
    integrator: str = "cvodes"
    # the box flown (None: none), where its models had to end, and the margin found
    box: UncertaintyBox | None = None
    box_tolerance: BoxTolerance = field(default_factory=BoxTolerance)
    margin: Margin | None = None

    @property
    def nominal(self) -> CaseResult:
        return self.cases[0]

    def case(self, name: str) -> CaseResult | None:
        return next((c for c in self.cases if c.name == name), None)

    @property
    def robust(self) -> bool | None:
        """Whether the requested box holds: every box case (its corners and centre)
        ended within the box tolerance, and every other disturbed case flew and ended
        within :data:`FRAGILE_M` of the goal; ``None`` when none was flown."""
        disturbed = self.cases[1:]
        if not disturbed:
            return None
        return all(_holds(c, self.box_tolerance) for c in disturbed)

    @property
    def fragility(self) -> str:
        """``"not robust: ..."`` naming the disturbed cases that fail or end off, or
        ``""``."""
        return _fragility(self.cases[1:], self.box_tolerance)


def perturbed_vehicle(vehicle: Vehicle, drag_factor: float, added_mass_factor: float) -> Vehicle:
    """The vehicle with its drag scaled and its added mass scaled (a model error)."""
    added = added_mass_part(vehicle)
    metric = vehicle.metric + (added_mass_factor - 1.0) * added
    return dataclasses.replace(vehicle, metric=metric, drag=np.asarray(vehicle.drag) * drag_factor)


def _case(
    name: str,
    run: ClosedLoopRun,
    controller: TrackingController,
    settled_goal: Array,
    goal_pose: Array,
    end_time_s: float | None = None,
    max_rates: Array | None = None,
) -> CaseResult:
    """``settled_goal``: the goal after the settling time (the goal itself, or where it
    has run on to for a reference ending in motion); ``goal_pose``: at the end."""
    ref = controller.reference
    if not run.success:
        nan = float("nan")
        return CaseResult(name, False, run.message, nan, nan, nan, nan, nan, nan, run.states)
    dp, da = se3_distance(state_pose(run.states[-1]), settled_goal)
    k_end = int(np.searchsorted(ref.t_s, end_time_s)) if end_time_s is not None else -1
    end = float(np.linalg.norm(run.states[k_end, 0:3] - goal_pose[:3, 3]))
    deviation = float(np.max(np.linalg.norm(run.states[:, 0:3] - ref.position, axis=1)))
    e = error_state(run.states, ref.states)
    gains = controller.gains[controller.gain_index(ref.t_s)]
    raw = ref.controls - np.einsum("kmn,kn->km", gains, e)
    bounds = controller.max_controls
    bounded = np.isfinite(bounds)
    if bounded.any():
        u = np.clip(raw, -bounds, bounds)
        peak = float(np.max(np.abs(u[:, bounded]) / bounds[bounded]))
        clipped = np.any(np.abs(raw[:, bounded]) > bounds[bounded], axis=1)
        h = np.diff(ref.t_s)
        total = float(h.sum())
        saturated = float(h[clipped[:-1]].sum() / total) if total > 0 else float(clipped[0])
    else:
        peak, saturated = float("nan"), 0.0
    rate_peak = float("nan")
    if max_rates is not None and len(ref.t_s) > 1:
        rates = np.asarray(max_rates, dtype=float)
        limited = np.isfinite(rates)
        if limited.any():
            u_flown = np.clip(raw, -bounds, bounds)
            h = np.diff(ref.t_s)
            # not the settling's instant at the end (the law's switch from the last
            # sample's feedforward to hold_controls is a step there)
            steps = h > 1e-6 * max(1.0, float(ref.t_s[-1]))
            du = np.abs(np.diff(u_flown, axis=0))[steps] / h[steps, None]
            rate_peak = float(np.max(du[:, limited] / rates[limited]))
    return CaseResult(
        name, True, run.message, dp, da, end, deviation, peak, saturated, run.states, rate_peak
    )


def _with_settling(controller: TrackingController, settle_s: float) -> TrackingController:
    """The controller whose reference goes on for ``settle_s`` after its end as the law
    continues it (at rest at the last pose, or on along the straight run it ends on:
    :func:`tracking.lqr.continued_state`, linear in time, so two samples hold it
    exactly), with the holding controls (a client does the same)."""
    ref = controller.reference
    if settle_s <= 0 or len(ref.t_s) < 2:
        return controller
    hold = controller.hold_controls
    eps = 1e-9 * max(1.0, ref.t_s[-1])
    drift = controller.current_ned
    after = np.array([continued_state(ref, eps, drift), continued_state(ref, settle_s, drift)])
    extended = Trajectory(
        t_s=np.append(ref.t_s, [ref.t_s[-1] + eps, ref.t_s[-1] + settle_s]),
        position=np.vstack([ref.position, after[:, 0:3]]),
        quaternion=np.vstack([ref.quaternion, after[:, 3:7]]),
        velocity=np.vstack([ref.velocity, after[:, 7:13]]),
        controls=np.vstack([ref.controls, hold, hold]),
    )
    return dataclasses.replace(controller, reference=extended)


def _settled_goal(controller: TrackingController, goal: Array, settle_s: float) -> Array:
    """Where the vehicle should be ``settle_s`` after the reference: the goal, or, for a
    reference ending in motion or at rest in the water of a current, where the goal
    has run or drifted to along the straight line."""
    if not (ends_moving(controller.reference) or np.any(controller.current_ned != 0.0)):
        return goal
    run_on = continued_state(controller.reference, settle_s, controller.current_ned)
    settled = goal.copy()
    settled[:3, 3] += run_on[0:3] - controller.reference.position[-1]
    return settled


def _flights(
    plant: Plant,
    ref: Trajectory,
    opts: VerificationOptions,
    unexpected_current_ned: ArrayLike | None,
) -> list[tuple[str, Flight]]:
    """The named cases to fly (nominal first)."""
    x0 = ref.states[0].copy()
    nominal_model = plant.dynamics
    current = np.asarray(plant.current_ned, dtype=float)
    flights = [("nominal", Flight(nominal_model, x0, current))]
    if not (opts.disturbances and len(ref.t_s) > 1):
        return flights
    vehicle = plant.model_vehicle
    wrong = perturbed_vehicle(vehicle, opts.drag_factor, opts.added_mass_factor)
    # through the perturbed right-hand side, as the box's models: one compiled library
    # flies every model error of a plant
    error = perturbation(vehicle, wrong.metric, wrong.drag, wrong.drag_coupling)
    flights.append(("model_error", Flight(nominal_model, x0, current, error)))
    offset = np.zeros(12)
    offset[1] = opts.initial_offset_m
    offset[5] = opts.initial_offset_rad
    flights.append(("initial_offset", Flight(nominal_model, state_from_error(x0, offset), current)))
    if unexpected_current_ned is not None and np.any(np.asarray(unexpected_current_ned)):
        c = current + np.asarray(unexpected_current_ned, dtype=float)
        flights.append(("current", Flight(nominal_model, x0, c)))
    if opts.uncertainty is not None:
        for point in (*opts.uncertainty.corners(), opts.uncertainty.centre()):
            model_error = point_perturbation(vehicle, point)
            flights.append((point.name, Flight(nominal_model, x0, current, model_error)))
    return flights


def _fly(
    controller: TrackingController, flights: Sequence[Flight], opts: VerificationOptions
) -> tuple[list[ClosedLoopRun], str]:
    """The runs of ``flights`` and which integrator flew them: the compiled one where
    the plants' libraries are built, CVODES otherwise."""
    if opts.compiled:
        # imported here: numba's load is paid by processes that fly, not by importers
        from tracking.flight_integrator import fly_compiled

        results = fly_compiled(controller, flights, rtol=opts.compiled_rtol)
        if results is not None:
            return results, "compiled"
    return simulate_flights(controller, flights, rtol=opts.rtol, atol=opts.rtol), "cvodes"


def _verdict(
    nominal: CaseResult, cases: Sequence[CaseResult], opts: VerificationOptions
) -> tuple[bool, str]:
    """Whether the nominal case met the tolerance, and the reason."""
    tol = opts.tolerance
    if not nominal.success:
        return False, f"the closed-loop simulation failed: {nominal.message}"
    if (
        nominal.final_position_error_m > tol.position_m
        or nominal.final_attitude_error_rad > tol.attitude_rad
    ):
        saturation = (
            f", saturated {100 * nominal.saturated_fraction:.0f} % of the time"
            if nominal.saturated_fraction > 0
            else ""
        )
        return False, (
            f"the nominal closed loop ends {nominal.final_position_error_m:.3g} m and "
            f"{np.rad2deg(nominal.final_attitude_error_rad):.3g} deg from the goal "
            f"{opts.settle_s:g} s after the reference (allowed "
            f"{tol.position_m:.3g} m, {np.rad2deg(tol.attitude_rad):.3g} deg){saturation}"
        )
    reason = (
        f"the nominal closed loop ends {nominal.final_position_error_m:.2g} m and "
        f"{np.rad2deg(nominal.final_attitude_error_rad):.2g} deg from the goal "
        f"{opts.settle_s:g} s after the reference "
        f"({nominal.end_position_error_m:.2g} m at its end)"
    )
    fragility = _fragility(cases[1:], opts.box_tolerance)
    return True, reason + (f"; {fragility}" if fragility else "")


def verify_tracking(
    plant: Plant,
    controller: TrackingController,
    goal_pose: ArrayLike,
    options: VerificationOptions | None = None,
    *,
    unexpected_current_ned: ArrayLike | None = None,
    max_rates: ArrayLike | None = None,
) -> TrackingVerification:
    """Simulate ``controller`` on ``plant`` (the nominal model, its current included) and
    on the disturbed cases and the uncertainty box's corners and centre; then search
    the margin (:func:`box_margin`).  ``unexpected_current_ned`` adds the ``current``
    case; ``max_rates`` (the inputs' rate limits, ``inf``: none) adds each case's
    ``peak_rate_fraction``."""
    opts = options or VerificationOptions()
    goal = np.asarray(goal_pose, dtype=float)
    t_end = float(controller.reference.t_s[-1])
    settled_goal = _settled_goal(controller, goal, opts.settle_s)
    controller = _with_settling(controller, opts.settle_s)
    t0 = time.perf_counter()
    flights = _flights(plant, controller.reference, opts, unexpected_current_ned)
    results, integrator = _fly(controller, [flight for _, flight in flights], opts)
    rates = None if max_rates is None else np.asarray(max_rates, dtype=float)
    cases = tuple(
        _case(name, run, controller, settled_goal, goal, t_end, rates)
        for (name, _), run in zip(flights, results, strict=True)
    )
    elapsed = time.perf_counter() - t0
    flown, reason = _verdict(cases[0], cases, opts)
    margin = None
    box = opts.uncertainty if len(cases) > 1 else None
    t1 = time.perf_counter()
    if box is not None and opts.margin and flown:
        tol = opts.box_tolerance
        score = [
            _score(c.final_position_error_m, c.final_attitude_error_rad, c.success, tol)
            for c in cases
        ]
        boxed = [k for k, c in enumerate(cases) if c.name.startswith(BOX_PREFIX)]
        corners = [score[k] for k in boxed[: len(box.corners())]]
        margin = box_margin(plant, controller, settled_goal, box, (score[0], corners), opts)
    timings = {"simulation": elapsed, "margin": time.perf_counter() - t1}
    return TrackingVerification(
        cases, opts.tolerance, flown, reason, timings, integrator, box, opts.box_tolerance, margin
    )


# the box's cases are named so (tracking.uncertainty.BoxPoint.name)
BOX_PREFIX = "box_"


def _score(dp: float, da: float, success: bool, tol: BoxTolerance) -> float:
    """How far a model of the box ends over its tolerance (at most 1: it holds; ``inf``:
    the flight failed or is not finite)."""
    if not success or not (np.isfinite(dp) and np.isfinite(da)):
        return float("inf")
    return max(dp / tol.position_m, da / tol.attitude_rad)


def _scores(
    plant: Plant,
    controller: TrackingController,
    settled_goal: Array,
    points: Sequence[BoxPoint],
    opts: VerificationOptions,
) -> list[float]:
    """Fly the models ``points`` of the box (one call) and score their ends."""
    ref = controller.reference
    x0 = ref.states[0].copy()
    current = np.asarray(plant.current_ned, dtype=float)
    vehicle, model = plant.model_vehicle, plant.dynamics
    flights = [Flight(model, x0, current, point_perturbation(vehicle, p)) for p in points]
    runs, _ = _fly(controller, flights, opts)
    out = []
    for run in runs:
        if not run.success:
            out.append(float("inf"))
            continue
        dp, da = se3_distance(state_pose(run.states[-1]), settled_goal)
        out.append(_score(dp, da, True, opts.box_tolerance))
    return out


def box_margin(
    plant: Plant,
    controller: TrackingController,
    settled_goal: Array,
    box: UncertaintyBox,
    scores: tuple[float, Sequence[float]],
    opts: VerificationOptions,
) -> Margin:
    """The margin of ``controller`` (already continued by the settling time) over
    ``box``, from the nominal case's score and those of the box's corners
    (:func:`_score`, in the order of :meth:`UncertaintyBox.corners`).

    Where the box holds, every corner is flown at the largest box first; then a
    bracket ``[good, bad]`` of the fraction (``good``: every corner flown and held) is
    narrowed to :data:`MARGIN_RESOLUTION` by bisection with the worst corner alone, and
    the other corners are flown at its lower end; one that fails there takes over the bracket.
    Every corner of the margin reported was flown and held.  The flights are at
    ``opts.margin_rtol`` (the tolerance decided is half a metre)."""
    _, corner_scores = scores
    n = len(corner_scores)
    fast = dataclasses.replace(opts, compiled_rtol=opts.margin_rtol)
    flights = 0

    def fly(fraction: float, which: Sequence[int]) -> list[float]:
        nonlocal flights
        flights += len(which)
        corners = box.scaled(fraction).corners()
        return _scores(plant, controller, settled_goal, [corners[i] for i in which], fast)

    top = box.largest_fraction()
    if max(corner_scores) <= 1.0:
        at_top = fly(top, range(n))
        if max(at_top) <= 1.0:
            return Margin(top, box.scaled(top), True, flights)
        good, bad, worst = 1.0, top, int(np.argmax(at_top))
    else:
        good, bad, worst = 0.0, 1.0, int(np.argmax(corner_scores))
    while True:
        lo, hi = good, bad
        while hi - lo > MARGIN_RESOLUTION:
            # bisection: the scores jump where the closed loop loses the reference (a
            # rudder turn's worst corner went from 0.9 to 6.5 within 4 % of the box), so
            # a secant's guesses did no better (18 flights against 13)
            trial = 0.5 * (lo + hi)
            if fly(trial, [worst])[0] <= 1.0:
                lo = trial
            else:
                hi = trial
        limiting = box.scaled(hi).corners()[worst]
        if lo == good:
            return Margin(good, box.scaled(good), False, flights, limiting)
        others = [i for i in range(n) if i != worst]
        confirm = fly(lo, others)
        if max(confirm) <= 1.0:
            return Margin(lo, box.scaled(lo), False, flights, limiting)
        bad, worst = lo, others[int(np.argmax(confirm))]


# a disturbed case that ends farther than this from the goal (m), or whose flight fails,
# is named in the reason of a flown plan: the status is the nominal flight's, but a
# user should not have to read the cases to learn that a 20 % drag error sends the
# schema's survey turn-around (in reverse) 20 m off.  The disturbed cases of the plans
# and refinements that hold end millimetres to centimetres off (0.14 m: the physical
# REMUS's refined 30 m turn with its model error); a metre is twice the offset case's
# own start error
FRAGILE_M = 1.0


def _holds(case: CaseResult, box_tolerance: BoxTolerance | None = None) -> bool:
    """A disturbed case holds: it flew and ended within :data:`FRAGILE_M` of the goal,
    or, a model of the uncertainty box, within ``box_tolerance``."""
    if not case.success:
        return False
    if case.name.startswith(BOX_PREFIX):
        tol = box_tolerance or BoxTolerance()
        return (
            case.final_position_error_m <= tol.position_m
            and case.final_attitude_error_rad <= tol.attitude_rad
        )
    return case.final_position_error_m <= FRAGILE_M


def _fragility(disturbed: Sequence[CaseResult], box_tolerance: BoxTolerance | None = None) -> str:
    """``"not robust: ..."`` naming the disturbed cases that fail or end off, or
    ``""``."""
    named = []
    for case in disturbed:
        label = case.name.replace("_", " ")
        if not case.success:
            named.append(f"the {label} flight failed ({case.message})")
        elif not _holds(case, box_tolerance) and case.name.startswith(BOX_PREFIX):
            named.append(
                f"{label} ends {case.final_position_error_m:.3g} m and "
                f"{np.rad2deg(case.final_attitude_error_rad):.3g} deg off"
            )
        elif not _holds(case, box_tolerance):
            named.append(f"{label} ends {case.final_position_error_m:.3g} m off")
    return f"not robust: {', '.join(named)}" if named else ""
