"""The entry points of a refinement: :func:`refine` (one solve, with IPOPT's fallback
scaling) and :func:`refine_from_both` (from the kinematic plan and the straight line,
the better kept).  Picklable in, picklable out, so either can run in a worker process."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from models.dynamics import state_pose
from models.trajectory import Trajectory, Verification
from ocp.cache import cached_nlp
from ocp.fatrop_guard import fatrop_guard
from ocp.guess import InitialGuess, initial_guess
from ocp.nlp import GOAL_ROW_NAMES, CollocationNLP, RawSolution
from ocp.options import RefineOptions
from ocp.problem import RefinementProblem
from ocp.sampling import dense_trajectory, grid_trajectory
from ocp.solution import RefinementResult, RefinementStatus, classify_status
from ocp.verification import (
    CollocationError,
    collocation_error,
    quaternion_norm_error,
    resimulate,
)
from tracking import (
    TrackingController,
    TrackingDesignError,
    TrackingVerification,
    design_tracking,
    verify_tracking,
)

RESIMULATION_NOTE_M = 0.1  # above this final miss, the result says why it may happen
# a closed loop that misses is explained by the collocation's own error over one
# interval when that is above this share of the goal tolerance: the feedback holds the
# collocation polynomials, and has to absorb what they are off the dynamics (the
# schema's refinement at 8 intervals is 1.5 cm off over one and still arrives within
# 1.8 mm; the fuzzed roll swings at 0.45 m did not)
COLLOCATION_NOTE_SHARE = 0.1
# a closed loop that misses while saturated for more than this share of the time is
# pointed to the control margin (the REMUS lane change at 1500 rpm: 61 %)
SATURATION_NOTE_SHARE = 0.1


def refine(
    problem: RefinementProblem,
    options: RefineOptions | None = None,
    warm_start: Trajectory | None = None,
) -> RefinementResult:
    """Solve the refinement OCP; picklable in, picklable out, never raises on an
    infeasible or failed solve (the status says what happened).

    The built NLP is taken from the per-process cache when its structure was seen
    before (``cache_hit``; ``build_time_s`` is then 0).  An IPOPT solve that ends at
    its iteration limit or fails is repeated from the same guess with the other
    barrier update (:attr:`RefineOptions.ipopt_fallback_mu_strategy`) and, if that
    does not solve either, with the other MUMPS scaling
    (:attr:`RefineOptions.ipopt_fallback_scaling`); the best result is kept, with a
    note for each.

    The steps: the solve and its fallbacks (:func:`_solve_with_fallbacks`), the notes
    on the solver and the control margin, then the checks of the point found
    (:func:`_check_point`: open-loop re-simulation, the collocation's own error, the
    tracking feedback and its closed-loop flights)."""
    options = options or RefineOptions()
    nlp, hit = cached_nlp(problem, options)
    guess = initial_guess(problem, options, warm_start)
    solved = _solve_with_fallbacks(nlp, problem, guess, options)
    raw, status, options = solved.raw, solved.status, solved.options
    notes = [*solved.notes, *_solver_notes(options, raw), *_margin_notes(problem, status)]
    solver_hit = solved.construction_s == 0.0
    build_time_s = (0.0 if hit else nlp.transcription_time_s) + solved.construction_s
    point = raw.guess
    dense = dense_trajectory(point, nlp.collocation, options.sample_dt_s)
    checks = _check_point(problem, point, dense, status, options)
    notes += checks.notes
    finite = _finite(point)
    return RefinementResult(
        status=status,
        solver_status=raw.solver_status,
        solver=options.solver,
        solver_options=options.solver_settings(),
        objective=raw.objective,
        iterations=raw.iterations,
        build_time_s=build_time_s,
        solve_time_s=solved.solve_time_s,
        cache_hit=hit and solver_hit,
        max_violation=raw.max_violation,
        horizon_s=point.horizon_s,
        grid=grid_trajectory(point),
        dense=dense,
        verification=checks.verification,
        max_quaternion_norm_error=quaternion_norm_error(point) if finite else float("nan"),
        collocation_error=checks.collocation_error,
        warm_started=warm_start is not None,
        intervals=options.intervals,
        degree=options.degree,
        scheme=options.scheme,
        notes=tuple(notes),
        tracking=checks.controller,
        tracking_verification=checks.tracked,
    )


@dataclass(frozen=True)
class _Solved:
    """The kept solve of :func:`_solve_with_fallbacks`: the raw solution, its status,
    the options it was solved with, the construction and solve times of every solve
    (s), and a note per fallback tried."""

    raw: RawSolution
    status: RefinementStatus
    options: RefineOptions
    construction_s: float
    solve_time_s: float
    notes: tuple[str, ...]


def _solve_once(
    nlp: CollocationNLP, problem: RefinementProblem, guess: InitialGuess, opts: RefineOptions
) -> tuple[RawSolution, RefinementStatus]:
    with nlp.lock:
        raw = nlp.solve(problem, guess, opts)
    status = classify_status(
        opts.solver,
        raw.solver_status,
        raw.max_violation,
        opts.violation_tolerance,
        iterations=raw.iterations,
        max_iterations=opts.max_iterations,
        elapsed_s=raw.solve_time_s,
        max_cpu_s=opts.max_cpu_s,
    )
    return raw, status


def _fallbacks(base: RefineOptions) -> list[tuple[RefineOptions, str, str]]:
    """IPOPT's fallbacks, in order, each one change from the options asked for, with
    what it changes from and to (in words).  The other barrier update first: on the
    GeoJSON survey's turn-around the adaptive one ran out its 500 iterations with
    either scaling and the monotone one solved in 128; scaling 77 can crawl
    (docs/ocp.md).  None for FATROP."""
    if base.solver != "ipopt":
        return []
    fallbacks: list[tuple[RefineOptions, str, str]] = []
    barrier = base.ipopt_fallback_mu_strategy
    if barrier is not None and barrier != base.ipopt_mu_strategy:
        fallbacks.append(
            (
                replace(base, ipopt_mu_strategy=barrier),
                f"the {base.ipopt_mu_strategy} barrier update",
                f"the {barrier} one",
            )
        )
    scaling = base.ipopt_fallback_scaling
    if scaling is not None and scaling != base.ipopt_mumps_scaling:
        fallbacks.append(
            (
                replace(base, ipopt_mumps_scaling=scaling),
                f"MUMPS scaling {base.ipopt_mumps_scaling}",
                f"scaling {scaling}",
            )
        )
    return fallbacks


def _solve_with_fallbacks(
    nlp: CollocationNLP, problem: RefinementProblem, guess: InitialGuess, options: RefineOptions
) -> _Solved:
    """Solve, then (IPOPT) the fallbacks in order until one solves; the better of each
    pair is kept (:func:`_rank`), and the times count every solve."""
    raw, status = _solve_once(nlp, problem, guess, options)
    construction_s, solve_time_s = raw.construction_s, raw.solve_time_s
    notes: list[str] = []
    for alternative, what, instead in _fallbacks(options):
        if status not in ("iteration_limit", "failed"):
            break
        again, again_status = _solve_once(nlp, problem, guess, alternative)
        construction_s += again.construction_s
        solve_time_s += again.solve_time_s
        first = f"{status} ({raw.solver_status}) after {raw.iterations} iterations"
        if _rank(again_status, again.objective) < _rank(status, raw.objective):
            kept = f"kept the second: {again_status} after {again.iterations} iterations"
            raw, status, options = again, again_status, alternative
        else:
            kept = f"kept the first (the second: {again_status} after {again.iterations})"
        notes.append(
            f"IPOPT with {what} ended {first}; solved again from the same guess with "
            f"{instead} and {kept} (solve_time_s counts every solve)"
        )
    return _Solved(raw, status, options, construction_s, solve_time_s, tuple(notes))


def _solver_notes(options: RefineOptions, raw: RawSolution) -> list[str]:
    """What bounded a FATROP solve's time, and the goal rows it saw unbounded."""
    notes = []
    if options.solver == "fatrop" and fatrop_guard() is None:
        notes.append(
            f"max_cpu_s ({options.max_cpu_s:g} s) does not bound a FATROP solve: FATROP has no "
            f"time limit and casadi's plugin calls no iteration callback; max_iterations "
            f"({options.max_iterations}) does"
        )
    elif options.solver == "fatrop":
        notes.append(
            f"max_cpu_s ({options.max_cpu_s:g} s) bounded this FATROP solve from outside: "
            "FATROP has no time limit of its own, so its process would have been stopped "
            "past that CPU time, with no iterate returned"
        )
    if raw.free_goal_rows:
        names = ", ".join(GOAL_ROW_NAMES[i] for i in raw.free_goal_rows)
        notes.append(
            f"FATROP: the goal conditions on {names} depend linearly on the other equations "
            "at the initial guess (the inputs cannot move them to first order); they were "
            "solved as unbounded rows and are checked in max_violation"
        )
    return notes


def _margin_notes(problem: RefinementProblem, status: RefinementStatus) -> list[str]:
    """The share of each bound kept for the feedback, and what to change when the
    problem is infeasible within it."""
    margin = problem.limits.control_margin
    if not (margin > 0 and _bounded(problem)):
        return []
    notes = [
        f"the controls were planned within {1 - margin:.0%} of each bound "
        f"(control_margin {margin:g}): the rest is kept for the feedback, and the "
        "closed loop may use all of it"
    ]
    if status == "infeasible":
        notes.append(
            f"infeasible within {1 - margin:.0%} of the bounds: a smaller "
            "control_margin gives the plan more of them (0: all), and leaves the "
            "feedback less"
        )
    return notes


def _bounded(problem: RefinementProblem) -> bool:
    return bool(np.any(np.isfinite(problem.actuators.max_controls)))


def _finite(point: InitialGuess) -> bool:
    return all(
        bool(np.all(np.isfinite(a)))
        for a in (point.states, point.collocation_states, point.controls)
    )


@dataclass(frozen=True)
class _Checks:
    """What :func:`_check_point` found: the open-loop re-simulation, the collocation's
    own error, the tracking feedback and its flights (each ``None`` when not run), and
    the notes explaining a miss."""

    verification: Verification | None = None
    collocation_error: CollocationError | None = None
    controller: TrackingController | None = None
    tracked: TrackingVerification | None = None
    notes: tuple[str, ...] = ()


def _check_point(
    problem: RefinementProblem,
    point: InitialGuess,
    dense: Trajectory,
    status: RefinementStatus,
    options: RefineOptions,
) -> _Checks:
    """The checks of a finite, not infeasible point (when ``options.verify``): the
    open-loop re-simulation, the collocation's own error over each interval and (when
    ``options.track``) the tracking feedback's closed-loop flights, with notes on why
    a flight may miss."""
    finite = _finite(point)
    if not finite:
        return _Checks(notes=("the solver returned non-finite values; no re-simulation",))
    if not options.verify or status == "infeasible":
        return _Checks()
    notes: list[str] = []
    verification = resimulate(problem, point)
    miss = verification.final_position_error_m
    if not miss <= RESIMULATION_NOTE_M:
        notes.append(
            f"the open-loop re-simulation ends {miss:.3g} m from the goal: straight runs "
            "of a torpedo are open-loop unstable (Munk moment), so any error of the "
            "open-loop controls, of the collocation or of rounding, grows exponentially "
            "with the distance run; more intervals help on short runs only, long ones "
            "need feedback (docs/ocp.md)"
        )
    local = collocation_error(problem, point)
    if not options.track:
        return _Checks(verification, local, notes=tuple(notes))
    controller, tracked = None, None
    try:
        controller, tracked = track_refinement(problem, dense, options)
    except TrackingDesignError as error:
        notes.append(f"tracking: no feedback could be designed: {error.reason}")
    else:
        notes += _tracking_notes(problem, tracked)
    allowed = COLLOCATION_NOTE_SHARE * options.tracking.verification.tolerance.position_m
    missed = tracked is None or not tracked.flown
    if missed and local.position_m > allowed:  # NaN: not known
        notes.append(
            f"the collocation's own error over one interval reaches "
            f"{local.position_m:.3g} m (interval {local.interval} of "
            f"{len(point.controls)}, from {local.at_s:.3g} s) and "
            f"{np.degrees(local.attitude_rad):.3g} deg (the full dynamics integrated "
            "from each interval's start state with its controls): the grid is too "
            "coarse for this motion (the reference the feedback holds is off the dynamics "
            "by that much); more intervals resolve it"
        )
    return _Checks(verification, local, controller, tracked, tuple(notes))


def _tracking_notes(problem: RefinementProblem, tracked: TrackingVerification) -> list[str]:
    """Why the closed loop missed, and whether saturation points to the control margin."""
    if tracked.flown:
        return []
    notes = [f"tracking: {tracked.reason}"]
    saturated = tracked.cases[0].saturated_fraction
    if _bounded(problem) and saturated > SATURATION_NOTE_SHARE:
        notes.append(
            f"the nominal closed loop is saturated {saturated:.0%} of the time: "
            "a reference at its bounds leaves the feedback nothing on that side; "
            f"a larger control_margin (now {problem.limits.control_margin:g}) keeps a "
            "share of each bound for it"
        )
    return notes


def track_refinement(
    problem: RefinementProblem, dense: Trajectory, options: RefineOptions
) -> tuple[TrackingController, TrackingVerification]:
    """The tracking feedback along the refined trajectory and its closed-loop flights
    (the problem's plant, its current included, is the nominal plant: the OCP planned
    for it)."""
    plant = problem.plant
    t0 = time.perf_counter()
    controller = design_tracking(plant, dense, options.tracking.weights)
    design_s = time.perf_counter() - t0
    tracked = verify_tracking(
        plant,
        controller,
        state_pose(problem.goal),
        options.tracking.verification,
        max_rates=problem.control_rates,
    )
    tracked.timings_s["design"] = design_s
    return controller, tracked


def _rank(status: str, objective: float) -> tuple[int, float]:
    """Order of results: solved first, then the lower objective (NaN last)."""
    return (0 if status == "solved" else 1, objective if np.isfinite(objective) else math.inf)


def refine_from_both(
    problem: RefinementProblem,
    options: RefineOptions | None,
    warm_start: Trajectory,
) -> RefinementResult:
    """Solve from the kinematic plan and from the straight line, and keep the better:
    a solved result over an unsolved one, then the lower objective.

    Why: the OCP is non-convex, and a kinematic plan can sit in the basin of a poor
    local optimum.  The surge-and-rudder turn-around is the case in point: its exact
    kinematic turns run in reverse (the only decoupling turns in the viscous fluid),
    and warm-started from them IPOPT settles on a reversing manoeuvre of energy 3.6,
    where the straight-line start finds a forward one of 1.5.  Both solves share the
    cached NLP and solver; the time is about twice one solve, reported in
    ``solve_time_s``, and ``options.max_cpu_s`` bounds each solve (a limit that
    changed between the two would build a second solver: IPOPT takes its options at
    construction)."""
    from_plan = refine(problem, options, warm_start=warm_start)
    straight = refine(problem, options, warm_start=None)

    plan_first = _rank(from_plan.status, from_plan.objective) <= _rank(
        straight.status, straight.objective
    )
    best, other = (from_plan, straight) if plan_first else (straight, from_plan)
    kept = "the kinematic plan" if best is from_plan else "the straight line"
    note = (
        f"solved from both initial guesses, kept the one from {kept}: objective "
        f"{best.objective:.6g} ({best.status}) against {other.objective:.6g} ({other.status})"
    )
    return replace(
        best,
        solve_time_s=from_plan.solve_time_s + straight.solve_time_s,
        build_time_s=from_plan.build_time_s + straight.build_time_s,
        notes=(*best.notes, note),
    )


__all__ = ["refine", "refine_from_both"]
