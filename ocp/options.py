"""How a refinement is transcribed and solved: :class:`RefineOptions` and the
settings it hands to casadi's ``nlpsol`` (IPOPT with MUMPS, or FATROP)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

from tracking import TrackingOptions

SolverName = Literal["ipopt", "fatrop"]
Scheme = Literal["radau", "legendre"]
MuStrategy = Literal["adaptive", "monotone"]

MUMPS_SCALINGS = (-2, -1, 0, 1, 3, 4, 7, 8, 77)  # IPOPT's accepted values of ICNTL(8)


@dataclass(frozen=True)
class RefineOptions:
    """How to transcribe and solve.

    Parameters
    ----------
    intervals : int
        N, the number of collocation intervals.
    degree : int
        Collocation polynomial degree d (1..9).
    scheme : {"radau", "legendre"}
    solver : {"ipopt", "fatrop"}
        IPOPT with MUMPS (as casadi ships it), or FATROP (stage-wise structure).
    tolerance : float
        The solver's convergence tolerance; also the bound on the constraint
        violation for our ``solved`` status is ``max(10 * tolerance, 1e-6)``.
    max_iterations : int
    max_cpu_s : float
        CPU-time limit of the solver (IPOPT ``max_cpu_time``).  FATROP has no such
        option: there only ``max_iterations`` bounds the work, unless the process
        bounds FATROP from outside (:func:`ocp.fatrop_guard.set_fatrop_guard`; the
        service's solver processes do).
    sample_dt_s : float
        Spacing of the dense trajectory (s): the reference the tracking feedback holds.
    verify : bool
        Re-simulate the refined controls through the simulator (open loop) and, with
        ``track``, design the tracking feedback along the dense trajectory and fly it in
        closed loop (:mod:`tracking`).
    track : bool
    tracking : TrackingOptions
        The LQR's weights and the closed-loop cases and tolerance.
    expand : bool
        Expand the MX graph to SX before solving (faster evaluations, slower build).
    ipopt_mumps_scaling : int
        IPOPT only: MUMPS's scaling of the KKT matrix (``mumps_scaling``, ICNTL(8)).
        0 (none) by default, not IPOPT's 77 (automatic): on depth-banded problems the
        automatic choice made each iteration cost 0.7 s instead of 30 ms (most of it
        system time) and IPOPT stop at its iteration or time limit; on 36 random
        problems (``bench/bench_ocp_robustness.py``) 0 solved 35, 77 solved 32
        (docs/ocp.md, IPOPT's linear algebra).
    ipopt_fallback_scaling : int or None
        IPOPT only: when a solve ends at the iteration limit or fails (not when it proves
        infeasibility or runs out of ``max_cpu_s``), solve once more from the same guess
        with this MUMPS scaling (77 by default) and keep the better result; ``None``
        for no second solve.  Neither scaling dominates: at N = 50 scaling 0 solved 35
        and 77 solved 32 of 36 random problems, at N = 100 0 solved 35 and 77 all 36,
        and each solved some the other did not.
    ipopt_mu_strategy : {"adaptive", "monotone"}
        IPOPT only: how the barrier parameter is updated (``mu_strategy``); monotone by
        default.  The schema's GeoJSON survey's first turn-around, warm-started from its
        kinematic plan, ran 500 iterations with the adaptive update under either scaling
        (25 s each) and solves in 128 monotone; on the 36 random problems of
        ``bench/bench_ocp_robustness.py`` monotone solved all 36, as the adaptive update
        with the scaling's fallback does, in 2204 iterations against 2395 (73.7 s
        against 86.5 s in the same run), some to other local optima (docs/ocp.md).
    ipopt_fallback_mu_strategy : {"adaptive", "monotone"} or None
        IPOPT only: when a solve ends at the iteration limit or fails, the first
        fallback: the same solve from the same guess with this barrier update
        (``"adaptive"`` by default; ``None``: none), before the other scaling.
    mu_init : float or None
        The barrier parameter either interior-point solver starts from (``mu_init`` of
        IPOPT and of FATROP); ``None`` keeps each solver's default (0.1).  A re-solve
        warm-started from the optimum of a nearby problem (a re-plan) needs less: on the
        benchmark's re-plan 1e-3 saves FATROP one of its 5 iterations and leaves IPOPT's
        4 unchanged (``bench/bench_ocp.py``).  From the straight line or a kinematic plan
        the default is the safer start (an interior point too close to its bounds early
        can cost iterations).
    fatrop_free_dependent_goals : bool
        FATROP only: goal conditions whose linearisation at the initial guess depends
        linearly on the other equations (states the inputs cannot move to first order,
        e.g. the out-of-plane states of a planar manoeuvre) are handed to FATROP as
        unbounded rows and checked on the result instead (see
        :meth:`ocp.nlp.CollocationNLP.dependent_goal_rows`).  With them as equations the
        constraint Jacobian is rank deficient and FATROP stalls.
    """

    intervals: int = 50
    degree: int = 3
    scheme: Scheme = "radau"
    solver: SolverName = "ipopt"
    tolerance: float = 1e-6
    max_iterations: int = 500
    max_cpu_s: float = 30.0
    sample_dt_s: float = 0.5
    verify: bool = True
    track: bool = True
    tracking: TrackingOptions = field(default_factory=TrackingOptions)
    expand: bool = True
    print_level: int = 0
    objective_scale: float = 1.0
    ipopt_mumps_scaling: int = 0
    ipopt_fallback_scaling: int | None = 77
    ipopt_mu_strategy: MuStrategy = "monotone"
    ipopt_fallback_mu_strategy: MuStrategy | None = "adaptive"
    mu_init: float | None = None
    fatrop_free_dependent_goals: bool = True

    def __post_init__(self) -> None:
        if not 1 <= self.intervals <= 2000:
            raise ValueError("intervals: must be in 1..2000")
        if not 1 <= self.degree <= 9:
            raise ValueError("degree: must be in 1..9")
        if self.scheme not in ("radau", "legendre"):
            raise ValueError("scheme: must be 'radau' or 'legendre'")
        if self.solver not in ("ipopt", "fatrop"):
            raise ValueError("solver: must be 'ipopt' or 'fatrop'")
        if not self.tolerance > 0:
            raise ValueError("tolerance: must be > 0")
        if self.max_iterations < 1:
            raise ValueError("max_iterations: must be >= 1")
        if not self.max_cpu_s > 0:
            raise ValueError("max_cpu_s: must be > 0")
        if not self.sample_dt_s > 0:
            raise ValueError("sample_dt_s: must be > 0")
        if self.ipopt_mumps_scaling not in MUMPS_SCALINGS:
            raise ValueError(f"ipopt_mumps_scaling: must be one of {MUMPS_SCALINGS}")
        if self.ipopt_fallback_scaling is not None and (
            self.ipopt_fallback_scaling not in MUMPS_SCALINGS
        ):
            raise ValueError(f"ipopt_fallback_scaling: must be None or one of {MUMPS_SCALINGS}")
        for name in ("ipopt_mu_strategy", "ipopt_fallback_mu_strategy"):
            value = getattr(self, name)
            if value not in ("adaptive", "monotone") and not (
                value is None and name == "ipopt_fallback_mu_strategy"
            ):
                raise ValueError(f"{name}: must be 'adaptive' or 'monotone'")
        if self.mu_init is not None and not (0 < self.mu_init < math.inf):
            raise ValueError("mu_init: must be None or a finite number > 0")

    @property
    def violation_tolerance(self) -> float:
        return max(10.0 * self.tolerance, 1e-6)

    def solver_settings(self) -> dict[str, Any]:
        """The options handed to ``nlpsol`` (reported with the result)."""
        barrier = {} if self.mu_init is None else {"mu_init": self.mu_init}
        if self.solver == "ipopt":
            return {
                "expand": self.expand,
                "print_time": False,
                "ipopt": {
                    "tol": self.tolerance,
                    "max_iter": self.max_iterations,
                    "max_cpu_time": self.max_cpu_s,
                    "print_level": self.print_level,
                    "sb": "yes",
                    "linear_solver": "mumps",
                    "mumps_pivot_order": 0,  # AMD: half the factorisation time of the default
                    "mumps_scaling": self.ipopt_mumps_scaling,
                    "mu_strategy": self.ipopt_mu_strategy,
                    **barrier,
                },
            }
        return {
            "expand": True,  # FATROP needs SX to detect the structure
            "print_time": False,
            "structure_detection": "auto",
            "fatrop": {
                "tol": self.tolerance,
                "max_iter": self.max_iterations,
                "print_level": self.print_level,
                **barrier,
            },
        }


__all__ = ["MUMPS_SCALINGS", "MuStrategy", "RefineOptions", "Scheme", "SolverName"]
