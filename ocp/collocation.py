"""Direct collocation of the refinement problem with ``casadi.Opti``.

Transcription
-------------
The horizon ``[0, T]`` is cut into N equal intervals of length ``h = T / N``.  On
interval k the control ``u_k`` is constant (so a re-simulation with the same
piecewise-constant control is the same continuous problem) and the state is a
polynomial of degree d through the grid state ``x_k`` and d collocation states
``X_k,j`` at ``t_k + tau_j h``, Legendre or Radau points (degree 3, Radau by default).
The collocation equations ``h f(X_k,j, u_k, c) = sum_r C_rj X_k,r`` use THE dynamics
function of :mod:`models.dynamics` (called symbolically, mapped over the stages), and
continuity ``x_k+1 = sum_r D_r X_k,r`` closes the gaps.

The attitude is a quaternion.  Its norm is kept by the dynamics themselves: the
function carries the stabilising term ``k (1 - |q|^2) q``, under which the unit
sphere is invariant and attracting, so the collocated quaternion stays unit to the
collocation error (reported as ``max_quaternion_norm_error``).  Imposing ``|q| = 1``
at the nodes as well would over-determine the problem.  The goal attitude is imposed
as ``vec(q_goal^* (x) q_N) = 0`` (three equations, either sign of ``q_N``).

Ordering for FATROP
-------------------
FATROP's ``structure_detection: auto`` needs a stage-wise NLP.  The variables are
declared stage by stage: ``s_k`` (the state, augmented with ``T`` when the horizon is
free and with the previous control when control rates are bounded, so that nothing
couples stages but the dynamics), then ``u_k`` and the collocation states, then
``s_k+1``.  The constraints are added stage by stage too: first the gap-closing
equality ``s_k+1 = F(s_k, u_k, X_k)``, then that stage's path constraints (start
state, collocation equations, bounds).  IPOPT solves the same NLP.

What kept FATROP from converging was not the ordering but a rank-deficient equality
Jacobian: goal conditions the inputs cannot move (the out-of-plane states of a planar
manoeuvre, the lateral states of a pure surge; symmetry keeps them at the goal) are
linear combinations of the start and dynamics equations at every point.  IPOPT copes;
FATROP answers "Constraint Jacobian is not full rank, adding dual inertia correction"
every iteration, keeps a large regularisation and stalls.  So for FATROP the goal rows
that vanish in the reduced Jacobian at the initial guess
(:meth:`CollocationNLP.dependent_goal_rows`) are handed over as rows without bounds;
they stay in ``g`` and our status checks them on the result.

Structure cache
---------------
An NLP is built once per structure (vehicle, actuators, N, degree, scheme, objective
kind, free or fixed horizon, rate bounds or not) and solver configuration; start,
goal, horizon bounds, current, control bounds, limits and weights are Opti parameters,
so a second request of the same structure only sets values and solves.
"""

from __future__ import annotations

import hashlib
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Hashable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass, replace
from typing import Any, Literal

import casadi as ca
import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation, Slerp

from models.actuators import ActuatorSet
from models.dynamics import STATE_SIZE, DynamicsModel, simulate_piecewise_polynomial, state_pose
from models.trajectory import Trajectory, Verification, compare_with_plan
from models.vehicle import Vehicle
from ocp.problem import ObjectiveKind, RefinementProblem
from ocp.solution import RefinementResult, RefinementStatus, classify_status

Array = NDArray[np.float64]

SolverName = Literal["ipopt", "fatrop"]
Scheme = Literal["radau", "legendre"]

NX = STATE_SIZE
BIG = 1e20  # "no bound" in a parameter (Opti takes finite values only) ...
INFINITE = 1e19  # ... and beyond this a bound becomes inf for the solver (FATROP needs it)
RATE_NONE = 1e6  # a rate bound enters a constraint expression, so "none" must be finite
GOAL_ROWS = 12  # position 3, vec(q_goal^* q_N) 3, body velocity 6
GOAL_ROW_NAMES = ("x", "y", "z", "qx", "qy", "qz", "u", "v", "w", "p", "q", "r")
MUMPS_SCALINGS = (-2, -1, 0, 1, 3, 4, 7, 8, 77)  # IPOPT's accepted values of ICNTL(8)
DEPENDENT_TOLERANCE = 1e-9  # a goal row's reduced Jacobian against its terms: zero below

FatropGuard = Callable[[float], AbstractContextManager[None]]
_fatrop_guard: FatropGuard | None = None


def set_fatrop_guard(guard: FatropGuard | None) -> None:
    """Run every FATROP solver call of this process inside ``guard(max_cpu_s)``
    (``None``: unbounded, the default).  FATROP has no time limit, casadi's plugin calls
    no iteration callback and ignores a failed evaluation, so nothing in the process
    can stop it; a process that may be ended can be bounded from outside
    (``service.cpu_budget.process_cpu_budget``, the service's solver processes)."""
    global _fatrop_guard
    _fatrop_guard = guard


# =============================================================================
# Options
# =============================================================================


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
        bounds FATROP from outside (:func:`set_fatrop_guard`; the service's solver
        processes do).
    sample_dt_s : float
        Spacing of the dense trajectory (s).
    verify : bool
        Re-simulate the refined controls through the simulator.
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
        :meth:`CollocationNLP.dependent_goal_rows`).  With them as equations the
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
    expand: bool = True
    print_level: int = 0
    objective_scale: float = 1.0
    ipopt_mumps_scaling: int = 0
    ipopt_fallback_scaling: int | None = 77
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
                    "mu_strategy": "adaptive",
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


# =============================================================================
# Collocation coefficients
# =============================================================================


@dataclass(frozen=True)
class CollocationScheme:
    """Points ``tau_0 = 0, tau_1..tau_d`` and the matrices of the collocation equations:
    ``C[r, j]`` is the derivative of the r-th Lagrange basis polynomial at ``tau_j``,
    ``D[r]`` its value at 1, ``B[r]`` its integral over [0, 1]."""

    degree: int
    name: str
    tau: Array
    C: Array
    D: Array
    B: Array

    @classmethod
    def build(cls, degree: int, name: str) -> CollocationScheme:
        tau = np.concatenate([[0.0], np.asarray(ca.collocation_points(degree, name), float)])
        n = degree + 1
        C = np.zeros((n, n))
        D = np.zeros(n)
        B = np.zeros(n)
        for r in range(n):
            basis = np.poly1d([1.0])
            for s in range(n):
                if s != r:
                    basis *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
            D[r] = basis(1.0)
            derivative = np.polyder(basis)
            for j in range(n):
                C[r, j] = derivative(tau[j])
            B[r] = np.polyint(basis)(1.0)
        return cls(degree, name, tau, C, D, B)

    def basis_at(self, tau: Array) -> Array:
        """``(len(tau), d + 1)`` values of the Lagrange basis at ``tau`` in [0, 1]."""
        t = np.asarray(tau, dtype=float)
        n = self.degree + 1
        out = np.ones((t.size, n))
        for r in range(n):
            for s in range(n):
                if s != r:
                    out[:, r] *= (t - self.tau[s]) / (self.tau[r] - self.tau[s])
        return out

    @property
    def ends_on_point(self) -> bool:
        """Radau's last point is tau = 1: the last collocation state is x_k+1."""
        return bool(abs(self.tau[-1] - 1.0) < 1e-12)


# =============================================================================
# Structure key and the NLP
# =============================================================================


def _fingerprint(*arrays: Any) -> str:
    digest = hashlib.sha1()
    for a in arrays:
        digest.update(np.ascontiguousarray(np.asarray(a, dtype=float)).tobytes())
        digest.update(b"|")
    return digest.hexdigest()


def vehicle_fingerprint(vehicle: Vehicle) -> str:
    """Everything of a vehicle that enters the dynamics function."""
    return _fingerprint(
        vehicle.metric,
        vehicle.drag,
        [vehicle.weight_n, vehicle.buoyancy_n],
        vehicle.cg_m,
        vehicle.cb_m,
    )


def actuators_fingerprint(actuators: ActuatorSet) -> str:
    """The input fields (the bounds are parameters, not structure)."""
    return _fingerprint(actuators.fields)


def structure_key(problem: RefinementProblem, options: RefineOptions) -> tuple[Hashable, ...]:
    """What fixes the NLP's structure; everything else is a parameter value."""
    return (
        vehicle_fingerprint(problem.vehicle),
        actuators_fingerprint(problem.actuators),
        options.intervals,
        options.degree,
        options.scheme,
        problem.objective.kind,
        not problem.horizon.is_fixed,
        problem.has_rate_limits,
        problem.limits.depth_band_m is not None,
        problem.limits.max_speed_mps is not None,
    )


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


@dataclass
class InitialGuess:
    """Values for every decision variable: grid states ``(N+1, 13)``, collocation
    states ``(N, d, 13)``, controls ``(N, m)``, horizon (s)."""

    states: Array
    collocation_states: Array
    controls: Array
    horizon_s: float


@dataclass
class RawSolution:
    solver_status: str
    iterations: int
    objective: float
    max_violation: float
    solve_time_s: float
    guess: InitialGuess  # the returned point, in the same layout
    free_goal_rows: tuple[int, ...] = ()  # goal rows the solver saw unbounded (FATROP)
    construction_s: float = 0.0  # solver (and Jacobian) built during this call


class CollocationNLP:
    """One built NLP: an Opti problem of a fixed structure with its solver."""

    def __init__(
        self,
        vehicle: Vehicle,
        actuators: ActuatorSet,
        *,
        intervals: int,
        degree: int,
        scheme: Scheme,
        objective_kind: ObjectiveKind,
        free_horizon: bool,
        rate_limited: bool,
        depth_limited: bool = False,
        speed_limited: bool = False,
    ) -> None:
        start_clock = time.perf_counter()
        self.intervals = N = intervals
        self.collocation = coll = CollocationScheme.build(degree, scheme)
        self.free_horizon = free_horizon
        self.rate_limited = rate_limited
        self.objective_kind = objective_kind
        self.m = m = actuators.size
        d = degree
        dynamics = DynamicsModel(vehicle, actuators).function
        opti = self.opti = ca.Opti()

        # ---------------------------------------------------------------------
        # Parameters: everything a request may change without a rebuild
        # ---------------------------------------------------------------------
        self.p_start = opti.parameter(NX)
        self.p_goal_position = opti.parameter(3)
        self.p_goal_quaternion = opti.parameter(4)
        self.p_goal_velocity = opti.parameter(6)
        self.p_horizon = opti.parameter(2)  # (T_min, T_max); equal when fixed
        self.p_current = opti.parameter(3)
        # Controls are decision variables in units of their scale (the bound where there
        # is one): sigma = scale * w.  FATROP's tolerances are absolute, so an objective
        # Hessian of h / scale^2 ~ 1e-4 (newtons) would stall it; in w it is ~ h.
        self.p_control_scale = opti.parameter(m)
        self.p_max_controls = opti.parameter(m)  # bounds on w (1 where bounded)
        self.p_rates = opti.parameter(m)  # bounds on dw/dt
        self.p_depth = opti.parameter(2)  # (z_min, z_max)
        self.p_max_speed_sq = opti.parameter()
        self.p_weights = opti.parameter(2)  # (time, energy)
        self.p_objective_scale = opti.parameter()  # the solver sees scale * J

        # ---------------------------------------------------------------------
        # Variables, declared stage by stage (FATROP ordering)
        # ---------------------------------------------------------------------
        self.X: list[ca.MX] = []  # grid states
        self.T: list[ca.MX] = []  # horizon copies (free horizon)
        self.U_prev: list[ca.MX] = []  # previous scaled controls (rate bounds)
        self.U: list[ca.MX] = []  # scaled controls w
        self.XC: list[ca.MX] = []  # (13, d) collocation states
        for k in range(N + 1):
            self.X.append(opti.variable(NX))
            if free_horizon:
                self.T.append(opti.variable())
            if rate_limited:
                self.U_prev.append(opti.variable(m))
            if k < N:
                self.U.append(opti.variable(m))
                self.XC.append(opti.variable(NX, d))

        # ---------------------------------------------------------------------
        # One stage as a function, mapped over the N stages
        # ---------------------------------------------------------------------
        xs = ca.SX.sym("x", NX)
        xcs = ca.SX.sym("xc", NX, d)
        us = ca.SX.sym("u", m)
        hs = ca.SX.sym("h")
        cs = ca.SX.sym("c", 3)
        points = [xs] + [xcs[:, j] for j in range(d)]
        residuals = []
        for j in range(1, d + 1):
            slope = sum(coll.C[r, j] * points[r] for r in range(d + 1))
            residuals.append(hs * dynamics(points[j], us, cs) - slope)
        x_end = sum(coll.D[r] * points[r] for r in range(d + 1))
        stage = ca.Function(
            "collocation_stage",
            [xs, xcs, us, hs, cs],
            [ca.vertcat(*residuals), x_end],
            ["x", "xc", "u", "h", "current_ned"],
            ["residual", "x_end"],
        )
        horizon = ca.hcat(self.T[:N]) if free_horizon else self.p_horizon[0]
        steps = horizon / N
        self._stage = stage
        self._stage_inputs = (
            ca.hcat(self.X[:N]),
            ca.hcat(self.XC),
            ca.repmat(self.p_control_scale, 1, N) * ca.hcat(self.U),
            steps if free_horizon else ca.repmat(steps, 1, N),
            ca.repmat(self.p_current, 1, N),
        )
        residual_all, x_end_all = stage.map(N)(*self._stage_inputs)

        # ---------------------------------------------------------------------
        # Constraints, stage by stage: gap closing first, then path constraints
        # ---------------------------------------------------------------------
        path_points = list(range(d - 1 if coll.ends_on_point else d))  # x_k+1 is a node
        for k in range(N + 1):
            if k < N:
                gap = [self.X[k + 1] - x_end_all[:, k]]
                if free_horizon:
                    gap.append(self.T[k + 1] - self.T[k])
                if rate_limited:
                    gap.append(self.U_prev[k + 1] - self.U[k])
                opti.subject_to(ca.vertcat(*gap) == 0)
            x = self.X[k]
            if k == 0:
                opti.subject_to(x - self.p_start == 0)
                if free_horizon:
                    opti.subject_to(opti.bounded(self.p_horizon[0], self.T[0], self.p_horizon[1]))
                if rate_limited:
                    opti.subject_to(self.U_prev[0] - self.U[0] == 0)
            if k < N:
                u = self.U[k]
                opti.subject_to(residual_all[:, k] == 0)
                opti.subject_to(opti.bounded(-self.p_max_controls, u, self.p_max_controls))
                if rate_limited and k > 0:
                    h_k = self.T[k] / N if free_horizon else steps
                    opti.subject_to(
                        opti.bounded(-ca.inf, u - self.U_prev[k] - self.p_rates * h_k, 0)
                    )
                    opti.subject_to(
                        opti.bounded(-ca.inf, self.U_prev[k] - u - self.p_rates * h_k, 0)
                    )
            # depth and speed at the node and at the interior collocation points
            samples = [x] + ([self.XC[k][:, j] for j in path_points] if k < N else [])
            for point in samples if k > 0 else samples[1:]:
                if depth_limited:
                    opti.subject_to(opti.bounded(self.p_depth[0], point[2], self.p_depth[1]))
                if speed_limited:
                    nu = point[7:10]
                    opti.subject_to(opti.bounded(-ca.inf, ca.dot(nu, nu), self.p_max_speed_sq))
            if k == N:
                q = x[3:7]
                qg = self.p_goal_quaternion
                vector_error = qg[0] * q[1:4] - q[0] * qg[1:4] - ca.cross(qg[1:4], q[1:4])
                self._goal_residual = ca.vertcat(
                    x[0:3] - self.p_goal_position, vector_error, x[7:13] - self.p_goal_velocity
                )
                opti.subject_to(self._goal_residual == 0)

        # ---------------------------------------------------------------------
        # Objective
        # ---------------------------------------------------------------------
        energy = 0
        for k in range(N):
            h_k = self.T[k] / N if free_horizon else steps
            energy = energy + h_k * ca.sumsqr(self.U[k])
        total_time = self.T[0] if free_horizon else self.p_horizon[0]
        if objective_kind == "energy":
            self.objective = energy
        elif objective_kind == "time":
            self.objective = total_time
        else:
            self.objective = self.p_weights[0] * total_time + self.p_weights[1] * energy
        opti.minimize(self.p_objective_scale * self.objective)

        # ---------------------------------------------------------------------
        # The NLP as Opti baked it, and the layout of its variable vector
        # ---------------------------------------------------------------------
        self._set_neutral_values()
        opti.advanced.bake()
        self.nlp = {"x": opti.x, "p": opti.p, "f": opti.f, "g": opti.g}
        self.nx = int(opti.nx)  # (Opti's accessors cost ~10 ms each call at N = 100)
        self._bounds = ca.Function("nlp_bounds", [opti.p], [opti.lbg, opti.ubg])
        lbg0, ubg0 = (np.asarray(b, float).reshape(-1) for b in self._bounds(opti.value(opti.p)))
        self.equality = [bool(e) for e in lbg0 == ubg0]  # equal at neutral values: equations
        # the goal conditions are the last constraint added: the last rows of g
        ng = len(lbg0)
        self.goal_rows = np.arange(ng - GOAL_ROWS, ng)
        assert all(self.equality[i] for i in self.goal_rows)
        # the stage Jacobians of the goal-row reduction, built on first use (FATROP):
        # (buffer, evaluate) of their function, and d x_k+1 / d (x_k, X_k), constant
        self._reduction_call: Any = None
        self._end_map: tuple[Array, Array] | None = None
        self._reduction_out: list[Array] = []  # its outputs, written in place
        self.construction_s = 0.0  # lazily built parts (those Jacobians), counted as build
        self._layout = self._variable_layout()
        self.transcription_time_s = time.perf_counter() - start_clock
        self.solvers: dict[str, tuple[ca.Function, float]] = {}
        self.lock = threading.Lock()

    # -- layout ----------------------------------------------------------------

    def _variable_layout(self) -> dict[str, Array]:
        """Positions of each variable group in Opti's ``x`` (by evaluating the unpacking
        of ``x = 0, 1, 2, ...``): no hand-indexed lists."""
        N = self.intervals
        groups = {
            "states": ca.hcat(self.X),
            "collocation": ca.hcat([ca.vec(xc) for xc in self.XC]),
            "controls": ca.hcat(self.U),
        }
        if self.free_horizon:
            groups["horizon"] = ca.hcat(self.T)
        if self.rate_limited:
            groups["previous_controls"] = ca.hcat(self.U_prev)
        unpack = ca.Function("unpack", [self.opti.x], list(groups.values()))
        index = unpack(np.arange(self.opti.nx, dtype=float))
        if not isinstance(index, (list, tuple)):
            index = [index]
        layout = {k: np.asarray(v, float).astype(int) for k, v in zip(groups, index, strict=True)}
        assert layout["states"].shape == (NX, N + 1)
        return layout

    def pack(self, guess: InitialGuess) -> Array:
        """The flat initial point of a guess."""
        x0 = np.zeros(self.nx)
        lay = self._layout
        x0[lay["states"].T.reshape(-1)] = guess.states.reshape(-1)
        # collocation: column k is vec(XC_k) of (13, d), column-major
        coll = np.transpose(guess.collocation_states, (0, 2, 1))  # (N, 13, d)
        x0[lay["collocation"].T.reshape(-1)] = np.array(
            [c.reshape(-1, order="F") for c in coll]
        ).reshape(-1)
        scaled = guess.controls / self._scale[None, :]
        x0[lay["controls"].T.reshape(-1)] = scaled.reshape(-1)
        if self.free_horizon:
            x0[lay["horizon"].reshape(-1)] = guess.horizon_s
        if self.rate_limited:
            previous = np.vstack([scaled[:1], scaled])
            x0[lay["previous_controls"].T.reshape(-1)] = previous.reshape(-1)
        return x0

    def unpack(self, x: Array, horizon_parameter: float) -> InitialGuess:
        N, d = self.intervals, self.collocation.degree
        lay = self._layout
        states = x[lay["states"]].T
        coll = np.array([x[lay["collocation"][:, k]].reshape(NX, d, order="F").T for k in range(N)])
        controls = x[lay["controls"]].T * self._scale[None, :]
        horizon = float(x[lay["horizon"][0, 0]]) if self.free_horizon else horizon_parameter
        return InitialGuess(states, coll, controls, horizon)

    # -- solvers ---------------------------------------------------------------

    def dependent_goal_rows(self, x: Array, p: Array) -> tuple[int, ...]:
        """Goal conditions (0..11, :data:`GOAL_ROW_NAMES`) that the inputs cannot move
        to first order at the point ``x``: their rows of the equality Jacobian depend
        linearly on the other equations.

        With ``x_0`` fixed, the grid and collocation states (and the horizon copies
        ``T_k+1``, the previous controls) are determined by the controls (and ``T_0``)
        through the remaining equations; the goal rows' Jacobian reduced onto those free
        variables is :meth:`reduced_goal_jacobian`.  A row of it that vanishes (to
        ``DEPENDENT_TOLERANCE`` against the terms it is the sum of) is a goal condition no
        control reaches.  A planar manoeuvre of a vehicle symmetric about its plane has
        six (depth, roll, pitch and their rates), a pure surge ten: consistent there
        (symmetry keeps them at the goal), but as equations they make the equality
        Jacobian rank deficient at every point (LICQ fails), which stalls FATROP.  Only
        such zero rows are reported, not rows that are combinations of others (a test of
        those would confuse the exponentially growing sensitivities of an unstable motion
        with dependence)."""
        reduced = self.reduced_goal_jacobian(x, p)
        if reduced is None:
            return ()
        M, magnitude = reduced
        size = np.max(np.abs(M), axis=1)
        scale = np.max(magnitude, axis=1)
        return tuple(int(i) for i in np.flatnonzero(size <= DEPENDENT_TOLERANCE * scale))

    def reduced_goal_jacobian(self, x: Array, p: Array) -> tuple[Array, Array] | None:
        """The goal rows' Jacobian with respect to the free variables, the other
        equations eliminated, at the point ``x``, and the sum of the absolute values of
        the terms each entry is the sum of (the scale a zero is judged against: an
        unstable motion makes some entries grow like ``exp(lambda T)``, 1e12 over a 30 s
        depth change).  Columns: the scaled controls ``w_k`` stage by stage (``N m``),
        then ``T_0`` for a free horizon.  ``None`` where a stage's collocation equations
        are singular in its collocation states.

        Computed stage-wise by the adjoint of the collocation recursion (3.4 and 7.5 ms
        at N = 100 and 200), not by a sparse LU of the whole equality Jacobian (14 and
        36 ms, a tenth of a warm FATROP solve; ``tests/ocp/test_goal_reduction.py`` keeps
        it as the reference): per stage ``R(x_k, X_k, sigma_k, h) = 0`` (the
        collocation equations) and ``x_k+1 = E_x x_k + E_c X_k``; with
        ``W_k = E_c R_X^-1`` the adjoint of the goal rows runs back as
        ``lambda_N = dG/dx_N``, ``mu_k = -lambda_k+1 W_k``,
        ``lambda_k = lambda_k+1 E_x + mu_k R_x``, and the reduced row is
        ``mu_k R_sigma diag(scale)`` for ``w_k`` and ``sum_k mu_k R_h / N`` for ``T_0``.
        The previous controls of rate bounds enter no equality but their copies, so they
        do not appear.  Evaluates into this NLP's buffers: call it under :attr:`lock`."""
        if self._reduction_call is None:
            built = time.perf_counter()
            self._build_reduction()
            self.construction_s += time.perf_counter() - built
        assert self._end_map is not None
        N, m = self.intervals, self.m
        nc = NX * self.collocation.degree
        # evaluated into numpy arrays (a dense DM's conversion costs 14 ms at N = 100)
        buffer, evaluate = self._reduction_call
        args = [np.ascontiguousarray(a, dtype=np.float64) for a in (x, p)]
        for i, a in enumerate(args):
            buffer.set_arg(i, a.data)
        evaluate()
        blocks, goal_x, scale = self._reduction_out
        # (N, 13 d, 13 + 13 d + m + 1): per stage d R / d (x_k, vec X_k, sigma_k, h); the
        # output is column-major (13 d, N (13 + 13 d + m + 1))
        R = blocks.reshape((nc, -1, N), order="F").transpose(2, 0, 1)
        R_x, R_X = R[:, :, :NX], R[:, :, NX : NX + nc]
        R_u, R_h = R[:, :, NX + nc : NX + nc + m], R[:, :, -1]
        E_x, E_c = self._end_map
        try:
            W = np.linalg.solve(np.swapaxes(R_X, 1, 2), np.broadcast_to(E_c.T, (N, nc, NX)))
        except np.linalg.LinAlgError:  # a singular collocation block: no reduction
            return None
        W = np.swapaxes(W, 1, 2)  # (N, 13, 13 d): E_c R_X^-1
        A = E_x[None] - W @ R_x  # d x_k+1 / d x_k
        lam = np.empty((N, GOAL_ROWS, NX))  # lambda_k+1
        lam[N - 1] = goal_x.reshape((GOAL_ROWS, NX), order="F")
        for k in range(N - 1, 0, -1):
            lam[k - 1] = lam[k] @ A[k]
        mu = -lam @ W  # (N, 12, 13 d)
        M_u = (mu @ R_u) * scale  # (N, 12, m): d sigma = scale d w
        mag_u = (np.abs(mu) @ np.abs(R_u)) * scale
        columns = [M_u.transpose(1, 0, 2).reshape(GOAL_ROWS, N * m)]
        magnitudes = [mag_u.transpose(1, 0, 2).reshape(GOAL_ROWS, N * m)]
        if self.free_horizon:
            columns.append(np.einsum("kgc,kc->g", mu, R_h)[:, None] / N)
            magnitudes.append(np.einsum("kgc,kc->g", np.abs(mu), np.abs(R_h))[:, None] / N)
        M, magnitude = np.hstack(columns), np.hstack(magnitudes)
        if not (np.all(np.isfinite(M)) and np.all(np.isfinite(magnitude))):
            return None
        return M, magnitude

    def _build_reduction(self) -> None:
        """The function of :meth:`reduced_goal_jacobian`: the collocation equations'
        Jacobians of every stage (the stage function mapped over N), the goal rows'
        Jacobian in ``x_N``, and the control scale; and the (constant) end map."""
        stage, (x, xc, sigma, h, current) = self._stage, self._stage_inputs
        xs, xcs, us, hs, cs = (stage.sx_in(i) for i in range(5))
        residual, x_end = stage(xs, xcs, us, hs, cs)
        wrt = ca.vertcat(xs, ca.vec(xcs), us, hs)
        jac = ca.Function("stage_jacobian", [xs, xcs, us, hs, cs], [ca.jacobian(residual, wrt)])
        end = ca.Function("end_map", [xs, xcs], [ca.jacobian(x_end, ca.vertcat(xs, ca.vec(xcs)))])
        E = np.asarray(end(np.zeros(NX), np.zeros(xcs.shape)), float)
        self._end_map = (E[:, :NX], E[:, NX:])
        N = self.intervals
        blocks = jac.map(N)(x, xc, sigma, h, current)
        goal_x = ca.jacobian(self._goal_residual, self.X[N])
        function = ca.Function(
            "reduction_blocks",
            [self.opti.x, self.opti.p],
            [ca.densify(blocks), ca.densify(goal_x), ca.densify(self.p_control_scale)],
        )
        self._reduction_call = function.buffer()
        self._reduction_out = [np.zeros(function.nnz_out(i)) for i in range(3)]
        for i, out in enumerate(self._reduction_out):
            self._reduction_call[0].set_res(i, out.data)

    def solver(
        self, options: RefineOptions, free_goal_rows: tuple[int, ...] = ()
    ) -> tuple[ca.Function, float, bool]:
        """The solver of these options (built on first use): function, build time, hit.
        ``free_goal_rows`` (FATROP): goal rows handed over as inequalities (their bounds
        are then infinite), so the solver sees a full-rank equality Jacobian."""
        key = repr(sorted(_flatten(options.solver_settings()).items())) + repr(free_goal_rows)
        if key in self.solvers:
            function, built = self.solvers[key]
            return function, built, True
        start = time.perf_counter()
        settings = options.solver_settings()
        if options.solver == "fatrop":
            equality = list(self.equality)
            for i in free_goal_rows:
                equality[int(self.goal_rows[i])] = False
            settings = {**settings, "equality": equality}
        function = ca.nlpsol(f"refine_{options.solver}", options.solver, self.nlp, settings)
        built = time.perf_counter() - start
        self.solvers[key] = (function, built)
        return function, built, False

    def _set_neutral_values(self) -> None:
        o = self.opti
        o.set_value(self.p_start, np.r_[0, 0, 0, 1, 0, 0, 0, np.zeros(6)])
        o.set_value(self.p_goal_position, np.zeros(3))
        o.set_value(self.p_goal_quaternion, [1, 0, 0, 0])
        o.set_value(self.p_goal_velocity, np.zeros(6))
        o.set_value(self.p_horizon, [1.0, 2.0])
        o.set_value(self.p_current, np.zeros(3))
        o.set_value(self.p_max_controls, np.full(self.m, BIG))
        o.set_value(self.p_control_scale, np.ones(self.m))
        self._scale = np.ones(self.m)
        o.set_value(self.p_rates, np.full(self.m, RATE_NONE))
        o.set_value(self.p_depth, [-BIG, BIG])
        o.set_value(self.p_max_speed_sq, BIG)
        o.set_value(self.p_weights, [1.0, 1.0])
        o.set_value(self.p_objective_scale, 1.0)

    def set_problem(self, problem: RefinementProblem) -> Array:
        """Parameter values of a request, as the flat ``p`` of the NLP."""
        o = self.opti
        lim = problem.limits
        o.set_value(self.p_start, problem.start)
        o.set_value(self.p_goal_position, problem.goal[0:3])
        o.set_value(self.p_goal_quaternion, problem.goal[3:7])
        o.set_value(self.p_goal_velocity, problem.goal[7:13])
        o.set_value(self.p_horizon, [problem.horizon.minimum_s, problem.horizon.maximum_s])
        o.set_value(self.p_current, problem.current_ned)
        scale = self._scale = problem.control_scale
        o.set_value(self.p_control_scale, scale)
        o.set_value(self.p_max_controls, np.minimum(problem.actuators.max_controls / scale, BIG))
        rates = lim.max_control_rates if lim.max_control_rates is not None else [RATE_NONE] * self.m
        o.set_value(self.p_rates, np.minimum(np.asarray(rates, float) / scale, RATE_NONE))
        depth = lim.depth_band_m if lim.depth_band_m is not None else (-BIG, BIG)
        o.set_value(self.p_depth, np.clip(np.asarray(depth, float), -BIG, BIG))
        speed = lim.max_speed_mps
        o.set_value(self.p_max_speed_sq, BIG if speed is None or speed > 1e10 else speed**2)
        o.set_value(
            self.p_weights, [problem.objective.time_weight, problem.objective.energy_weight]
        )
        o.set_value(self.p_objective_scale, self._objective_scale)
        return np.asarray(o.value(self.nlp["p"]), float).reshape(-1)

    def solve(
        self, problem: RefinementProblem, guess: InitialGuess, options: RefineOptions
    ) -> RawSolution:
        """Set the request's values and initial guess, solve, and read the point back.

        FATROP (unless ``fatrop_free_dependent_goals`` is off): the goal rows dependent
        at the initial guess are solved as unbounded rows; the violation (and so our
        status) is still measured against every goal condition."""
        start = time.perf_counter()
        constructed = self.construction_s
        self._objective_scale = options.objective_scale
        p = self.set_problem(problem)
        lbg, ubg = (np.asarray(b, float).reshape(-1) for b in self._bounds(p))
        lbg[lbg <= -INFINITE] = -np.inf
        ubg[ubg >= INFINITE] = np.inf
        x0 = self.pack(guess)
        freed: tuple[int, ...] = ()
        if options.solver == "fatrop" and options.fatrop_free_dependent_goals:
            freed = self.dependent_goal_rows(x0, p)
        function, solver_build_s, solver_hit = self.solver(options, freed)
        construction_s = self.construction_s - constructed + (0.0 if solver_hit else solver_build_s)
        solver_lbg, solver_ubg = lbg.copy(), ubg.copy()
        solver_lbg[self.goal_rows[list(freed)]] = -np.inf
        solver_ubg[self.goal_rows[list(freed)]] = np.inf
        try:
            guard = _fatrop_guard if options.solver == "fatrop" else None
            with guard(options.max_cpu_s) if guard is not None else nullcontext():
                out = function(x0=x0, p=p, lbg=solver_lbg, ubg=solver_ubg)
            stats = function.stats()
            x = np.asarray(out["x"], float).reshape(-1)
            g = np.asarray(out["g"], float).reshape(-1)
            objective = float(out["f"]) / options.objective_scale
        except RuntimeError as exc:  # an evaluation error that casadi raises
            stats = {"return_status": _short(str(exc)), "iter_count": -1}
            x, g, objective = x0, np.full(len(lbg), np.nan), float("nan")
        elapsed = time.perf_counter() - start - construction_s  # construction is build time
        status = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", -1))
        with np.errstate(invalid="ignore"):
            gaps = np.concatenate([[0.0], lbg - g, g - ubg])
        violation = float(np.max(gaps)) if np.all(np.isfinite(g)) else float("inf")
        point = self.unpack(x, problem.horizon.minimum_s)
        return RawSolution(
            status, iterations, objective, violation, elapsed, point, freed, construction_s
        )


def _short(message: str) -> str:
    last = [line for line in message.strip().splitlines() if line.strip()]
    return last[-1][:200] if last else "error"


# =============================================================================
# Cache
# =============================================================================

CACHE_SIZE = 16
_cache: OrderedDict[tuple[Hashable, ...], CollocationNLP] = OrderedDict()
_cache_lock = threading.Lock()


def clear_cache() -> None:
    with _cache_lock:
        _cache.clear()


def cached_nlp(problem: RefinementProblem, options: RefineOptions) -> tuple[CollocationNLP, bool]:
    """The built NLP for this structure, and whether it came from the cache."""
    key = structure_key(problem, options)
    with _cache_lock:
        nlp = _cache.get(key)
        if nlp is not None:
            _cache.move_to_end(key)
            return nlp, True
    nlp = CollocationNLP(
        problem.vehicle,
        problem.actuators,
        intervals=options.intervals,
        degree=options.degree,
        scheme=options.scheme,
        objective_kind=problem.objective.kind,
        free_horizon=not problem.horizon.is_fixed,
        rate_limited=problem.has_rate_limits,
        depth_limited=problem.limits.depth_band_m is not None,
        speed_limited=problem.limits.max_speed_mps is not None,
    )
    with _cache_lock:
        _cache[key] = nlp
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    return nlp, False


# =============================================================================
# Initial guesses
# =============================================================================


def _time_grid(horizon_s: float, intervals: int, tau: Array) -> tuple[Array, Array]:
    """Grid times ``(N+1,)`` and collocation times ``(N, d)``."""
    h = horizon_s / intervals
    nodes = np.arange(intervals + 1, dtype=float) * h
    colloc = np.asarray(nodes[:-1, None] + h * tau[None, 1:], dtype=float)
    return nodes, colloc


def straight_line_states(problem: RefinementProblem, times: Array, horizon_s: float) -> Array:
    """A cold-start guess: the position along the straight line and the attitude along
    the slerp from start to goal, both with the rest-to-rest profile ``3 s^2 - 2 s^3``;
    the body velocity is the one of that motion."""
    s_of = np.clip(np.asarray(times, float) / horizon_s, 0.0, 1.0)
    s = 3 * s_of**2 - 2 * s_of**3
    ds = (6 * s_of - 6 * s_of**2) / horizon_s
    b0, b1 = problem.start[0:3], problem.goal[0:3]
    q0, q1 = problem.start[3:7], problem.goal[3:7]
    rotations = Rotation.from_quat(np.array([np.r_[q0[1:], q0[0]], np.r_[q1[1:], q1[0]]]))
    slerp = Slerp([0.0, 1.0], rotations)
    R = slerp(s)
    relative = (rotations[0].inv() * rotations[1]).as_rotvec()  # body-frame rotation vector
    quat = R.as_quat()
    quat = np.column_stack([quat[:, 3], quat[:, :3]])
    quat = _continuous_sign(quat, q0)
    position = b0[None, :] + s[:, None] * (b1 - b0)[None, :]
    v_ned = ds[:, None] * (b1 - b0)[None, :]
    matrices = R.as_matrix()
    nu = np.einsum("kji,kj->ki", matrices, v_ned)
    omega = ds[:, None] * relative[None, :]
    return np.hstack([position, quat, nu, omega])


def _continuous_sign(quat: Array, reference: Array) -> Array:
    out = quat.copy()
    previous = np.asarray(reference, float)
    for k in range(len(out)):
        if np.dot(out[k], previous) < 0:
            out[k] = -out[k]
        previous = out[k]
    return out


def _states_from_trajectory(trajectory: Trajectory, times: Array, horizon_s: float) -> Array:
    """Trajectory states at ``times`` of the refinement horizon (the trajectory's own
    time rescaled onto ``[0, horizon_s]``; velocities scaled accordingly)."""
    t = np.asarray(trajectory.t_s, float) - float(trajectory.t_s[0])
    duration = float(t[-1]) if t[-1] > 0 else horizon_s
    scale = duration / horizon_s
    tt = np.clip(np.asarray(times, float).reshape(-1) * scale, 0.0, duration)
    position = np.column_stack([np.interp(tt, t, trajectory.position[:, i]) for i in range(3)])
    velocity = scale * np.column_stack(
        [np.interp(tt, t, trajectory.velocity[:, i]) for i in range(6)]
    )
    q = _continuous_sign(np.asarray(trajectory.quaternion, float), trajectory.quaternion[0])
    rotations = Rotation.from_quat(np.column_stack([q[:, 1:], q[:, 0]]))
    if len(t) > 1:
        R = Slerp(t, rotations)(tt)
    else:
        R = Rotation.from_quat(np.tile(rotations.as_quat(), (len(tt), 1)))
    quat = R.as_quat()
    quat = _continuous_sign(np.column_stack([quat[:, 3], quat[:, :3]]), q[0])
    return np.hstack([position, quat, velocity])


def _controls_from_trajectory(
    trajectory: Trajectory, times: Array, horizon_s: float, m: int
) -> Array:
    t = np.asarray(trajectory.t_s, float) - float(trajectory.t_s[0])
    duration = float(t[-1]) if t[-1] > 0 else horizon_s
    scale = duration / horizon_s
    tt = np.clip(times * scale, 0.0, duration)
    controls = np.asarray(trajectory.controls, float)
    if controls.ndim != 2 or controls.shape[1] != m:
        return np.zeros((len(tt), m))
    # forces scale with accelerations (~ 1 / time^2) where the horizon differs
    return scale**2 * np.column_stack([np.interp(tt, t, controls[:, a]) for a in range(m)])


def initial_guess(
    problem: RefinementProblem,
    options: RefineOptions,
    warm_start: Trajectory | None = None,
) -> InitialGuess:
    """Grid and collocation values from a trajectory (warm start) or the straight line
    (cold start).  The horizon is the problem's guess, or for a free horizon without a
    guess the warm start's duration when it lies within the bounds."""
    coll = CollocationScheme.build(options.degree, options.scheme)
    horizon = problem.horizon.initial_s
    if warm_start is not None and problem.horizon.guess_s is None:
        duration = float(warm_start.t_s[-1] - warm_start.t_s[0])
        if problem.horizon.minimum_s <= duration <= problem.horizon.maximum_s:
            horizon = duration
    nodes, colloc = _time_grid(horizon, options.intervals, coll.tau)
    N, d, m = options.intervals, options.degree, problem.actuators.size
    mids = nodes[:-1] + 0.5 * horizon / N
    if warm_start is None:
        states = straight_line_states(problem, nodes, horizon)
        cstates = straight_line_states(problem, colloc.reshape(-1), horizon)
        controls = np.zeros((N, m))
    else:
        states = _states_from_trajectory(warm_start, nodes, horizon)
        cstates = _states_from_trajectory(warm_start, colloc.reshape(-1), horizon)
        controls = _controls_from_trajectory(warm_start, mids, horizon, m)
        bounds = np.asarray(problem.actuators.max_controls, float)
        controls = np.clip(controls, -bounds, bounds)
    states[0] = problem.start
    return InitialGuess(states, cstates.reshape(N, d, NX), controls, horizon)


# =============================================================================
# Results: grid, dense trajectory, re-simulation
# =============================================================================


def _grid_trajectory(point: InitialGuess) -> Trajectory:
    N = len(point.controls)
    t = np.linspace(0.0, point.horizon_s, N + 1)
    x = point.states
    controls = np.vstack([point.controls, point.controls[-1:]])
    q = x[:, 3:7] / np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    return Trajectory(t, x[:, 0:3].copy(), q, x[:, 7:13].copy(), controls)


def dense_trajectory(point: InitialGuess, scheme: CollocationScheme, dt_s: float) -> Trajectory:
    """The collocation polynomials sampled every ``dt_s`` (and at the end)."""
    N = len(point.controls)
    T = point.horizon_s
    h = T / N
    count = max(int(math.ceil(T / dt_s)), N) + 1
    t = np.linspace(0.0, T, count)
    k = np.minimum((t / h).astype(int), N - 1)
    tau = t / h - k
    basis = scheme.basis_at(tau)  # (count, d+1)
    values = np.stack(
        [np.vstack([point.states[i], point.collocation_states[i]]) for i in range(N)]
    )  # (N, d+1, 13)
    x = np.einsum("kr,krn->kn", basis, values[k])
    x[-1] = point.states[-1]
    q = x[:, 3:7] / np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    return Trajectory(t, x[:, 0:3], q, x[:, 7:13], point.controls[k])


def _verify(problem: RefinementProblem, point: InitialGuess) -> Verification:
    """Re-simulate the refined controls (constant on each interval) on the full dynamics
    from the problem's start, by CVODES at rtol 1e-12; the deviation is measured
    against the refined states at the grid points."""
    model = DynamicsModel(problem.vehicle, problem.actuators)
    N = len(point.controls)
    breakpoints = point.horizon_s * np.arange(N + 1) / N
    # Start exactly at the problem's start: the collocated first state equals it only to
    # rounding, and a torpedo in surge is open-loop unstable (Munk moment), so even
    # 1e-15 off the symmetry plane would grow into a visible out-of-plane drift.
    sim = simulate_piecewise_polynomial(
        model,
        problem.start,
        breakpoints,
        [np.asarray(u, dtype=float).reshape(-1, 1) for u in point.controls],
        current_ned=problem.current_ned,
        rtol=1e-12,
        atol=1e-12,
        points_per_segment=1,
    )
    planned = np.asarray(point.states[:, 0:3], dtype=float).copy()
    planned[0] = problem.start[0:3]
    return compare_with_plan(sim, planned, state_pose(problem.goal))


def _quaternion_norm_error(point: InitialGuess) -> float:
    q = np.vstack([point.states[:, 3:7], point.collocation_states.reshape(-1, NX)[:, 3:7]])
    return float(np.max(np.abs(np.linalg.norm(q, axis=1) - 1.0)))


# =============================================================================
# Entry point
# =============================================================================


RESIMULATION_NOTE_M = 0.1  # above this final miss, the result says why it may happen


def refine(
    problem: RefinementProblem,
    options: RefineOptions | None = None,
    warm_start: Trajectory | None = None,
) -> RefinementResult:
    """Solve the refinement OCP; picklable in, picklable out, never raises on an
    infeasible or failed solve (the status says what happened).

    The built NLP is taken from the per-process cache when its structure was seen
    before (``cache_hit``; ``build_time_s`` is then 0).  An IPOPT solve that ends at
    its iteration limit or fails is repeated once with the other MUMPS scaling
    (:attr:`RefineOptions.ipopt_fallback_scaling`), and the better result kept, with a
    note."""
    options = options or RefineOptions()
    notes: list[str] = []
    nlp, hit = cached_nlp(problem, options)
    guess = initial_guess(problem, options, warm_start)

    def solve(opts: RefineOptions) -> tuple[RawSolution, RefinementStatus]:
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

    raw, status = solve(options)
    construction_s, solve_time_s = raw.construction_s, raw.solve_time_s
    fallback = options.ipopt_fallback_scaling
    if (
        options.solver == "ipopt"
        and status in ("iteration_limit", "failed")
        and fallback is not None
        and fallback != options.ipopt_mumps_scaling
    ):
        used = options
        options = replace(options, ipopt_mumps_scaling=fallback)
        again, again_status = solve(options)
        construction_s += again.construction_s
        solve_time_s += again.solve_time_s
        first = f"{status} ({raw.solver_status}) after {raw.iterations} iterations"
        if _rank(again_status, again.objective) < _rank(status, raw.objective):
            kept = f"kept the second: {again_status} after {again.iterations} iterations"
            raw, status = again, again_status
        else:
            kept = f"kept the first (the second: {again_status} after {again.iterations})"
            options = used
        notes.append(
            f"IPOPT with MUMPS scaling {used.ipopt_mumps_scaling} ended {first}; solved "
            f"again from the same guess with scaling {fallback} and {kept} "
            "(solve_time_s counts both)"
        )
    solver_hit = construction_s == 0.0
    build_time_s = (0.0 if hit else nlp.transcription_time_s) + construction_s
    if options.solver == "fatrop" and _fatrop_guard is None:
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
    point = raw.guess
    grid = _grid_trajectory(point)
    dense = dense_trajectory(point, nlp.collocation, options.sample_dt_s)
    verification = None
    finite = all(
        np.all(np.isfinite(a)) for a in (point.states, point.collocation_states, point.controls)
    )
    if options.verify and finite and status != "infeasible":
        verification = _verify(problem, point)
        miss = verification.final_position_error_m
        if not miss <= RESIMULATION_NOTE_M:
            notes.append(
                f"the open-loop re-simulation ends {miss:.3g} m from the goal: straight runs "
                "of a torpedo are open-loop unstable (Munk moment), so any error of the "
                "open-loop controls, of the collocation or of rounding, grows exponentially "
                "with the distance run; more intervals help on short runs only, long ones "
                "need feedback (docs/ocp.md)"
            )
    elif not finite:
        notes.append("the solver returned non-finite values; no re-simulation")
    q_error = _quaternion_norm_error(point) if finite else float("nan")
    return RefinementResult(
        status=status,
        solver_status=raw.solver_status,
        solver=options.solver,
        solver_options=options.solver_settings(),
        objective=raw.objective,
        iterations=raw.iterations,
        build_time_s=build_time_s,
        solve_time_s=solve_time_s,
        cache_hit=hit and solver_hit,
        max_violation=raw.max_violation,
        horizon_s=point.horizon_s,
        grid=grid,
        dense=dense,
        verification=verification,
        max_quaternion_norm_error=q_error,
        warm_started=warm_start is not None,
        intervals=options.intervals,
        degree=options.degree,
        scheme=options.scheme,
        notes=tuple(notes),
    )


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


__all__ = [
    "CollocationNLP",
    "CollocationScheme",
    "InitialGuess",
    "RefineOptions",
    "cached_nlp",
    "clear_cache",
    "dense_trajectory",
    "initial_guess",
    "refine",
    "refine_from_both",
    "structure_key",
]
