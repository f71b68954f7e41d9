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
(:mod:`ocp.goal_reduction`) are handed over as rows without bounds;
they stay in ``g`` and our status checks them on the result.

Structure cache
---------------
An NLP is built once per structure (the plant's model vehicle, i.e. the vehicle without
drag in the ideal fluid, its actuators, N, degree, scheme, objective kind, free or fixed
horizon, rate bounds or not) and solver configuration; start, goal, horizon bounds,
current, control bounds, limits and weights are Opti parameters, so a second request
of the same structure only sets values and solves
(:mod:`ocp.structure` says what the structure is, :mod:`ocp.cache` keeps the NLPs).
"""

from __future__ import annotations

import threading
import time
from contextlib import nullcontext
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from models.actuators import ActuatorSet
from models.dynamics import STATE_SIZE, DynamicsModel
from ocp.fatrop_guard import fatrop_guard
from ocp.goal_reduction import GoalReduction, zero_rows
from ocp.guess import InitialGuess
from ocp.options import RefineOptions
from ocp.problem import RefinementProblem
from ocp.scheme import CollocationScheme
from ocp.structure import NLPStructure

Array = NDArray[np.float64]
IndexArray = NDArray[np.intp]  # positions in the flat decision vector

NX = STATE_SIZE
BIG = 1e20  # "no bound" in a parameter (Opti takes finite values only) ...
INFINITE = 1e19  # ... and beyond this a bound becomes inf for the solver (FATROP needs it)
RATE_NONE = 1e6  # a rate bound enters a constraint expression, so "none" must be finite
# weight of the fins' effort (deflection over its limit, squared) beside the shaft power
# (in nominal units): without it the optimum is flat in the fin commands wherever they
# do not change the path (bench/bench_remus100.py: a warm re-plan took 12 IPOPT
# iterations without it, 9 with it; the cold solve 32 and 15)
FIN_EFFORT = 0.01
GOAL_ROWS = 12  # position 3, vec(q_goal^* q_N) 3, body velocity 6
GOAL_ROW_NAMES = ("x", "y", "z", "qx", "qy", "qz", "u", "v", "w", "p", "q", "r")


def _flatten(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flatten(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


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
    """One built NLP: an Opti problem of a fixed structure with its solver.

    ``model`` is the problem's ``plant.dynamics``: its function is the one the
    collocation equations call, its actuators set the controls.  ``structure`` says
    what else fixes the NLP's shape (:class:`ocp.structure.NLPStructure`).

    The transcription is built in steps, as rockit's ``DirectCollocation`` is
    (``add_variables``, ``add_constraints``, ...), each one method:
    :meth:`_add_parameters` (everything a request may change without a rebuild),
    :meth:`_add_variables` (stage by stage, the FATROP ordering),
    :meth:`_add_stage_function` (one collocation interval, mapped over the N),
    :meth:`_add_constraints` (stage by stage: gap closing, then path constraints, the
    goal last), :meth:`_add_objective` and :meth:`_bake` (the NLP as Opti baked it and
    the layout of its variable vector).  The order of the steps, and of the calls
    inside each, is the order of ``p``, ``x`` and ``g``: it is part of the NLP."""

    def __init__(self, model: DynamicsModel, structure: NLPStructure) -> None:
        start_clock = time.perf_counter()
        self.structure = structure
        self.intervals = structure.intervals
        self.collocation = CollocationScheme.build(structure.degree, structure.scheme)
        self.free_horizon = structure.free_horizon
        self.rate_limited = structure.rate_limited
        self.objective_kind = structure.objective_kind
        self.keep_in_planes = structure.keep_in_planes
        self.m = model.actuators.size
        self.opti = ca.Opti()
        self._add_parameters()
        self._add_variables()
        self._add_stage_function(model.function)
        self._add_constraints()
        self._add_objective(model.actuators)
        self._bake()
        self.transcription_time_s = time.perf_counter() - start_clock
        self.solvers: dict[str, tuple[ca.Function, float]] = {}
        self.lock = threading.Lock()

    # -- the transcription, step by step -----------------------------------------

    def _add_parameters(self) -> None:
        """Opti parameters: everything a request may change without a rebuild."""
        opti, m = self.opti, self.m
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
        # keep-in half-planes (a_north, a_east, b), a_n x + a_e y <= b (limits.keep_in)
        planes = self.keep_in_planes
        self.p_keep_in = opti.parameter(planes, 3) if planes else None
        self.p_weights = opti.parameter(2)  # (time, energy)
        self.p_objective_scale = opti.parameter()  # the solver sees scale * J

    def _add_variables(self) -> None:
        """Decision variables, declared stage by stage (the FATROP ordering): ``x_k``,
        ``T_k`` (free horizon), the previous controls (rate bounds), then ``u_k`` and
        the collocation states of interval k."""
        opti, N, m, d = self.opti, self.intervals, self.m, self.collocation.degree
        self.X: list[ca.MX] = []  # grid states
        self.T: list[ca.MX] = []  # horizon copies (free horizon)
        self.U_prev: list[ca.MX] = []  # previous scaled controls (rate bounds)
        self.U: list[ca.MX] = []  # scaled controls w
        self.XC: list[ca.MX] = []  # (13, d) collocation states
        for k in range(N + 1):
            self.X.append(opti.variable(NX))
            if self.free_horizon:
                self.T.append(opti.variable())
            if self.rate_limited:
                self.U_prev.append(opti.variable(m))
            if k < N:
                self.U.append(opti.variable(m))
                self.XC.append(opti.variable(NX, d))

    def _add_stage_function(self, dynamics: ca.Function) -> None:
        """One collocation interval as a function of ``(x, xc, u, h, current)``,
        mapped over the N intervals: its collocation residuals and end state."""
        N, m, coll = self.intervals, self.m, self.collocation
        d = coll.degree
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
        horizon = ca.hcat(self.T[:N]) if self.free_horizon else self.p_horizon[0]
        steps = horizon / N
        # the fixed horizon's one step expression, shared by every use (rates, objective)
        self._fixed_step = None if self.free_horizon else steps
        self._stage = stage
        self._stage_inputs = (
            ca.hcat(self.X[:N]),
            ca.hcat(self.XC),
            ca.repmat(self.p_control_scale, 1, N) * ca.hcat(self.U),
            steps if self.free_horizon else ca.repmat(steps, 1, N),
            ca.repmat(self.p_current, 1, N),
        )
        self._residual_all, self._x_end_all = stage.map(N)(*self._stage_inputs)

    def _step(self, k: int) -> ca.MX:
        """The length of interval k (s)."""
        return self.T[k] / self.intervals if self._fixed_step is None else self._fixed_step

    def _add_constraints(self) -> None:
        """Constraints stage by stage: gap closing first, then that stage's path
        constraints (start conditions, collocation equations, control and rate bounds,
        depth, speed and keep-in), the goal conditions last (the last rows of ``g``)."""
        N = self.intervals
        for k in range(N + 1):
            if k < N:
                self._add_gap_closing(k)
            if k == 0:
                self._add_start_conditions()
            if k < N:
                self._add_interval_constraints(k)
            self._add_path_constraints(k)
        self._add_goal_conditions()

    def _add_gap_closing(self, k: int) -> None:
        """``s_k+1 = F(s_k, u_k, X_k)``: the state, the horizon copy, the previous control."""
        gap = [self.X[k + 1] - self._x_end_all[:, k]]
        if self.free_horizon:
            gap.append(self.T[k + 1] - self.T[k])
        if self.rate_limited:
            gap.append(self.U_prev[k + 1] - self.U[k])
        self.opti.subject_to(ca.vertcat(*gap) == 0)

    def _add_start_conditions(self) -> None:
        opti = self.opti
        opti.subject_to(self.X[0] - self.p_start == 0)
        if self.free_horizon:
            opti.subject_to(opti.bounded(self.p_horizon[0], self.T[0], self.p_horizon[1]))
        if self.rate_limited:
            opti.subject_to(self.U_prev[0] - self.U[0] == 0)

    def _add_interval_constraints(self, k: int) -> None:
        """Interval k's collocation equations, control bounds and rate bounds."""
        opti, u = self.opti, self.U[k]
        opti.subject_to(self._residual_all[:, k] == 0)
        opti.subject_to(opti.bounded(-self.p_max_controls, u, self.p_max_controls))
        if self.rate_limited and k > 0:
            h_k = self._step(k)
            opti.subject_to(opti.bounded(-ca.inf, u - self.U_prev[k] - self.p_rates * h_k, 0))
            opti.subject_to(opti.bounded(-ca.inf, self.U_prev[k] - u - self.p_rates * h_k, 0))

    def _add_path_constraints(self, k: int) -> None:
        """Depth, speed and keep-in at node k (not the start, which is given) and at
        interval k's interior collocation points (the end point is node k+1's)."""
        structure, opti = self.structure, self.opti
        d = self.collocation.degree
        path_points = range(d - 1 if self.collocation.ends_on_point else d)
        x = self.X[k]
        samples = [x] + ([self.XC[k][:, j] for j in path_points] if k < self.intervals else [])
        for point in samples if k > 0 else samples[1:]:
            if structure.depth_limited:
                opti.subject_to(opti.bounded(self.p_depth[0], point[2], self.p_depth[1]))
            if structure.speed_limited:
                nu = point[7:10]
                opti.subject_to(opti.bounded(-ca.inf, ca.dot(nu, nu), self.p_max_speed_sq))
            if self.p_keep_in is not None:
                planes = self.p_keep_in
                reach = ca.mtimes(planes[:, 0:2], point[0:2]) - planes[:, 2]
                opti.subject_to(opti.bounded(-ca.inf, reach, 0))

    def _add_goal_conditions(self) -> None:
        """Position, ``vec(q_goal^* (x) q_N)`` (either sign of ``q_N``) and body
        velocity at the last node: :data:`GOAL_ROWS` equations."""
        x = self.X[self.intervals]
        q = x[3:7]
        qg = self.p_goal_quaternion
        vector_error = qg[0] * q[1:4] - q[0] * qg[1:4] - ca.cross(qg[1:4], q[1:4])
        self._goal_residual = ca.vertcat(
            x[0:3] - self.p_goal_position, vector_error, x[7:13] - self.p_goal_velocity
        )
        self.opti.subject_to(self._goal_residual == 0)

    def _add_objective(self, actuators: ActuatorSet) -> None:
        """Energy (shaft power and fin effort for physical actuators with a propeller,
        else ``|w|^2``), time, or their weighted sum; the solver sees it scaled."""
        energy = 0
        power = _power_function(actuators)
        fin_mask = [float(unit == "rad") for unit in actuators.units]
        for k in range(self.intervals):
            h_k = self._step(k)
            if power is None:
                energy = energy + h_k * ca.sumsqr(self.U[k])
            else:  # shaft power at the interval's start state, in nominal units
                sigma_k = self.p_control_scale * self.U[k]
                effort = ca.sumsqr(ca.DM(fin_mask) * self.U[k])
                energy = energy + h_k * (power(self.X[k][7:13], sigma_k) + FIN_EFFORT * effort)
        total_time = self.T[0] if self.free_horizon else self.p_horizon[0]
        if self.objective_kind == "energy":
            self.objective = energy
        elif self.objective_kind == "time":
            self.objective = total_time
        else:
            self.objective = self.p_weights[0] * total_time + self.p_weights[1] * energy
        self.opti.minimize(self.p_objective_scale * self.objective)

    def _bake(self) -> None:
        """The NLP as Opti baked it, its bounds, which rows are equations, where the
        goal rows are, the goal-row reduction and the layout of its variable vector."""
        opti = self.opti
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
        # the goal-row reduction (FATROP), its stage Jacobians built on first use
        self._reduction = GoalReduction(
            self._stage,
            self._stage_inputs,
            self._goal_residual,
            self.X[self.intervals],
            self.nlp,
            self.p_control_scale,
            intervals=self.intervals,
            free_horizon=self.free_horizon,
        )
        self.construction_s = 0.0  # lazily built parts (those Jacobians), counted as build
        self._layout = self._variable_layout()

    # -- layout ----------------------------------------------------------------

    def _variable_layout(self) -> dict[str, IndexArray]:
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
        # the unpacked positions come back as floats (casadi's DM); they are exact
        # integers, and an index array must be one
        layout = {
            k: np.rint(np.asarray(v, float)).astype(np.intp)
            for k, v in zip(groups, index, strict=True)
        }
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
        such zero rows are reported (:func:`ocp.goal_reduction.zero_rows`)."""
        return zero_rows(self.reduced_goal_jacobian(x, p))

    def reduced_goal_jacobian(self, x: Array, p: Array) -> tuple[Array, Array] | None:
        """The goal rows' Jacobian reduced onto the free variables at ``x``, and the
        magnitude of its terms (:meth:`ocp.goal_reduction.GoalReduction.jacobian`).  Its
        first call builds the stage Jacobians, counted in :attr:`construction_s`.
        Evaluates into this NLP's buffers: call it under :attr:`lock`."""
        if not self._reduction.built:
            built = time.perf_counter()
            self._reduction.build()
            self.construction_s += time.perf_counter() - built
        return self._reduction.jacobian(x, p)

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
        if self.p_keep_in is not None:
            o.set_value(self.p_keep_in, np.tile([1.0, 0.0, BIG], (self.keep_in_planes, 1)))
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
        o.set_value(self.p_max_controls, np.minimum(problem.planning_bounds / scale, BIG))
        given = problem.control_rates
        rates = [RATE_NONE] * self.m if given is None else given
        o.set_value(self.p_rates, np.minimum(np.asarray(rates, float) / scale, RATE_NONE))
        depth = lim.depth_band_m if lim.depth_band_m is not None else (-BIG, BIG)
        o.set_value(self.p_depth, np.clip(np.asarray(depth, float), -BIG, BIG))
        speed = lim.max_speed_mps
        o.set_value(self.p_max_speed_sq, BIG if speed is None or speed > 1e10 else speed**2)
        if self.p_keep_in is not None:
            assert lim.keep_in is not None and len(lim.keep_in) == self.keep_in_planes
            o.set_value(self.p_keep_in, np.asarray(lim.keep_in, float))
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
            guard = fatrop_guard() if options.solver == "fatrop" else None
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


def nominal_shaft_power_w(actuators: ActuatorSet) -> float:
    """The propellers' shaft power at their nominal operating points (W); 0 for none."""
    propellers = getattr(actuators, "propellers", ())
    return float(
        sum(float(p.shaft_power(p.nominal_rad_s, p.nominal_speed_mps)) for p in propellers)
    )


def _power_function(actuators: ActuatorSet) -> ca.Function | None:
    """Physical actuators with a propeller: their shaft power over its nominal value, as
    a function of ``(xi, sigma)``; ``None`` otherwise (the energy is then ``|w|^2``)."""
    nominal = nominal_shaft_power_w(actuators)
    if not actuators.is_physical or nominal <= 0.0:
        return None
    xi = ca.SX.sym("xi", 6)
    sigma = ca.SX.sym("sigma", actuators.size)
    power = actuators.shaft_power(xi, sigma) / nominal  # type: ignore[attr-defined]
    return ca.Function("shaft_power", [xi, sigma], [power])


def _short(message: str) -> str:
    last = [line for line in message.strip().splitlines() if line.strip()]
    return last[-1][:200] if last else "error"


__all__ = ["GOAL_ROW_NAMES", "CollocationNLP", "RawSolution"]
