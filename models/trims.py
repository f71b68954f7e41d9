"""Trims: the relative equilibria of the full dynamics of a vehicle with physical actuators.

A trim is an exact motion of the full model (:mod:`models.dynamics`) with constant
commands and a constant body velocity ``xi = (u, v, w, p, q, r)`` (body frame, m/s and
rad/s), whose attitude turns about the vertical at a constant rate ``psi'`` (rad/s,
positive to starboard: about NED down).  Roll ``phi`` and pitch ``theta`` stay constant,
so the gravity direction in the body frame, ``k = R^T e3``, and with it every force the
model holds (restoring, drag, lift, the actuators' state-dependent forces) stay
constant; the angular velocity is ``Omega = R^T (0, 0, psi')``.  The position then moves
on a helix about the vertical: its horizontal speed ``|(R nu)_NE|`` on a circle of radius
``|(R nu)_NE| / |psi'|``, its depth at the constant rate ``(R nu)_D`` (m/s, positive
down).  ``psi' = 0`` is a straight line; depth rate 0 is level.

The family (:func:`solve_trim`):

- level straight run: ``rpm``;
- steady level turn: ``rpm`` and the turn rate, or ``rpm`` and the rudder;
- straight climb or dive: ``rpm`` and the depth rate;
- helix: all three.

Unknowns ``z = (u, v, w, phi, theta, psi', free commands)``; equations the six velocity
rates (m/s^2, rad/s^2), the depth rate (m/s) and, where the turn is given by its rate,
that rate.  The propeller is held at the given rpm; a given rudder angle holds the
rudder.  Solved by scipy's least squares (Levenberg-Marquardt on the exact casadi
Jacobian; a trust region where there are more unknowns than equations), from the
straight level run by continuation along the request, and polished by Newton's
method, to ``1e-10`` in every equation.  A held rudder is reached through the turns at
given rates (:func:`_rudder_branch`: a small rudder holds up to three turns, the
outermost is kept).  Where there are more free commands than equations (thrusters
beside the fins), the least-squares step picks a solution near the straight run; where
there are fewer (no rudder and a given turn rate) a trim exists only where the
residual vanishes.  A set without commanded stern planes trims at the depth rate its
trim has, unless one is asked for.

A solution whose command lies beyond its bound is ``infeasible`` with the reason
(which command, its value, its bound); one that does not converge too.

Eigenvalues: of the linearised reduced dynamics, the eight states ``(phi, theta, xi)``
that the motion holds constant (heading and position are cyclic: the dynamics do not
change with them, so the linearisation is that of the full model in the frame that turns
with the trim).  ``1/s``; a positive real part is an instability.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from models.dynamics import CASADI_BUILD_LOCK, STATE_SIZE, DynamicsModel
from models.lru import LRU
from models.physical_actuators import (
    DEG_PER_RAD,
    RPM_PER_RAD_S,
    FinPair,
    PhysicalActuatorSet,
    Propeller,
    physical_actuator_set,
)
from models.se3 import euler_zyx_to_rotation, quaternion_to_rotation, rotation_to_quaternion
from models.vehicle import ModelError

Array = NDArray[np.float64]

RESIDUAL_TOLERANCE = 1e-10  # every equation, in its unit (m/s^2, rad/s^2, m/s, rad/s)
STRAIGHT_RATE_RAD_S = 1e-12  # a turn rate below this is a straight run (no radius)
CONTINUATION_STEPS = 8  # from the straight level run to the request, in equal steps


@dataclass(frozen=True)
class CommandMargin:
    """One command of a trim against its bound, in API units (rpm, deg, N).

    ``margin`` is ``bound - |value|`` (negative: beyond it); ``fraction`` is
    ``margin / bound`` (the share of the bound left, what ``control_margin`` asks for)."""

    name: str
    unit: str
    value: float
    bound: float
    given: bool  # a command of the request (the rpm, a given rudder), not solved for

    @property
    def margin(self) -> float:
        return self.bound - abs(self.value)

    @property
    def fraction(self) -> float:
        return self.margin / self.bound if math.isfinite(self.bound) else 1.0


@dataclass(frozen=True)
class TrimSolution:
    """A relative equilibrium (:mod:`models.trims`).

    Attributes
    ----------
    status
        ``"trimmed"`` or ``"infeasible"`` (``reason`` says why).
    state
        The full state (13) at the trim's start: at the origin, heading north (NED);
        any other position and heading is a trim too (:func:`placed`).
    controls
        The commands (SI: rad/s, rad, N), in the actuator set's order.
    turn_rate_rad_s
        ``psi'``, about NED down (positive to starboard).
    depth_rate_mps
        NED down velocity (positive: diving).
    residuals
        Each equation's residual at the solution (m/s^2, rad/s^2, m/s, rad/s).
    eigenvalues
        Of the linearised ``(phi, theta, xi)`` dynamics (1/s), largest real part first.
    margins
        Each command against its bound (API units).
    """

    status: str
    reason: str
    state: Array
    controls: Array
    turn_rate_rad_s: float
    depth_rate_mps: float
    residuals: Array
    eigenvalues: NDArray[np.complex128]
    margins: tuple[CommandMargin, ...]
    api_commands: Array = field(default_factory=lambda: np.zeros(0))

    @property
    def residual(self) -> float:
        return float(np.max(np.abs(self.residuals))) if self.residuals.size else 0.0

    @property
    def euler_rad(self) -> Array:
        """(roll, pitch, heading) at the start (rad; heading 0)."""
        return np.array([self.roll_rad, self.pitch_rad, 0.0])

    @property
    def roll_rad(self) -> float:
        q = self.state[3:7]
        return float(math.atan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] ** 2 + q[2] ** 2)))

    @property
    def pitch_rad(self) -> float:
        q = self.state[3:7]
        return float(math.asin(max(-1.0, min(1.0, 2 * (q[0] * q[2] - q[3] * q[1])))))

    @property
    def velocity_ned_mps(self) -> Array:
        """``R nu`` at the start (m/s, NED); it turns with the heading."""
        R = euler_zyx_to_rotation(self.roll_rad, self.pitch_rad, 0.0)
        return np.asarray(R @ self.state[7:10], dtype=float)

    @property
    def horizontal_speed_mps(self) -> float:
        return float(np.hypot(*self.velocity_ned_mps[:2]))

    @property
    def radius_m(self) -> float:
        """The horizontal circle's radius (m); ``inf`` on a straight run."""
        if abs(self.turn_rate_rad_s) < STRAIGHT_RATE_RAD_S:
            return math.inf
        return self.horizontal_speed_mps / abs(self.turn_rate_rad_s)

    @property
    def least_margin_fraction(self) -> float:
        """The smallest share of a bound left over the solved commands."""
        return min((m.fraction for m in self.margins if not m.given), default=1.0)

    def pose_at(self, t_s: float, start_heading_rad: float = 0.0) -> tuple[Array, float]:
        """Position (m, NED, from the start at the origin) and heading (rad) at ``t_s``
        of the exact motion: a helix about the vertical."""
        v = self.velocity_ned_mps
        rate = self.turn_rate_rad_s
        c, s = math.cos(start_heading_rad), math.sin(start_heading_rad)
        if abs(rate) < 1e-15:
            horizontal = np.array([v[0] * t_s, v[1] * t_s])
        else:  # integral of Rz(psi0 + rate t) v_NE dt
            a = rate * t_s
            horizontal = np.array(
                [
                    (v[0] * math.sin(a) + v[1] * (math.cos(a) - 1.0)) / rate,
                    (-v[0] * (math.cos(a) - 1.0) + v[1] * math.sin(a)) / rate,
                ]
            )
        north = c * horizontal[0] - s * horizontal[1]
        east = s * horizontal[0] + c * horizontal[1]
        return np.array([north, east, v[2] * t_s]), start_heading_rad + rate * t_s


def state_at(trim: TrimSolution, t_s: float, position_m: Array, heading_rad: float) -> Array:
    """The full state (13) at ``t_s`` of the trim's exact motion started at
    ``position_m`` (NED, m) and heading ``heading_rad``: where a maneuver that joins or
    leaves this trim starts or ends."""
    offset, heading = trim.pose_at(t_s, heading_rad)
    return placed(trim, np.asarray(position_m, dtype=float) + offset, heading)


def placed(trim: TrimSolution, position_m: Array, heading_rad: float) -> Array:
    """The trim's state at ``position_m`` (NED, m) and heading ``heading_rad``: a trim too
    (the dynamics do not change under translation and yaw without current)."""
    R = euler_zyx_to_rotation(trim.roll_rad, trim.pitch_rad, heading_rad)
    x = trim.state.copy()
    x[0:3] = position_m
    x[3:7] = rotation_to_quaternion(R)
    return x


def placed_velocity(x: Array) -> Array:
    """``R(q) nu`` of a state (m/s, NED)."""
    return np.asarray(quaternion_to_rotation(x[3:7]) @ x[7:10], dtype=float)


def _euler_rotation_casadi(roll: ca.SX, pitch: ca.SX) -> ca.SX:
    """``R = Ry(pitch) Rx(roll)`` (heading 0), body to NED."""
    cr, sr, cp, sp = ca.cos(roll), ca.sin(roll), ca.cos(pitch), ca.sin(pitch)
    return ca.vertcat(
        ca.horzcat(cp, sp * sr, sp * cr),
        ca.horzcat(0, cr, -sr),
        ca.horzcat(-sp, cp * sr, cp * cr),
    )


def _quaternion_casadi(roll: ca.SX, pitch: ca.SX) -> ca.SX:
    """The unit quaternion ``(w, x, y, z)`` of ``R = Ry(pitch) Rx(roll)``."""
    cr, sr = ca.cos(roll / 2), ca.sin(roll / 2)
    cp, sp = ca.cos(pitch / 2), ca.sin(pitch / 2)
    return ca.vertcat(cp * cr, cp * sr, sp * cr, -sp * sr)


@dataclass(frozen=True)
class _Layout:
    """Which commands the request holds and which are solved for."""

    propeller: int  # index of the held propeller among the commands
    rudder: int | None  # index of the commanded rudder, if any
    stern: int | None  # index of the commanded stern planes, if any
    free: tuple[int, ...]  # the commands solved for


def _layout(actuators: PhysicalActuatorSet, rudder_given: bool, stern_given: bool) -> _Layout:
    commanded = actuators.commanded
    propellers = [i for i, a in enumerate(commanded) if isinstance(a, Propeller)]
    if len(propellers) != 1:
        raise ModelError(
            "actuators", f"a trim holds one propeller at its rpm; the set has {len(propellers)}"
        )
    rudders = [i for i, a in enumerate(commanded) if isinstance(a, FinPair) and a.plane == "rudder"]
    if rudder_given and not rudders:
        raise ModelError("rudder_deg", "the actuator set has no commanded rudder")
    sterns = [i for i, a in enumerate(commanded) if isinstance(a, FinPair) and a.plane == "stern"]
    if stern_given and not sterns:
        raise ModelError("stern_deg", "the actuator set has no commanded stern planes")
    rudder = rudders[0] if rudders else None
    stern = sterns[0] if sterns else None
    held = {propellers[0]}
    if rudder_given and rudder is not None:
        held.add(rudder)
    if stern_given and stern is not None:
        held.add(stern)
    free = tuple(i for i in range(len(commanded)) if i not in held)
    return _Layout(propellers[0], rudder, stern, free)


class _TrimEquations:
    """The trim's residual ``F(z, p)`` and its Jacobian as casadi functions; ``p`` =
    (shaft speed rad/s, rudder rad or 0, turn rate rad/s or 0, depth rate m/s or 0,
    stern planes rad or 0)."""

    def __init__(
        self,
        model: DynamicsModel,
        layout: _Layout,
        rate_given: bool,
        rudder_given: bool,
        stern_given: bool,
        depth_given: bool,
    ):
        m = model.actuators.size
        self.size = 6 + len(layout.free)
        z = ca.SX.sym("z", self.size)
        p = ca.SX.sym("p", 5)
        u, v, w, roll, pitch, rate = z[0], z[1], z[2], z[3], z[4], z[5]
        R = _euler_rotation_casadi(roll, pitch)
        nu = ca.vertcat(u, v, w)
        omega = R.T @ ca.vertcat(0, 0, rate)
        commands: list[ca.SX] = [ca.SX(0)] * m
        commands[layout.propeller] = p[0]
        if rudder_given and layout.rudder is not None:
            commands[layout.rudder] = p[1]
        if stern_given and layout.stern is not None:
            commands[layout.stern] = p[4]
        for n, index in enumerate(layout.free):
            commands[index] = z[6 + n]
        x = ca.vertcat(ca.SX.zeros(3), _quaternion_casadi(roll, pitch), nu, omega)
        rates = model.function(x, ca.vertcat(*commands), ca.DM.zeros(3))[7:13]
        equations = [rates]
        if depth_given:
            equations.append((R @ nu)[2] - p[3])
        if rate_given:
            equations.append(rate - p[2])
        residual = ca.vertcat(*equations)
        self.equations = int(residual.shape[0])
        self.residual = ca.Function("trim_residual", [z, p], [residual])
        self.jacobian = ca.Function("trim_jacobian", [z, p], [ca.jacobian(residual, z)])
        self.commands = ca.Function("trim_commands", [z, p], [ca.vertcat(*commands)])
        self.state = ca.Function("trim_state", [z], [x])
        self.function = model.function  # what the cache key's id refers to

    def f(self, z: Array, p: Array) -> Array:
        return np.asarray(self.residual(z, p), dtype=float).reshape(-1)

    def j(self, z: Array, p: Array) -> Array:
        return np.asarray(self.jacobian(z, p), dtype=float)


_CACHED = 64
_EQUATIONS: LRU[tuple[object, ...], _TrimEquations] = LRU(_CACHED)
_JACOBIANS: LRU[int, tuple[ca.Function, ca.Function]] = LRU(_CACHED)


def _equations(
    model: DynamicsModel,
    layout: _Layout,
    rate_given: bool,
    rudder_given: bool,
    stern_given: bool,
    depth_given: bool,
) -> _TrimEquations:
    """:class:`_TrimEquations`, cached on the dynamics function (itself cached on the
    numbers it bakes in) and the layout: building one takes tens of milliseconds, an
    envelope solves hundreds of trims."""
    function = model.function
    key = (id(function), layout, rate_given, rudder_given, stern_given, depth_given)
    with CASADI_BUILD_LOCK:  # symbolic construction is not thread-safe
        found = _EQUATIONS.get(key)
        if found is None or found.function is not function:
            found = _TrimEquations(
                model, layout, rate_given, rudder_given, stern_given, depth_given
            )
            _EQUATIONS.put(key, found)
        return found


def reduced_linearisation(model: DynamicsModel, x: Array, sigma: Array) -> tuple[Array, Array]:
    """``(A, B)``: the Jacobians of the ``(phi, theta, xi)`` dynamics (8 states: roll and
    pitch in rad, the body velocity) in those states and in the commands, at the state
    ``x`` (13; its heading and position do not enter: the dynamics do not change with
    them) and the commands ``sigma`` (SI).  Euler-angle kinematics
    ``phi' = p + (q sin phi + r cos phi) tan theta``, ``theta' = q cos phi - r sin phi``."""
    function = model.function
    with CASADI_BUILD_LOCK:  # symbolic construction is not thread-safe
        cached = _JACOBIANS.get(id(function))
        if cached is None or cached[0] is not function:
            s = ca.SX.sym("s", 8)
            u = ca.SX.sym("u", model.actuators.size)
            roll, pitch, xi = s[0], s[1], s[2:8]
            state = ca.vertcat(ca.SX.zeros(3), _quaternion_casadi(roll, pitch), xi)
            rates = function(state, u, ca.DM.zeros(3))[7:13]
            p_, q_, r_ = xi[3], xi[4], xi[5]
            roll_dot = p_ + (q_ * ca.sin(roll) + r_ * ca.cos(roll)) * ca.tan(pitch)
            pitch_dot = q_ * ca.cos(roll) - r_ * ca.sin(roll)
            flow = ca.vertcat(roll_dot, pitch_dot, rates)
            jacobians = ca.Function("AB", [s, u], [ca.jacobian(flow, s), ca.jacobian(flow, u)])
            cached = (function, jacobians)  # (A, B)
            _JACOBIANS.put(id(function), cached)
    A, B = cached[1](np.r_[reduced_attitude(x), x[7:13]], sigma)
    return np.asarray(A, dtype=float), np.asarray(B, dtype=float)


def reduced_attitude(x: Array) -> Array:
    """(roll, pitch) (rad, ZYX) of a state's quaternion."""
    q = x[3:7]
    roll = math.atan2(2 * (q[0] * q[1] + q[2] * q[3]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (q[0] * q[2] - q[3] * q[1]))))
    return np.array([roll, pitch])


def _reduced_eigenvalues(model: DynamicsModel, x: Array, sigma: Array) -> NDArray[np.complex128]:
    """Eigenvalues of the linearised ``(phi, theta, xi)`` dynamics about ``(x, sigma)``
    (:func:`reduced_linearisation`)."""
    values = np.linalg.eigvals(reduced_linearisation(model, x, sigma)[0]).astype(np.complex128)
    return values[np.lexsort((-values.imag, -values.real))]


def _newton(eq: _TrimEquations, z: Array, p: Array, iterations: int = 20) -> Array:
    """Newton (Gauss-Newton / minimum-norm where not square) polish of ``F(z, p) = 0``."""
    for _ in range(iterations):
        F = eq.f(z, p)
        if np.max(np.abs(F)) <= 1e-14:
            break
        step = np.linalg.lstsq(eq.j(z, p), -F, rcond=None)[0]
        z = z + step
        if np.max(np.abs(step)) <= 1e-15:
            break
    return z


def _solve(eq: _TrimEquations, z: Array, p: Array) -> Array:
    """Least squares from ``z`` and a Newton polish."""
    sol = least_squares(
        eq.f, z, jac=eq.j, args=(p,), method="lm" if eq.equations >= eq.size else "trf",
        xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=200,
    )  # fmt: skip
    return _newton(eq, np.asarray(sol.x, dtype=float), p)


def _continue(eq: _TrimEquations, z: Array, start: Array, final: Array) -> Array:
    """From ``z`` near the solution at ``start`` to the one at ``final``, in
    :data:`CONTINUATION_STEPS` equal steps of the parameters."""
    for k in range(CONTINUATION_STEPS + 1):
        p = start + (final - start) * (k / CONTINUATION_STEPS)
        z = _solve(eq, z, p)
        if k == 0 and np.max(np.abs(eq.f(z, p))) > RESIDUAL_TOLERANCE:
            break  # no trim to continue from: report the nearest
    return z


TURN_SCAN_STEP_RAD_S = math.radians(1.0)
TURN_SCAN_MAX_RAD_S = math.radians(60.0)


def _rudder_branch(
    model: DynamicsModel,
    layout: _Layout,
    stern_given: bool,
    depth_given: bool,
    z: Array,
    straight: Array,
    final: Array,
) -> Array:
    """A start for the trim at a held rudder: the straight run is directionally
    unstable, so a small rudder holds up to three steady turns (the rudder against the
    turn rate folds near zero).  The turns at given rates are unique and smooth: scan
    them 1 deg/s apart out to 60 deg/s either way, bracket every rate whose rudder is
    the one held, and return the outermost (largest rate: the turn the vehicle settles
    into from a straight run, the inner ones lie on the unstable fold), as a start for
    the held-rudder equations."""
    assert layout.rudder is not None
    free = _Layout(layout.propeller, layout.rudder, layout.stern,
                   tuple(sorted((*layout.free, layout.rudder))))  # fmt: skip
    eq_rate = _equations(model, free, True, False, stern_given, depth_given)
    slot = 6 + free.free.index(layout.rudder)
    base = final.copy()
    base[1:3] = 0.0
    z_rate = np.zeros(eq_rate.size)
    z_rate[:6] = z[:6]
    z_rate = _continue(eq_rate, z_rate, straight, base)
    if np.max(np.abs(eq_rate.f(z_rate, base))) > RESIDUAL_TOLERANCE:
        return z  # no straight run: the held-rudder solve reports what is left
    target = final[1]
    found: list[Array] = []
    for sign in (1.0, -1.0):
        previous = z_rate.copy()
        current = z_rate.copy()
        for k in range(1, int(round(TURN_SCAN_MAX_RAD_S / TURN_SCAN_STEP_RAD_S)) + 1):
            p = base.copy()
            p[2] = sign * k * TURN_SCAN_STEP_RAD_S
            current = _solve(eq_rate, current, p)
            if np.max(np.abs(eq_rate.f(current, p))) > RESIDUAL_TOLERANCE:
                break
            a, b = previous[slot] - target, current[slot] - target
            if a == 0.0 or a * b < 0.0:
                w = a / (a - b) if a != b else 0.0
                found.append(previous + w * (current - previous))
            previous = current.copy()
    if not found:
        return z
    best = max(found, key=lambda c: abs(c[5]))
    return np.delete(best, slot)


def _warm(
    eq: _TrimEquations, layout: _Layout, near: TrimSolution | None, final: Array
) -> Array | None:
    """The solution from ``near`` (a scan's previous step), or ``None`` where it does not
    converge there (or ``near`` is of another layout)."""
    if near is None or near.state.shape != (STATE_SIZE,):
        return None
    free_commands = [near.controls[i] for i in layout.free]
    guess = np.r_[near.state[7:10], near.roll_rad, near.pitch_rad, near.turn_rate_rad_s,
                  free_commands]  # fmt: skip
    if guess.shape != (eq.size,):
        return None
    warm = _solve(eq, guess, final)
    return warm if np.max(np.abs(eq.f(warm, final))) <= RESIDUAL_TOLERANCE else None


def _margins(
    actuators: PhysicalActuatorSet, api: Array, given: set[int]
) -> tuple[CommandMargin, ...]:
    return tuple(
        CommandMargin(
            name=actuators.names[i],
            unit=actuators.api_units[i],
            value=float(api[i]),
            bound=float(actuators.max_controls[i] * actuators.api_per_internal[i]),
            given=i in given,
        )
        for i in range(actuators.size)
    )


def _trim_reason(
    rpm: float, residuals: Array, names: list[str], surge: float,
    margins: tuple[CommandMargin, ...],
) -> str:  # fmt: skip
    """Why a solution is no trim ("" where it is one): an equation left unsolved, no
    forward flight, or a command beyond its bound."""
    if not np.all(np.isfinite(residuals)) or np.max(np.abs(residuals)) > RESIDUAL_TOLERANCE:
        left = np.where(np.isfinite(residuals), np.abs(residuals), np.inf)
        worst = int(np.argmax(left))
        return (
            f"no trim at {rpm:g} rpm with these commands: the {names[worst]} equation is "
            f"left at {left[worst]:.3g} (tolerance {RESIDUAL_TOLERANCE:g})"
        )
    if surge <= 0.0:
        return f"the solution at {rpm:g} rpm does not fly forward (surge {surge:.3g} m/s)"
    beyond = [m for m in margins if m.margin < 0.0]
    if not beyond:
        return ""
    w = min(beyond, key=lambda m: m.fraction)
    return f"{w.name} at {w.value:.4g} {w.unit} is beyond its bound {w.bound:.4g} {w.unit}"


def freed(actuators: PhysicalActuatorSet) -> PhysicalActuatorSet:
    """The set with its jammed fin pairs commanded again (same parts, same limits): a
    trim of the jammed set is a trim of this one with those pairs held at their jam."""
    if not actuators.jammed:
        return actuators
    assert actuators.vehicle is not None
    parts = [
        dataclasses.replace(a, jammed_deg=None) if isinstance(a, FinPair) else a
        for a in actuators.parts
    ]
    return physical_actuator_set(
        actuators.vehicle, parts, reference_speed_mps=actuators.reference_speed_mps
    )


def _solve_jammed(
    model: DynamicsModel, rpm: float, turn_rate_rad_s: float | None, rudder_rad: float | None,
    depth_rate_mps: float | None, stern_rad: float | None, near: TrimSolution | None,
) -> TrimSolution:  # fmt: skip
    """A trim of a set with jammed fin pairs: the trim of :func:`freed` with each jammed
    pair held at its jam (the same forces, so the same equations), its commands then
    those of the jammed set.  Held this way, a jammed rudder reaches the outermost turn
    of :func:`_rudder_branch` (the turn-rate-free equations from the straight run find
    no trim: the straight run is far from the turn a jam leaves)."""
    actuators = model.actuators
    assert isinstance(actuators, PhysicalActuatorSet)
    jams = {
        a.plane: a.jammed_deg / DEG_PER_RAD for a in actuators.jammed if a.jammed_deg is not None
    }
    if "rudder" in jams and (rudder_rad is not None or turn_rate_rad_s is not None):
        given = "rudder_deg" if rudder_rad is not None else "turn_rate_deg_s"
        raise ModelError(given, "the rudder is jammed: its turn follows from the jam")
    released = freed(actuators)
    full = DynamicsModel(model.vehicle, released)
    if "rudder" in jams:
        rudder_rad = jams["rudder"]
    if "stern" in jams:  # a depth rate with both jammed is solved as the set is
        stern_rad = jams["stern"]
    names = released.names
    keep = [i for i, name in enumerate(names) if name in actuators.names]
    if near is not None:  # in the freed set's commands: the jammed pairs at their jams
        commands = np.zeros(len(names))
        commands[keep] = near.controls
        for i, part in enumerate(released.commanded):
            if isinstance(part, FinPair) and part.plane in jams:
                commands[i] = jams[part.plane]
        near = dataclasses.replace(near, controls=commands)
    trim = solve_trim(
        full, rpm, turn_rate_rad_s=turn_rate_rad_s, rudder_rad=rudder_rad,
        depth_rate_mps=depth_rate_mps, stern_rad=stern_rad, near=near,
    )  # fmt: skip
    return dataclasses.replace(
        trim, controls=trim.controls[keep], api_commands=trim.api_commands[keep],
        margins=tuple(trim.margins[i] for i in keep),
    )  # fmt: skip


def _check_request(
    actuators: object, turn_rate_rad_s: float | None, rudder_rad: float | None,
    depth_rate_mps: float | None, stern_rad: float | None,
) -> None:  # fmt: skip
    """``ModelError`` for a request that names no trim (:func:`solve_trim`)."""
    if depth_rate_mps is not None and stern_rad is not None:
        raise ModelError("stern_deg", "give the depth rate or the stern planes, not both")
    if not isinstance(actuators, PhysicalActuatorSet):
        raise ModelError("actuators", "trims need physical actuators (a propeller, fins)")
    if turn_rate_rad_s is not None and rudder_rad is not None:
        raise ModelError("rudder_deg", "give the turn rate or the rudder, not both")


def solve_trim(
    model: DynamicsModel,
    rpm: float,
    *,
    turn_rate_rad_s: float | None = None,
    rudder_rad: float | None = None,
    depth_rate_mps: float | None = None,
    stern_rad: float | None = None,
    near: TrimSolution | None = None,
) -> TrimSolution:
    """The trim of ``model`` (physical actuators) at ``rpm`` (:mod:`models.trims`).

    Parameters
    ----------
    model
        The vehicle with a :class:`~models.physical_actuators.PhysicalActuatorSet`
        holding one propeller.
    rpm
        The propeller's speed (rpm), held.
    turn_rate_rad_s
        The turn rate about NED down (rad/s, positive to starboard); or
    rudder_rad
        the rudder's deflection (rad), held; the turn rate is then solved for.  Neither
        given: a straight run for a set with a rudder (turn rate 0), the turn rate
        solved for in a set without one.  A jammed rudder is held at its jam (the
        outermost turn it holds, :func:`_solve_jammed`).
    depth_rate_mps
        NED down velocity (m/s, positive: diving), default 0 (level) for a set with
        commanded stern planes, solved for in a set without them; or
    stern_rad
        the stern planes' deflection (rad), held; the depth rate is then solved for.
    near
        A nearby trim (a scan's previous step) to solve from; else as usual.

    Returns
    -------
    TrimSolution
        ``trimmed``, or ``infeasible`` with the reason.  ``ModelError`` for a request that
        names no trim (a turn rate and a rudder; no propeller; non-physical actuators).
    """
    actuators = model.actuators
    _check_request(actuators, turn_rate_rad_s, rudder_rad, depth_rate_mps, stern_rad)
    assert isinstance(actuators, PhysicalActuatorSet)
    if any(a.plane == "rudder" for a in actuators.jammed) and not (
        depth_rate_mps is not None and any(a.plane == "stern" for a in actuators.jammed)
    ):
        return _solve_jammed(model, rpm, turn_rate_rad_s, rudder_rad, depth_rate_mps,
                             stern_rad, near)  # fmt: skip
    rudder_given, stern_given = rudder_rad is not None, stern_rad is not None
    layout = _layout(actuators, rudder_given, stern_given)
    rate_given = turn_rate_rad_s is not None or (not rudder_given and layout.rudder is not None)
    # the depth rate is an equation unless the stern planes are held, or the set has
    # none to command and no depth rate is asked for (a removed pair: the vehicle climbs
    # or dives where its trim does)
    depth_given = not stern_given and (depth_rate_mps is not None or layout.stern is not None)
    eq = _equations(model, layout, rate_given, rudder_given, stern_given, depth_given)
    omega = rpm / RPM_PER_RAD_S
    final = np.array([omega, rudder_rad or 0.0, turn_rate_rad_s or 0.0, depth_rate_mps or 0.0,
                      stern_rad or 0.0])  # fmt: skip
    # start: the straight level run at this rpm, from rest at the reference speed
    z = np.zeros(eq.size)
    z[0] = max(float(actuators.reference_speed_mps), 0.1) * max(
        abs(omega) / actuators.propellers[0].nominal_rad_s, 0.05
    )
    straight = np.array([omega, 0.0, 0.0, 0.0, 0.0])
    warm = _warm(eq, layout, near, final)
    if warm is not None:
        z = warm
    elif rudder_given and layout.rudder is not None:
        z = _rudder_branch(model, layout, stern_given, depth_given, z, straight, final)
    else:
        z = _continue(eq, z, straight, final)
    z = _newton(eq, z, final)
    held = {layout.propeller} | ({layout.rudder} if rudder_given else set()) | (
        {layout.stern} if stern_given else set())  # fmt: skip
    names = ["surge", "sway", "heave", "roll", "pitch", "yaw"]
    names += (["depth rate"] if depth_given else []) + (["turn rate"] if rate_given else [])
    return _trim_solution(model, eq, z, final, rpm, {i for i in held if i is not None}, names)


def _trim_solution(
    model: DynamicsModel, eq: _TrimEquations, z: Array, final: Array, rpm: float,
    held: set[int], names: list[str],
) -> TrimSolution:  # fmt: skip
    """The :class:`TrimSolution` at the solved ``z``: state, commands, margins (``held``:
    the request's commands), the reason it is no trim (``names``: the equations'), and
    the eigenvalues."""
    actuators = model.actuators
    assert isinstance(actuators, PhysicalActuatorSet)
    residuals = eq.f(z, final)
    x = np.asarray(eq.state(z), dtype=float).reshape(-1)
    sigma = np.asarray(eq.commands(z, final), dtype=float).reshape(-1)
    api = actuators.to_api(sigma)
    margins = _margins(actuators, api, held)
    reason = _trim_reason(rpm, residuals, names, float(x[7]), margins)
    return TrimSolution(
        status="infeasible" if reason else "trimmed",
        reason=reason,
        state=x,
        controls=sigma,
        turn_rate_rad_s=float(z[5]),
        depth_rate_mps=float(placed_velocity(x)[2]),
        residuals=residuals,
        eigenvalues=_reduced_eigenvalues(model, x, sigma),
        margins=margins,
        api_commands=api,
    )


def _fits(trim: TrimSolution, control_margin: float, max_pitch_deg: float = 90.0) -> bool:
    """Trimmed with every command within ``(1 - control_margin)`` of its bound, and the
    pitch within ``max_pitch_deg``."""
    if trim.status != "trimmed" or abs(trim.pitch_rad) * DEG_PER_RAD > max_pitch_deg:
        return False
    return all(m.fraction >= control_margin - 1e-12 for m in trim.margins)


def _margin_reason(trim: TrimSolution, control_margin: float) -> str:
    """Which command of a trimmed ``trim`` passes ``(1 - control_margin)`` of its bound."""
    worst = min(trim.margins, key=lambda m: m.fraction)
    usable = (1.0 - control_margin) * worst.bound
    return (
        f"{worst.name} at {worst.value:.4g} {worst.unit} passes {1.0 - control_margin:g} of "
        f"its bound ({usable:.4g} of {worst.bound:.4g} {worst.unit})"
    )


def _farthest_fitting(
    solve: Callable[[float, TrimSolution | None], TrimSolution],
    step: float,
    most: float,
    control_margin: float,
    max_pitch_deg: float,
    halvings: int = 8,
) -> TrimSolution | None:
    """The trim at the largest ``a`` in ``(0, most]`` that fits the margin, ``solve(a)``
    scanned outward ``step`` apart from ``step`` and the last step bisected
    ``halvings`` times (``step / 256``); ``None`` if not even the first fits.  The
    fitting set is taken to be an interval from 0 (a steeper turn or climb needs more
    of every command; the scan would stop at a gap, never jump it)."""
    best: TrimSolution | None = None
    lo = 0.0
    a = step
    while a <= most + 1e-12:
        trim = solve(a, best)
        if not _fits(trim, control_margin, max_pitch_deg):
            break
        best, lo = trim, a
        a += step
    else:
        return best
    hi = lo + step
    for _ in range(halvings):
        mid = 0.5 * (lo + hi)
        trim = solve(mid, best)
        if _fits(trim, control_margin, max_pitch_deg):
            best, lo = trim, mid
        else:
            hi = mid
    return best


TURN_STEP_RAD_S = math.radians(1.0)  # the envelope's scans
DEPTH_RATE_STEP_MPS = 0.05
MAX_DEPTH_RATE_MPS = 3.0


@dataclass(frozen=True)
class EnvelopePoint:
    """The trims' range at one rpm (:func:`envelope`); ``None`` where there is none.

    Radii in m, turn rates in rad/s (about NED down), depth rates in m/s (positive
    down: ``max_dive_rate_mps > 0``, ``max_climb_rate_mps`` the climb's magnitude)."""

    rpm: float
    level: TrimSolution
    starboard: TrimSolution | None
    port: TrimSolution | None
    dive: TrimSolution | None
    climb: TrimSolution | None
    note: str = ""

    @property
    def least_radius_m(self) -> float | None:
        radii = [t.radius_m for t in (self.starboard, self.port) if t is not None]
        return min(radii) if radii else None


ENVELOPE_MAX_PITCH_DEG = 30.0


def envelope(
    model: DynamicsModel,
    rpms: Sequence[float],
    control_margin: float = 0.1,
    max_pitch_deg: float = ENVELOPE_MAX_PITCH_DEG,
) -> list[EnvelopePoint]:
    """The trims' range against rpm: the level straight run, the fastest level turn to
    either side (turn rates scanned 1 deg/s apart, the last step bisected to 1/256 deg/s)
    and the steepest straight dive and climb (depth rates 0.05 m/s apart, bisected
    likewise) whose commands all stay within ``(1 - control_margin)`` of their bounds
    (the refinements' default margin is 0.1) and whose pitch stays within
    ``max_pitch_deg`` (default 30 deg: an operating choice, not a published limit; the
    model holds steeper climbs, up to a vertical one under the 7 N buoyancy, where the
    Euler angles of the result are singular).  The dive of a positively buoyant vehicle
    ends where its trims do: past a fold (at 1250 rpm and 7 N near 0.14 m/s) the
    buoyancy wins and there is no steeper straight dive at all.  A set without a rudder has no
    turn entries, one without stern planes no dive and climb entries."""
    actuators = model.actuators
    if not isinstance(actuators, PhysicalActuatorSet):
        raise ModelError("actuators", "an envelope needs physical actuators (a propeller, fins)")
    if not 0.0 <= control_margin < 1.0:
        raise ModelError("control_margin", "must be in [0, 1)")
    fins = {a.plane: a for a in actuators.commanded if isinstance(a, FinPair)}
    out = []
    for rpm in rpms:
        level = solve_trim(model, float(rpm))
        if not _fits(level, control_margin, max_pitch_deg):
            why = level.reason or _margin_reason(level, control_margin)
            out.append(EnvelopePoint(float(rpm), level, None, None, None, None, why))
            continue
        turns: list[TrimSolution | None] = []
        for side in (1.0, -1.0):  # starboard, port
            if "rudder" not in fins:
                turns.append(None)
                continue

            def turn(
                rate: float,
                near: TrimSolution | None,
                side: float = side,
                rpm: float = float(rpm),
                level: TrimSolution = level,
            ) -> TrimSolution:
                start = level if near is None else near
                return solve_trim(model, rpm, turn_rate_rad_s=side * rate, near=start)

            turns.append(
                _farthest_fitting(
                    turn, TURN_STEP_RAD_S, TURN_SCAN_MAX_RAD_S, control_margin, max_pitch_deg
                )
            )
        steep: list[TrimSolution | None] = []
        for side in (1.0, -1.0):  # dive (down), climb
            if "stern" not in fins:
                steep.append(None)
                continue

            def slope(
                rate: float,
                near: TrimSolution | None,
                side: float = side,
                rpm: float = float(rpm),
                level: TrimSolution = level,
            ) -> TrimSolution:
                start = level if near is None else near
                return solve_trim(model, rpm, depth_rate_mps=side * rate, near=start)

            steep.append(
                _farthest_fitting(
                    slope, DEPTH_RATE_STEP_MPS, MAX_DEPTH_RATE_MPS, control_margin, max_pitch_deg
                )
            )
        starboard, port = turns
        dive, climb = steep
        out.append(EnvelopePoint(float(rpm), level, starboard, port, dive, climb))
    return out


__all__ = [
    "DEG_PER_RAD",
    "EnvelopePoint",
    "envelope",
    "RESIDUAL_TOLERANCE",
    "CommandMargin",
    "TrimSolution",
    "placed",
    "reduced_attitude",
    "reduced_linearisation",
    "solve_trim",
    "state_at",
]
