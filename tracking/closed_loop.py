"""The closed loop simulated as a client flies it: CVODES on the full dynamics with the
feedback ``u = clip(u_r - K_k e, -max_controls, max_controls)`` evaluated continuously.

On the ``k``-th interval ``[t_k, t_k+1]`` of the reference's samples the reference
state and feedforward are the linear interpolations of samples ``k`` and ``k+1``
(quaternion normalised), and ``K_k`` holds: exactly the law of
:class:`tracking.lqr.TrackingController`.  One CVODES integrator over the grid of
sample and gain times takes each interval's data (its sample interval's end points, the
gain) as casadi's piecewise-constant integrator input, so the whole run is one call
into compiled code.  At every grid time, where the gain or the interpolation's slope
changes, casadi stops CVODES exactly there (``CVodeSetStopTime``) and goes on with its
history; it does not re-initialise it.  The step the right-hand side takes there then
fails CVODES's error test or cuts its order: that, not the stop, is what the grid
costs (on a toy oscillator with 200 intervals, ``bench/bench_flight_cost.py``: 176
steps with no change, 263 with a stop but the same right-hand side, 956 with a jump of
1e-6 in it at every interval, and 2200 if CVODES were re-initialised at each one).
The verification's cases fly the same law on several plants; :func:`simulate_flights`
integrates them together, one state per plant stacked in one CVODES run, which shares
the stops and the calls.

Tried and not kept: feeding the reference and the gains to the right-hand side as
tables (casadi's parametric linear interpolants in an ``MX`` function), so that CVODES
would not stop at the samples.  The kinks at the samples still cut its order and
its steps (1316 steps against 1729 for the schema's straight plan, at rtol 1e-8), and
each call cost more, so a flight took as long (19.9 against 19.4 ms).

The states come at the sample times; deviations, control peaks and saturation are
measured there.
"""

from __future__ import annotations

import re
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.dynamics import (
    CASADI_BUILD_LOCK,
    STATE_SIZE,
    DynamicsModel,
    SerialIntegrator,
    _content_key,
)
from tracking.compiled_rhs import compiled_dae
from tracking.errors import ERROR_SIZE, error_state_casadi
from tracking.lqr import TrackingController
from tracking.uncertainty import PERTURBATION_SIZE

Array = NDArray[np.float64]

_DAES: OrderedDict[tuple[object, ...], dict[str, ca.SX]] = OrderedDict()
_RUNS: OrderedDict[tuple[object, ...], SerialIntegrator] = OrderedDict()
_CACHED = 32
# CVODES steps allowed per interval: a tracked run takes a handful; more means the
# closed loop is blowing up, and the run should say so rather than grind on
MAX_STEPS = 2_000


def _closed_loop_dae(
    models: tuple[DynamicsModel, ...], perturbed: tuple[bool, ...] | None = None
) -> dict[str, ca.SX]:
    """The closed loop's right-hand side for one or more plants flown with the same
    law, as casadi's DAE dictionary (``t``, ``x``, ``u``, ``p``, ``ode``): ``x`` stacks
    one state (13) per plant, ``u`` holds the interval's data (see
    :func:`_run_function`) and ``p = (max_controls[m], current_ned[3] per plant, a
    model error's parameters per perturbed plant)``: a plant marked in ``perturbed``
    flies another metric and drag given as numbers (:func:`_perturbed_rate`), so that
    one graph, and one compiled library, serves every model of the uncertainty box.
    The reference's interpolation is shared; each plant has its own error, command and
    dynamics.  The graph is cached on the plants' numbers (building it takes
    milliseconds); each integrator makes its own function from it (or its own handle
    on the compiled library), so that no two integrators share a function object."""
    flags = perturbed or (False,) * len(models)
    key = (*(_content_key(mo.vehicle, mo.actuators) for mo in models), flags)
    with CASADI_BUILD_LOCK:
        dae = _DAES.get(key)
        if dae is not None:
            _DAES.move_to_end(key)
            return dae
        dae = _build_dae(models, flags)
        _DAES[key] = dae
        if len(_DAES) > _CACHED:
            _DAES.popitem(last=False)
        return dae


def _perturbed_rate(model: DynamicsModel, x: ca.SX, u: ca.SX, rate: ca.SX, w: ca.SX) -> ca.SX:
    """The state's rate under another metric ``G'`` and quadratic drag, from the nominal
    rate ``rate`` of ``model`` at ``(x, u)`` and the parameters ``w`` of
    :func:`tracking.uncertainty.perturbation` (``inv(G')``, ``dG = G' - G`` and the
    drag matrices' change ``dD``).  The nominal ``G xi'`` is the forces (Kirchhoff's,
    drag, restoring, a physical actuator's state-dependent wrench) plus, for constant
    input fields, ``G Y u``; the forces depend on the metric through the momentum only,
    linearly, so ``G' xi'' = G xi' + ad*_xi(dG xi) - dD (xi|xi|)`` with the input
    acceleration ``Y u`` of constant fields held (the input fields are accelerations per
    unit of control: :func:`tracking.verification.perturbed_vehicle`'s model error)."""
    g_inv = ca.reshape(w[0:36], 6, 6)
    d_metric = ca.reshape(w[36:72], 6, 6)
    d_drag = ca.reshape(w[72:108], 6, 6)
    xi = x[7:13]
    nu, omega = xi[0:3], xi[3:6]
    G = ca.DM(model.vehicle.metric)
    constant_fields = model.actuators.state_wrench(xi, u) is None
    accel = ca.DM(model.actuators.fields) @ u if constant_fields else ca.SX.zeros(6)
    mu = d_metric @ xi
    mu_n, mu_o = mu[0:3], mu[3:6]
    ad_t = ca.vertcat(-ca.cross(omega, mu_n), -ca.cross(nu, mu_n) - ca.cross(omega, mu_o))
    forces = G @ (rate[7:13] - accel) + ad_t - d_drag @ (xi * ca.fabs(xi))
    return ca.vertcat(rate[0:7], g_inv @ forces + accel)


def _build_dae(models: tuple[DynamicsModel, ...], perturbed: tuple[bool, ...]) -> dict[str, ca.SX]:
    n = len(models)
    m = models[0].actuators.size
    x = ca.SX.sym("x", STATE_SIZE * n)
    t = ca.SX.sym("t")
    tk = ca.SX.sym("t_k")
    h = ca.SX.sym("h")
    xa = ca.SX.sym("x_k", STATE_SIZE)
    xb = ca.SX.sym("x_k1", STATE_SIZE)
    ua = ca.SX.sym("u_k", m)
    ub = ca.SX.sym("u_k1", m)
    gain = ca.SX.sym("K", m, ERROR_SIZE)
    bound = ca.SX.sym("max_controls", m)
    current = ca.SX.sym("current_ned", 3 * n)
    tau = (t - tk) / h
    x_ref = (1 - tau) * xa + tau * xb
    u_ref = (1 - tau) * ua + tau * ub
    rates = []
    errors = []
    for i, model in enumerate(models):
        xi = x[STATE_SIZE * i : STATE_SIZE * (i + 1)]
        u = ca.fmin(ca.fmax(u_ref - gain @ error_state_casadi(xi, x_ref), -bound), bound)
        rate = model.function(xi, u, current[3 * i : 3 * (i + 1)])
        if perturbed[i]:
            w = ca.SX.sym(f"model_error_{i}", PERTURBATION_SIZE)
            errors.append(w)
            rate = _perturbed_rate(model, xi, u, rate, w)
        rates.append(rate)
    return {
        "t": t,
        "x": x,
        "p": ca.vertcat(bound, current, *errors),
        "u": ca.vertcat(tk, h, xa, xb, ua, ub, ca.vec(gain)),
        "ode": ca.vertcat(*rates),
    }


def compile_right_hand_side(models: tuple[DynamicsModel, ...]) -> bool:
    """Compile the closed loop's right-hand side for these plants now (flown together,
    in this order), rather than in the background on first use: whether the compiled
    function is ready (``False`` without a compiler; see :mod:`tracking.compiled_rhs`)."""
    key = tuple(_content_key(mo.vehicle, mo.actuators) for mo in models)
    with CASADI_BUILD_LOCK:
        graph = _closed_loop_dae(models)
    return compiled_dae(key, graph, wait=True) is not None


def _run_function(
    models: tuple[DynamicsModel, ...],
    perturbed: tuple[bool, ...],
    times: tuple[float, ...],
    rtol: float,
    atol: float,
) -> SerialIntegrator:
    """CVODES over the whole reference: ``x0`` (one state per plant, stacked) and the
    per-interval inputs ``U`` (one column per interval ``k``: ``(t_k, h_k, x_k[13],
    x_k1[13], u_k[m], u_k1[m], vec(K_k)[12 m])``, piecewise constant, which is
    casadi's ``u`` input of an integrator) and ``p = (max_controls[m], current_ned[3]
    per plant, the model errors of the ``perturbed`` plants)``; states at the grid
    times.  The integrator stops at every grid time
    (the gain and the interpolation kink there) without leaving compiled code."""
    plants = (*(_content_key(mo.vehicle, mo.actuators) for mo in models), perturbed)
    key = (plants, times, rtol, atol)
    with CASADI_BUILD_LOCK:
        run = _RUNS.get(key)
        # the compiled right-hand side where it is built (the same numbers, faster:
        # tracking.compiled_rhs), casadi's virtual machine on the graph meanwhile; an
        # integrator built on the VM is built again once the compiled one is ready
        if run is not None and run.compiled:
            _RUNS.move_to_end(key)
            return run
        graph = _closed_loop_dae(models, perturbed)
        compiled = compiled_dae(plants, graph)
        if run is not None and compiled is None:
            _RUNS.move_to_end(key)
            return run
        options = {
            "abstol": atol,
            "reltol": rtol,
            "linear_multistep_method": "adams",
            "nonlinear_solver_iteration": "functional",
            "max_num_steps": MAX_STEPS,
            # a flight that blows up is a result (its case's message names the CVODES
            # flag); SUNDIALS would also print it to stderr, into the CLI's output and
            # the service's log
            "disable_internal_warnings": True,
        }
        dae = graph if compiled is None else compiled
        run = SerialIntegrator(
            ca.integrator("closed_loop", "cvodes", dae, times[0], list(times[1:]), options),
            compiled=compiled is not None,
        )
        _RUNS[key] = run
        _RUNS.move_to_end(key)
        if len(_RUNS) > _CACHED:
            _RUNS.popitem(last=False)
        return run


@dataclass(frozen=True)
class ClosedLoopRun:
    """States ``(N, 13)`` at the reference's sample times ``t_s`` (quaternions
    normalised), or ``success`` False with the integrator's reason."""

    t_s: Array
    states: Array
    success: bool
    message: str


@dataclass(frozen=True)
class Flight:
    """One closed-loop run to make: the plant flown (``model``, possibly not the one
    the law was designed on), its start state and the current (m/s, NED);
    ``perturbation``: ``model`` flown with another metric and drag
    (:func:`tracking.uncertainty.perturbation`, a model of the uncertainty box) through
    the parameters of one right-hand side, not a plant of its own."""

    model: DynamicsModel
    x0: Array
    current_ned: Array
    perturbation: Array | None = None


def simulate_closed_loop(
    model: DynamicsModel,
    controller: TrackingController,
    x0: ArrayLike,
    *,
    current_ned: ArrayLike = (0.0, 0.0, 0.0),
    rtol: float = 1e-9,
    atol: float = 1e-9,
) -> ClosedLoopRun:
    """Fly ``controller`` on ``model`` (which may differ from the model it was designed
    on: a model error) from ``x0``, in a constant current (m/s, NED)."""
    flight = Flight(
        model,
        np.asarray(x0, dtype=float).reshape(STATE_SIZE),
        np.asarray(current_ned, dtype=float).reshape(3),
    )
    return _fly(controller, (flight,), rtol, atol)[0]


def simulate_flights(
    controller: TrackingController,
    flights: Sequence[Flight],
    *,
    rtol: float = 1e-9,
    atol: float = 1e-9,
) -> list[ClosedLoopRun]:
    """Fly ``controller`` on each of ``flights`` (the verification's cases).

    They are integrated together, as one CVODES run of the stacked states: the
    integrator's cost is mostly its steps at the grid times and its calls into the
    right-hand side, and the flights share both (the four flights of the schema's
    straight plan on casadi's VM: 49 ms together against 69 ms one by one).
    CVODES controls the root-mean-square of the local error over all the states, so
    the tolerances are divided by ``sqrt(len(flights))``: one flight's share of the
    error is then held to what it would be alone.  If the joint run fails (one flight
    blowing up stops all of them), each flight is flown alone, so that each reports
    its own outcome."""
    flights = tuple(flights)
    if not flights:
        return []
    if len(flights) == 1:
        return _fly(controller, flights, rtol, atol)
    scale = 1.0 / np.sqrt(len(flights))
    runs = _fly(controller, flights, rtol * scale, atol * scale)
    if all(run.success for run in runs):
        return runs
    return [_fly(controller, (flight,), rtol, atol)[0] for flight in flights]


def _fly(
    controller: TrackingController, flights: tuple[Flight, ...], rtol: float, atol: float
) -> list[ClosedLoopRun]:
    ref = controller.reference
    t = np.asarray(ref.t_s, dtype=float)
    n_flights = len(flights)
    x_start = np.concatenate([np.asarray(f.x0, dtype=float).reshape(STATE_SIZE) for f in flights])
    if len(t) < 2:
        return [
            ClosedLoopRun(t, x_start[STATE_SIZE * i : STATE_SIZE * (i + 1)][None, :], True, "ok")
            for i in range(n_flights)
        ]
    m = flights[0].model.actuators.size
    times, U, bounds = flight_grid(controller, m)
    currents = [np.asarray(f.current_ned, dtype=float).reshape(3) for f in flights]
    errors = [f.perturbation for f in flights if f.perturbation is not None]
    p = np.concatenate([bounds, *currents, *errors])
    models = tuple(f.model for f in flights)
    perturbed = tuple(f.perturbation is not None for f in flights)
    run = _run_function(models, perturbed, tuple(float(v) for v in times), rtol, atol)
    try:
        out = np.asarray(run(x0=x_start, p=p, u=U)["xf"]).T
    except RuntimeError as error:  # CVODES gave up (a blow-up, too many steps)
        flag = re.search(r'CVode returned "([^"]+)"', str(error))
        why = flag.group(1) if flag else str(error).splitlines()[-1]
        failed = ClosedLoopRun(t, np.full((len(t), STATE_SIZE), np.nan), False, f"CVODES: {why}")
        return [failed] * n_flights
    # the states at the sample times
    x_all = np.vstack([x_start[None, :], out])[np.searchsorted(times, t)]
    return [
        sampled_run(t, x_all[:, STATE_SIZE * i : STATE_SIZE * (i + 1)].copy())
        for i in range(n_flights)
    ]


def sampled_run(t: Array, states: Array) -> ClosedLoopRun:
    """The run of the states ``(N, 13)`` flown to the sample times ``t``: quaternions
    normalised (in place), or failed if a state is not finite."""
    norms = np.linalg.norm(states[:, 3:7], axis=1, keepdims=True)
    if not (np.all(np.isfinite(states)) and np.all(norms > 0.0)):
        return ClosedLoopRun(t, states, False, "the closed-loop state became non-finite")
    states[:, 3:7] /= norms
    return ClosedLoopRun(t, states, True, "ok")


def flight_grid(controller: TrackingController, m: int) -> tuple[Array, Array, Array]:
    """The hold intervals of ``controller``'s law (``m`` inputs) and their data: the
    grid ``times`` (:func:`flight_times`), the per-interval inputs ``U`` of all its
    intervals (:func:`interval_data`) and the bounds (``inf`` replaced by the largest
    float, which the clip leaves alone).  On each interval the law is one smooth
    function of ``(t, x)``."""
    times = flight_times(controller)
    U, bounds = interval_data(controller, times, m, 0, len(times) - 1)
    return times, U, bounds


def flight_times(controller: TrackingController) -> Array:
    """The grid of the law's hold intervals (s): the reference's sample times and the
    gain times within it."""
    t = np.asarray(controller.reference.t_s, dtype=float)
    return np.union1d(t, controller.t_s[(controller.t_s > t[0]) & (controller.t_s < t[-1])])


def interval_data(
    controller: TrackingController, times: Array, m: int, lo: int, hi: int
) -> tuple[Array, Array]:
    """The inputs ``U`` of the hold intervals ``lo`` to ``hi - 1`` of ``times``, one
    column per interval ``j``: ``(t_k, h_k, x_k[13], x_k1[13], u_k[m], u_k1[m],
    vec(K_j)[12 m])``, the containing sample interval's start and length (s), its end
    points and the gain that holds; and the bounds (``inf`` replaced by the largest
    float).  A range of them, so that a long flight need not hold all at once."""
    ref = controller.reference
    t = np.asarray(ref.t_s, dtype=float)
    starts = times[lo:hi]
    k = np.clip(np.searchsorted(t, starts, side="right") - 1, 0, len(t) - 2)
    g = controller.gain_index(starts)
    n = len(starts)
    controls = ref.controls
    K = np.asarray(controller.gains[g], dtype=float)  # (n, m, 12), column-major vec below
    bounds = np.where(
        np.isfinite(controller.max_controls), controller.max_controls, np.finfo(float).max
    )

    def states(rows: NDArray[np.intp]) -> Array:
        # the rows wanted only: Trajectory.states stacks every sample anew
        return np.hstack([ref.position[rows], ref.quaternion[rows], ref.velocity[rows]])

    U = np.concatenate(
        [
            t[None, k],
            (t[k + 1] - t[k])[None, :],
            states(k).T,
            states(k + 1).T,
            controls[k].T.reshape(m, n),
            controls[k + 1].T.reshape(m, n),
            K.transpose(0, 2, 1).reshape(n, ERROR_SIZE * m).T,
        ]
    )
    return U, np.asarray(bounds, dtype=float)
