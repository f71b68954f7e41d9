"""The full forced dynamics of a submerged rigid body, written once as a ``casadi.Function``.

State ``x = (b, q, xi)`` (13 numbers): position ``b`` (m, NED), attitude
quaternion ``q = (w, x, y, z)`` (body to NED) and body velocity ``xi = (nu,
Omega)`` relative to the water (m/s, rad/s, body frame).  Controls ``sigma``
(m numbers, one per input field, in the actuators' units).  An optional
constant current ``c`` (m/s, NED).

Equations (paper eqs. 18-21 in the form of eq. 17):

    b'  = R(q) nu + c
    q'  = 1/2 q (x) (0, Omega) + k_q (1 - |q|^2) q
    G xi' = ad_xi^T G xi - D xi|xi| + f_restoring(R) + G Y sigma

and for a physical vehicle and physical actuators (``models.remus100``,
``models.physical_actuators``) the cross drag ``-C (xi|xi|)``, the bilinear forces
``lift[i, j, k] xi_j xi_k`` and an actuator force ``F(xi, sigma)`` in place of
``G Y sigma``.  The contract stays ``auv_dynamics(x[13], sigma[m], current_ned[3])``.

A constant, uniform current is a Galilean change of frame: in the frame that
drifts with the water the body obeys the still-water equations exactly, so the
velocity relative to the water obeys them, and the current only adds ``c`` to
``b'``.  The term ``k_q (1 - |q|^2) q`` vanishes on unit quaternions and pulls
numerical drift back to the unit sphere.

The same function serves the simulators and the OCP, which calls it symbolically:
:func:`simulate` integrates any control ``sigma(t)`` (a Python callable) with scipy's
DOP853; :func:`simulate_piecewise_polynomial` integrates the planner's piecewise
polynomial controls with CVODES inside casadi, the function and the controls
compiled together (about fifty times faster, which is what makes the planner's
simulation check cheap).
"""

from __future__ import annotations

import re
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from models.actuators import ActuatorSet
from models.lru import LRU
from models.se3 import quaternion_to_rotation, se3_from_parts
from models.vehicle import Vehicle

Array = NDArray[np.float64]

STATE_SIZE = 13
QUATERNION_STABILISATION_PER_S = 1.0


def quaternion_rotation_casadi(q: ca.SX | ca.MX) -> ca.SX | ca.MX:
    """Rotation matrix of a unit quaternion ``(w, x, y, z)``, symbolically."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        ca.horzcat(2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        ca.horzcat(2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def _quaternion_rate(q: ca.SX, omega: ca.SX) -> ca.SX:
    """``1/2 q (x) (0, omega)``."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    p, r1, r2 = omega[0], omega[1], omega[2]
    return 0.5 * ca.vertcat(
        -x * p - y * r1 - z * r2,
        w * p + y * r2 - z * r1,
        w * r1 - x * r2 + z * p,
        w * r2 + x * r1 - y * p,
    )


def build_dynamics_function(vehicle: Vehicle, actuators: ActuatorSet) -> ca.Function:
    """``auv_dynamics(x[13], sigma[m], current_ned[3]) -> xdot[13]`` for this vehicle and
    actuator set (their numbers are constants of the function)."""
    m = actuators.size
    x = ca.SX.sym("x", STATE_SIZE)
    sigma = ca.SX.sym("sigma", m)
    current = ca.SX.sym("current_ned", 3)
    q = x[3:7]
    xi = x[7:13]
    nu, omega = xi[0:3], xi[3:6]
    R = quaternion_rotation_casadi(q)

    G = ca.DM(vehicle.metric)
    Ginv = ca.DM(vehicle.metric_inverse)
    Y = ca.DM(actuators.fields)
    momentum = G @ xi
    mu_n, mu_o = momentum[0:3], momentum[3:6]
    ad_t = ca.vertcat(-ca.cross(omega, mu_n), -ca.cross(nu, mu_n) - ca.cross(omega, mu_o))
    drag = -ca.DM(vehicle.drag) * xi * ca.fabs(xi)
    k = R[2, :].T  # R^T e3: gravity direction in the body frame
    lever = ca.DM(vehicle.weight_n * vehicle.cg_m - vehicle.buoyancy_n * vehicle.cb_m)
    restoring = ca.vertcat((vehicle.weight_n - vehicle.buoyancy_n) * k, ca.cross(lever, k))

    forces = ad_t + drag + restoring
    if vehicle.has_lift:  # a physical model: cross drag and forces bilinear in xi
        forces = forces - ca.DM(vehicle.drag_coupling) @ (xi * ca.fabs(xi))
        lift = vehicle.lift
        forces = forces + ca.vertcat(*[ca.bilin(ca.DM(lift[i]), xi, xi) for i in range(6)])

    b_dot = R @ nu + current
    q_dot = _quaternion_rate(q, omega) + QUATERNION_STABILISATION_PER_S * (1 - ca.dot(q, q)) * q
    wrench = actuators.state_wrench(xi, sigma)
    if wrench is None:  # constant input fields: the paper's G Y sigma
        xi_dot = Ginv @ forces + Y @ sigma
    else:  # physical actuators: a force that depends on the state
        xi_dot = Ginv @ (forces + wrench)
    return ca.Function(
        "auv_dynamics",
        [x, sigma, current],
        [ca.vertcat(b_dot, q_dot, xi_dot)],
        ["x", "sigma", "current_ned"],
        ["xdot"],
    )


_FUNCTIONS_CACHED = 64
_FUNCTIONS: LRU[bytes, ca.Function] = LRU(_FUNCTIONS_CACHED)


def _content_key(vehicle: Vehicle, actuators: ActuatorSet) -> bytes:
    """The numbers the dynamics function bakes in, as bytes (a cache key)."""
    v = vehicle
    arrays = [v.metric, v.drag, [v.weight_n, v.buoyancy_n], v.cg_m, v.cb_m, actuators.fields]
    if v.has_lift:
        arrays += [v.drag_coupling, v.lift]
    key = b"".join(np.asarray(a, dtype=float).tobytes() for a in arrays)
    return key + (actuators.content_key() if actuators.is_physical else b"")


# casadi's symbolic construction (SX graphs, maps, integrators) is not thread-safe: two
# threads of the service building at once aborted the process.  Every cached builder
# holds this lock while it looks up and builds; evaluations need no lock.
CASADI_BUILD_LOCK = threading.RLock()


def _cached_dynamics_function(vehicle: Vehicle, actuators: ActuatorSet) -> ca.Function:
    """:func:`build_dynamics_function`, cached on the numbers it bakes in (building it
    takes milliseconds; every request of the service brings new but equal objects)."""
    key = _content_key(vehicle, actuators)
    with CASADI_BUILD_LOCK:
        return _FUNCTIONS.get_or_build(key, lambda: build_dynamics_function(vehicle, actuators))


@dataclass(frozen=True, eq=False)
class DynamicsModel:
    """A vehicle with an actuator set and its dynamics function."""

    vehicle: Vehicle
    actuators: ActuatorSet

    @property
    def function(self) -> ca.Function:
        """The dynamics ``casadi.Function``, looked up once per model.

        Not a ``functools.cached_property``: on Python 3.11 that holds one lock for
        every instance of the class while it computes, and the lookup takes
        :data:`CASADI_BUILD_LOCK`, so a thread building a closed loop (holding the
        build lock, asking a model for its function) and a thread asking another model
        (holding the property's lock, waiting for the build lock) deadlocked
        (tests/tracking/test_closed_loop.py, plans in threads).  Two threads that miss
        here at once get the same function from the cache."""
        function = self.__dict__.get("_function")
        if function is None:
            function = _cached_dynamics_function(self.vehicle, self.actuators)
            object.__setattr__(self, "_function", function)  # frozen: a memo, not state
        return function

    @property
    def content_key(self) -> bytes:
        """The numbers the dynamics function bakes in, as bytes: equal for equal
        dynamics (a cache key for what is solved on them)."""
        return _content_key(self.vehicle, self.actuators)

    def state_derivative(
        self, x: ArrayLike, sigma: ArrayLike, current_ned: ArrayLike = (0.0, 0.0, 0.0)
    ) -> Array:
        return np.asarray(self.function(x, sigma, current_ned)).reshape(-1)

    def evaluator(self) -> Callable[[Array, Array, Array], Array]:
        """A fast numerical ``xdot(x, sigma, current)`` of :attr:`function` for integrators.

        It evaluates the same casadi Function through its zero-copy buffer interface
        (about a microsecond a call instead of tens for a call with numpy arguments).
        Each evaluator owns its buffers: make one per thread."""
        buffer, trigger = self.function.buffer()
        x_in = np.zeros(STATE_SIZE)
        sigma_in = np.zeros(self.actuators.size)
        current_in = np.zeros(3)
        out = np.zeros(STATE_SIZE)
        for k, array in enumerate((x_in, sigma_in, current_in)):
            buffer.set_arg(k, array.data)  # a memoryview of the array, no copy
        buffer.set_res(0, out.data)

        def evaluate(x: Array, sigma: Array, current: Array) -> Array:
            x_in[:] = x
            sigma_in[:] = sigma
            current_in[:] = current
            trigger()
            return out.copy()

        # the closure keeps the buffer alive as long as it lives
        evaluate.buffer = buffer  # type: ignore[attr-defined]
        return evaluate


def rest_state(position: ArrayLike, quaternion: ArrayLike) -> Array:
    """State at rest (relative to the water) at a pose."""
    return np.concatenate([np.asarray(position, float), np.asarray(quaternion, float), np.zeros(6)])


def state_pose(x: ArrayLike) -> Array:
    """4x4 configuration of a state (the quaternion normalised)."""
    s = np.asarray(x, dtype=float)
    q = s[3:7] / np.linalg.norm(s[3:7])
    return se3_from_parts(quaternion_to_rotation(q), s[0:3])


@dataclass(frozen=True)
class SimulationResult:
    """Simulated states ``x[k]`` (13 each, quaternion normalised) at times ``t_s[k]``."""

    t_s: Array
    states: Array
    success: bool
    message: str


def simulate(
    model: DynamicsModel,
    x0: ArrayLike,
    control: Callable[[float], ArrayLike],
    t_eval: ArrayLike,
    *,
    breakpoints: Sequence[float] = (),
    current_ned: ArrayLike = (0.0, 0.0, 0.0),
    rtol: float = 1e-10,
    atol: float = 1e-10,
) -> SimulationResult:
    """Integrate the dynamics from ``x0`` under ``control(t)`` (DOP853).

    ``t_eval`` is increasing and starts at the initial time.  ``breakpoints`` are times
    where the control may lose smoothness (segment ends): the integration restarts
    there so that no step straddles a kink.  Tolerances are those of ``solve_ivp``.
    """
    f = model.evaluator()
    c = np.asarray(current_ned, dtype=float)
    times = np.asarray(t_eval, dtype=float)
    t0, t1 = float(times[0]), float(times[-1])
    cuts = sorted({t0, t1, *(float(b) for b in breakpoints if t0 < b < t1)})

    def rhs(t: float, x: Array) -> Array:
        return f(x, np.asarray(control(t), dtype=float), c)

    states = np.empty((times.size, STATE_SIZE))
    x = np.asarray(x0, dtype=float).copy()
    ok, message = True, "ok"
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        mask = (times >= a) & (times <= b)
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=rtol, atol=atol, dense_output=True)
        if not sol.success:
            ok, message = False, str(sol.message)
            states[times >= a] = np.nan
            break
        states[mask] = sol.sol(times[mask]).T
        x = sol.y[:, -1]
    q = states[:, 3:7]
    states[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return SimulationResult(t_s=times, states=states, success=ok, message=message)


# --- piecewise-polynomial controls, integrated by CVODES -----------------------------

POINTS_PER_SEGMENT = 64  # output points per segment of simulate_piecewise_polynomial
# CVODES steps allowed between two output points: a stable plan takes tens; more means
# the state is blowing up, and the check should say so rather than grind on
MAX_STEPS = 5_000


@dataclass(frozen=True)
class IntegrationOptions:
    """How :func:`simulate_piecewise_polynomial` integrates and what it returns.

    Attributes
    ----------
    rtol, atol : float
        CVODES's relative and absolute tolerances (``atol`` in the state's own units:
        m, quaternion, m/s, rad/s).
    points_per_segment : int
        Output states per segment, evenly spaced in time, its end included (1: the
        segments' ends only).
    """

    rtol: float = 1e-10
    atol: float = 1e-10
    points_per_segment: int = POINTS_PER_SEGMENT


class SerialIntegrator:
    """A casadi integrator that one thread at a time evaluates.

    Unlike an ``SXFunction``, a casadi integrator is not safe to evaluate from two
    threads at once: its sundials memory is shared, and four threads calling one
    CVODES integrator corrupted the heap (``munmap_chunk(): invalid pointer``) or
    crashed the process.  The caches hand one integrator to every thread of a
    process (the service plans in threads), so each call holds this integrator's
    lock; different integrators still run in parallel."""

    def __init__(self, function: ca.Function, *, compiled: bool = False) -> None:
        self.function = function
        self.compiled = compiled  # its right-hand side is compiled C (tracking.compiled_rhs)
        self._lock = threading.Lock()

    def __call__(self, **arguments: object) -> dict[str, ca.DM]:
        with self._lock:
            return self.function(**arguments)  # type: ignore[no-any-return]

    def stats(self) -> dict[str, object]:
        with self._lock:
            return self.function.stats()  # type: ignore[no-any-return]


# shared by the threads of a process (the LRU holds its own lock)
_INTEGRATORS: LRU[tuple[object, ...], SerialIntegrator] = LRU(_FUNCTIONS_CACHED)


@dataclass(frozen=True)
class GravityFeedforward:
    """An input term ``gain @ k(t)`` added to the piecewise-polynomial controls of
    :func:`simulate_piecewise_polynomial`: ``k(t) = R_ref(t)^T e3``, the direction of
    gravity in the body frame of a reference that turns, on segment ``j``, as
    ``R_ref = R_j exp(f(tau) [omega_j]x)`` (``tau = t' / T_j``, ``f`` the time scaling
    with ascending coefficients ``scaling``).  Then ``k = exp(-f omega_j) k_j`` with
    ``k_j = R_j^T e3`` (``start_directions``), by Rodrigues' formula.  A kinematic
    plan's compensation of the restoring forces has this form
    (:mod:`planning.restoring`): ``gain`` is ``(m, 3)``, in the actuators' units."""

    gain: Array
    start_directions: tuple[Array, ...]
    rotations: tuple[Array, ...]
    scaling: Array

    def parameters(self, segment: int) -> Array:
        """The integrator's parameters for ``segment``: ``vec(gain)`` (column-major),
        ``k_j - b``, ``a_hat x k_j``, ``b = a_hat (a_hat . k_j)``, the angle
        ``|omega_j|`` and the scaling's coefficients padded to six."""
        k0 = np.asarray(self.start_directions[segment], dtype=float).reshape(3)
        omega = np.asarray(self.rotations[segment], dtype=float).reshape(3)
        angle = float(np.linalg.norm(omega))
        axis = omega / angle if angle > 0.0 else np.array([0.0, 0.0, 1.0])
        along = axis * float(axis @ k0)
        f = np.zeros(GRAVITY_SCALING_TERMS)
        f[: len(self.scaling)] = self.scaling
        gain = np.asarray(self.gain, dtype=float)
        return np.concatenate(
            [gain.T.reshape(-1), k0 - along, np.cross(axis, k0), along, [angle], f]
        )


GRAVITY_SCALING_TERMS = 6  # a quintic time scaling at most


def _segment_integrator(
    model: DynamicsModel,
    degree: int,
    rtol: float,
    atol: float,
    points: int,
    gravity: bool = False,
) -> SerialIntegrator:
    """CVODES over one segment in normalised time ``tau = t' / T`` (``t'`` the local
    time, s), outputs at ``tau = 1/points, ..., 1``: ``dx/dtau = T f(x, C p(T tau), c)``
    with ``p(t') = (1, t', ..., t'^degree)``, parameters ``(T, vec(C), c)``; with
    ``gravity`` the controls add ``M k(tau)`` of :class:`GravityFeedforward`, its
    parameters after those.

    Adams with functional iteration (the dynamics are not stiff); the normalised time
    makes one integrator serve every segment of every duration, so it is built once
    per dynamics function, degree and tolerances (about 2 ms) and cached."""
    key = (_content_key(model.vehicle, model.actuators), degree, rtol, atol, points, gravity)
    with CASADI_BUILD_LOCK:
        return _build_segment_integrator(model, key, degree, rtol, atol, points, gravity)


def _build_segment_integrator(
    model: DynamicsModel,
    key: tuple[object, ...],
    degree: int,
    rtol: float,
    atol: float,
    points: int,
    gravity: bool,
) -> SerialIntegrator:
    integrator = _INTEGRATORS.get(key)
    if integrator is not None:
        return integrator
    m = model.actuators.size
    x = ca.SX.sym("x", STATE_SIZE)
    tau = ca.SX.sym("tau")
    duration = ca.SX.sym("T")
    coefficients = ca.SX.sym("C", m, degree + 1)
    current = ca.SX.sym("current", 3)
    local = duration * tau
    powers = ca.vertcat(*[local**k for k in range(degree + 1)])
    sigma = coefficients @ powers
    parameters = [duration, ca.vec(coefficients), current]
    if gravity:
        gain = ca.SX.sym("M", m, 3)
        across, normal, along = ca.SX.sym("k_across", 3), ca.SX.sym("n", 3), ca.SX.sym("b", 3)
        angle = ca.SX.sym("angle")
        f = ca.SX.sym("f", GRAVITY_SCALING_TERMS)
        turned = angle * ca.dot(f, ca.vertcat(*[tau**k for k in range(GRAVITY_SCALING_TERMS)]))
        k = across * ca.cos(turned) - normal * ca.sin(turned) + along
        sigma = sigma + gain @ k
        parameters += [ca.vec(gain), across, normal, along, angle, f]
    ode = duration * model.function(x, sigma, current)
    dae = {"x": x, "t": tau, "p": ca.vertcat(*parameters), "ode": ode}
    options = {
        "abstol": atol,
        "reltol": rtol,
        "linear_multistep_method": "adams",
        "nonlinear_solver_iteration": "functional",
        "max_num_steps": MAX_STEPS,
        # a failed run is a result (SimulationResult.message names the CVODES flag);
        # SUNDIALS would also print it to stderr
        "disable_internal_warnings": True,
    }
    grid = np.arange(1, points + 1) / points
    integrator = SerialIntegrator(ca.integrator("plan_segment", "cvodes", dae, 0.0, grid, options))
    _INTEGRATORS.put(key, integrator)
    return integrator


def simulate_piecewise_polynomial(
    model: DynamicsModel,
    x0: ArrayLike,
    breakpoints: ArrayLike,
    coefficients: Sequence[ArrayLike],
    *,
    current_ned: ArrayLike = (0.0, 0.0, 0.0),
    gravity: GravityFeedforward | None = None,
    options: IntegrationOptions | None = None,
) -> SimulationResult:
    """Integrate the dynamics from ``x0`` under piecewise-polynomial controls: on
    ``[breakpoints[k], breakpoints[k+1]]`` (s) control ``a`` (in its actuator's units) is
    ``sum_j coefficients[k][a, j] (t - breakpoints[k])^j`` (the form of
    ``planning.controls.PiecewisePolynomial``), plus ``gravity``'s term where given
    (one set of its parameters per segment), with a constant current ``current_ned``
    (m/s, NED).  ``options`` (:class:`IntegrationOptions`) sets the tolerances and the
    output points; ``None``: its defaults.

    CVODES (sundials, as casadi ships it) integrates each segment in compiled code, about
    fifty times faster than :func:`simulate` with its Python right-hand side, and
    restarts at every breakpoint (where the controls may kink).  The states come at
    ``breakpoints[0]`` and at ``points_per_segment`` evenly spaced times in each segment
    (its end included)."""
    options = options or IntegrationOptions()
    points_per_segment = options.points_per_segment
    breaks = np.asarray(breakpoints, dtype=float)
    c = np.asarray(current_ned, dtype=float).reshape(3)
    x = np.asarray(x0, dtype=float).reshape(STATE_SIZE).copy()
    times = [breaks[:1]]
    states = [x[None, :]]
    ok, message = True, "ok"
    for k, block in enumerate(coefficients):
        C = np.asarray(block, dtype=float).reshape(model.actuators.size, -1)
        T = float(breaks[k + 1] - breaks[k])
        if T <= 0.0:
            continue
        grid = breaks[k] + T * np.arange(1, points_per_segment + 1) / points_per_segment
        integrator = _segment_integrator(
            model,
            C.shape[1] - 1,
            options.rtol,
            options.atol,
            points_per_segment,
            gravity is not None,
        )
        p = np.concatenate([[T], C.T.reshape(-1), c])
        if gravity is not None:
            p = np.concatenate([p, gravity.parameters(k)])
        try:
            out = integrator(x0=x, p=p)["xf"]
        except RuntimeError as error:  # CVODES gave up (a blow-up, too many steps)
            # casadi's message is a stack of source locations; keep the sundials flag
            flag = re.search(r'CVode returned "([^"]+)"', str(error))
            why = flag.group(1) if flag else str(error).splitlines()[-1]
            ok, message = False, f"CVODES failed in segment {k} ({why})"
            times.append(grid)
            states.append(np.full((grid.size, STATE_SIZE), np.nan))
            break
        block_states = np.asarray(out).T
        times.append(grid)
        states.append(block_states)
        x = block_states[-1].copy()
    t_all = np.concatenate(times)
    x_all = np.vstack(states)
    q = x_all[:, 3:7]
    x_all[:, 3:7] = q / np.linalg.norm(q, axis=1, keepdims=True)
    return SimulationResult(t_s=t_all, states=x_all, success=ok, message=message)
