"""Finite-horizon, time-varying LQR along a reference trajectory.

The reference a client flies is the linear interpolation of the samples.  It is
linearised (:mod:`tracking.linearisation`) on a design grid: the sample times and
enough points between them that no step exceeds ``max_step_s`` (0.05 s; a gain held
for longer than the vehicle's fastest open-loop growth allows would not be a
continuous-time feedback any more).  The error dynamics are discretised exactly
(zero-order hold) on that grid and the discrete Riccati recursion is swept backwards
from the terminal cost of holding the goal afterwards (:func:`hold_cost`: after the
end the reference is the last pose at rest and the last gain holds):

    S_k = R h_k + Gamma_k^T P_k+1 Gamma_k
    K_k = S_k^-1 Gamma_k^T P_k+1 Phi_k
    P_k = Q h_k + Phi_k^T P_k+1 (Phi_k - Gamma_k K_k)

(``Q h_k`` and ``R h_k``: the running cost ``int e^T Q e + du^T R du dt`` over a step
of ``h_k`` seconds, so the gains do not depend on how finely the reference is sampled).
The gains returned are those of the design grid where they change: a design point
becomes a gain time when its gain differs from the last one kept by more than
``gain_change`` (2 %, Frobenius norm, relative), so a long steady run needs few gain
times.  The closed-loop verification flies exactly the gains returned.
The weights follow Bryson's rule: ``Q = diag(1 / tolerance^2)`` from a position,
attitude, speed and rate tolerance, ``R = diag(1 / scale_a^2)`` with ``scale_a`` the
actuator's bound (or, for an unbounded input, the root mean square of its feedforward
along the reference).

Directions no input reaches are uncontrollable: the roll of the paper's REMUS, whose
centre of gravity is on the centre of buoyancy, and, for a planar set (surge and
rudder), depth, roll and pitch, whose Munk moment makes pitch unstable at speed.
Left in, such a direction would make ``P`` grow like ``exp(2 lambda t)`` and overflow
on a long run.  The sweep therefore runs on the reachable subspace
(:func:`reachable_subspace`: the smallest subspace holding every ``B_k`` and invariant
under every ``A_k`` along the reference) and the rest gets no feedback: the gains are
``K = K_V T^T`` with ``T`` an orthonormal basis of that subspace.  The recursion is
kept symmetric at every step; ``S`` is positive definite since ``R > 0``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from models.dynamics import DynamicsModel
from models.plant import Plant
from models.trajectory import Trajectory
from models.vehicle import ModelError
from tracking.errors import ERROR_SIZE, error_state
from tracking.linearisation import error_jacobians, zero_order_hold

Array = NDArray[np.float64]

# design steps linearised, discretised and swept at once (about 10 MB of matrices); a
# longer reference is designed in chunks of as many steps
DESIGN_CHUNK = 8192
# at most this many design steps (about 8 s of design): a longer reference than
# MAX_DESIGN_STEPS * max_step_s (50 000 s at 0.05 s; the paper's 10 km transect is
# 6250 s) is designed on evenly coarser steps.  Without the bound a schema-valid plan
# of 1e8 s (schemathesis: lanes of 1e6 m at a 1639 s sample step) asked for a grid of
# 2.3e9 steps, 17 GiB, and its solver process was killed.  Coarser steps change the
# gains the closed loop then verifies, and the verification says whether they hold it
MAX_DESIGN_STEPS = 1_000_000


@dataclass(frozen=True)
class TrackingWeights:
    """Bryson's-rule tolerances of the LQR (what deviation one unit of cost stands for).

    ``position_m`` (m), ``attitude_rad`` (rad), ``speed_mps`` (m/s of ``nu``),
    ``rate_radps`` (rad/s of ``Omega``); ``control_fraction`` scales the control
    tolerance ``control_fraction * scale_a`` (smaller: gentler gains);"""

    position_m: float = 0.2
    attitude_rad: float = float(np.deg2rad(3.0))
    speed_mps: float = 0.2
    rate_radps: float = float(np.deg2rad(10.0))
    control_fraction: float = 1.0

    def __post_init__(self) -> None:
        for name in (
            "position_m",
            "attitude_rad",
            "speed_mps",
            "rate_radps",
            "control_fraction",
        ):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ModelError(f"tracking.weights.{name}", "must be a positive finite number")

    @property
    def state_weight(self) -> Array:
        """``diag(Q)`` in the order of the error state."""
        tol = np.repeat([self.position_m, self.attitude_rad, self.speed_mps, self.rate_radps], 3)
        return np.asarray(1.0 / tol**2)


def control_scale(max_controls: ArrayLike, feedforward: ArrayLike, t_s: ArrayLike) -> Array:
    """Per-input scale of ``R``: the bound where finite, else the root mean square of the
    feedforward over time (1 where that is zero).  Not its peak: a brief segment's huge
    feedforward (an unbounded input accelerating over milliseconds) would make the
    input look cheap for the whole plan."""
    bounds = np.asarray(max_controls, dtype=float)
    u = np.atleast_2d(np.asarray(feedforward, dtype=float))
    t = np.asarray(t_s, dtype=float)
    if len(t) > 1 and t[-1] > t[0]:
        squares = 0.5 * (u[1:] ** 2 + u[:-1] ** 2)  # trapezoids over the samples
        rms = np.sqrt((squares * np.diff(t)[:, None]).sum(axis=0) / (t[-1] - t[0]))
    else:
        rms = np.abs(u).max(axis=0)
    fallback = np.where(rms > 0, rms, 1.0)
    return np.asarray(np.where(np.isfinite(bounds), bounds, fallback))


@dataclass(frozen=True)
class TrackingController:
    """The feedback law along a reference, as data.

    Attributes
    ----------
    reference : Trajectory
        The samples ``(t_s, position, quaternion, velocity, controls)`` to track; between
        samples the reference is interpolated linearly (quaternions normalised).
    t_s : (N,) array
        Gain times (s): ``K_k = gains[k]`` holds on ``[t_s[k], t_s[k+1])``, the last after.
    gains : (N, m, 12) array
        In the actuators' units per unit of error (m, rad, m/s, rad/s).
    max_controls : (m,) array
        Saturation bounds of the command (``inf``: none).
    weights : TrackingWeights
    control_scale : (m,) array
        The control tolerances used in ``R``.
    hold_controls : (m,) array
        The feedforward after the reference's end (:func:`hold_controls`), where the
        reference is its last pose at rest, or, for a reference ending in motion, runs
        on in a straight line at its last body velocity (:func:`continued_state`).
    open_loop_growth_per_s : float
        The largest real part of the eigenvalues of the open-loop error dynamics ``A``
        along the reference (1/s, at up to 64 design points): above zero the reference
        is open-loop unstable and needs the feedback.
    uncontrolled_dimension : int
        How many directions of the error state no input reaches (they get no feedback).
    uncontrolled_growth_per_s : float
        The largest growth rate (1/s) of those directions on their own (``A`` projected
        on them, at up to 64 design points): above zero only the model's symmetry keeps
        the vehicle on the reference there (the out-of-plane pitching of a planar
        torpedo at speed), and any disturbance out of it grows that fast.
    current_ned : (3,) array
        The current (m/s, NED) the reference was made in: after the end the reference
        drifts with it (:func:`continued_state`; zero for a plan made in still water).
    """

    reference: Trajectory
    t_s: Array
    gains: Array
    max_controls: Array
    weights: TrackingWeights
    control_scale: Array
    hold_controls: Array
    open_loop_growth_per_s: float = 0.0
    uncontrolled_dimension: int = 0
    uncontrolled_growth_per_s: float = 0.0
    current_ned: Array = field(default_factory=lambda: np.zeros(3))

    def gain_index(self, t: ArrayLike) -> NDArray[np.intp]:
        """Index of the gain that holds at each time of ``t``."""
        k = np.searchsorted(self.t_s, np.asarray(t, dtype=float), side="right") - 1
        return np.asarray(np.clip(k, 0, len(self.t_s) - 1))

    def gain_at(self, t: float) -> Array:
        return np.asarray(self.gains[int(self.gain_index(t))])

    def reference_at(self, t: float) -> tuple[Array, Array]:
        """Reference state (13) and feedforward (m) at ``t``, linearly interpolated,
        quaternion normalised; after the end the continuation of :func:`continued_state`
        with :attr:`hold_controls`."""
        t_end = float(self.reference.t_s[-1])
        if t > t_end:
            return continued_state(self.reference, t - t_end, self.current_ned), self.hold_controls
        x, u = interpolate_reference(self.reference, np.array([float(t)]))
        return x[0], u[0]

    def in_units(self, per_internal: ArrayLike) -> TrackingController:
        """The same law with input ``a`` in units ``per_internal[a]`` times the internal
        ones (rpm per rad/s, deg per rad): the feedforward, gains, bounds, holding
        controls and control scale scaled by it.  A positive diagonal scaling commutes
        with the clip, so ``in_units(s).command(t, x) = s * command(t, x)``: the client's
        commands in those units are the ones the closed loop flew."""
        s = np.asarray(per_internal, dtype=float).reshape(-1)
        if s.shape != self.max_controls.shape or not np.all(np.isfinite(s) & (s > 0)):
            raise ValueError("per_internal must be one positive finite factor per input")
        return replace(
            self,
            reference=replace(self.reference, controls=self.reference.controls * s),
            gains=self.gains * s[None, :, None],
            max_controls=self.max_controls * s,
            control_scale=self.control_scale * s,
            hold_controls=self.hold_controls * s,
        )

    def command(self, t: float, x: ArrayLike) -> Array:
        """``u = clip(u_r - K e, -max_controls, max_controls)`` at time ``t`` and state
        ``x`` (13): the law a client runs, evaluated in plain numpy."""
        x_ref, u_ref = self.reference_at(t)
        e = error_state(np.asarray(x, dtype=float), x_ref)
        return np.clip(u_ref - self.gain_at(t) @ e, -self.max_controls, self.max_controls)


# below this (m/s and rad/s), a reference's last body velocity is taken as rest
MOVING_END = 1e-6
HOLD_NEWTON_STEPS = 8


def ends_moving(reference: Trajectory) -> bool:
    """Whether the reference ends in motion (a refinement ending on a straight-run
    trim) rather than at rest."""
    return bool(np.max(np.abs(reference.velocity[-1])) > MOVING_END)


def continued_state(
    reference: Trajectory, after_s: float, current_ned: ArrayLike = (0.0, 0.0, 0.0)
) -> Array:
    """The reference ``after_s`` seconds after its end, as the law continues it: at rest
    in the water at the last attitude when it ends at rest; when it ends in motion, on
    with its last body velocity and attitude; either way along the straight line
    ``p_end + (R_end nu_end + c) after_s`` over the ground, ``c`` the current (m/s, NED)
    the reference was made in (the references the service makes end at rest or on a
    straight-run trim, where ``Omega = 0``; a vehicle at rest in a current drifts with
    it: a refinement's goal is at rest relative to the water, and holding the pose over
    the ground instead needs station keeping a torpedo does not have)."""
    last = np.array(reference.states[-1], dtype=float)
    last[3:7] /= np.linalg.norm(last[3:7])
    dt = max(float(after_s), 0.0)
    drift = np.asarray(current_ned, dtype=float).reshape(3) * dt
    if not ends_moving(reference):
        last[7:13] = 0.0
        last[0:3] = last[0:3] + drift
        return last
    R = Rotation.from_quat(last[3:7], scalar_first=True)
    last[0:3] = last[0:3] + R.apply(last[7:10]) * dt + drift
    return last


def hold_controls(model: DynamicsModel, reference: Trajectory) -> Array:
    """The feedforward after the reference's end.

    Ending at rest: the controls (least squares, least norm) that hold the vehicle at
    rest at its last pose: zero for a neutrally buoyant vehicle with C_G = C_B, else
    they balance the restoring forces as far as the inputs reach at rest (fins and a
    propeller give nothing without flow: their effect at rest is zero, and so is their
    share).  Ending in motion: from the last feedforward, the least-squares Newton
    steps (a few; the propeller's thrust is quadratic in its speed) to the controls that
    keep the last body velocity steady (the straight-run trim's commands, where the
    reference ends on a trim: the last sample's own controls need not be those, only
    the state is the OCP's goal)."""
    m = model.actuators.size
    state = continued_state(reference, 0.0)
    if not ends_moving(reference):
        drift = model.state_derivative(state, np.zeros(m))[7:13]
        _, B = error_jacobians(model, state[None, :], np.zeros((1, m)))
        sigma, *_ = np.linalg.lstsq(B[0, 6:12], -drift, rcond=None)
        return np.asarray(sigma)
    u = np.asarray(reference.controls[-1], dtype=float).copy()
    for _ in range(HOLD_NEWTON_STEPS):
        drift = model.state_derivative(state, u)[7:13]
        _, B = error_jacobians(model, state[None, :], u[None, :])
        step, *_ = np.linalg.lstsq(B[0, 6:12], -drift, rcond=None)
        u = u + step
        if np.max(np.abs(step)) <= 1e-12 * max(1.0, float(np.max(np.abs(u)))):
            break
    return u


def interpolate_reference(reference: Trajectory, t: ArrayLike) -> tuple[Array, Array]:
    """Reference states ``(N, 13)`` and feedforward ``(N, m)`` at times ``t``: the linear
    interpolation of the samples (quaternions normalised), held at the ends."""
    ts = np.asarray(reference.t_s, dtype=float)
    times = np.asarray(t, dtype=float)
    states, controls = reference.states, reference.controls
    if len(ts) == 1:
        return np.repeat(states, len(times), axis=0), np.repeat(controls, len(times), axis=0)
    k = np.clip(np.searchsorted(ts, times, side="right") - 1, 0, len(ts) - 2)
    a = np.clip((times - ts[k]) / (ts[k + 1] - ts[k]), 0.0, 1.0)[:, None]
    x = (1 - a) * states[k] + a * states[k + 1]
    x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    return x, (1 - a) * controls[k] + a * controls[k + 1]


def design_grid(sample_times: ArrayLike, max_step_s: float) -> Array:
    """The sample times and evenly spaced points between them, no step above
    ``max_step_s``: at most ``duration / max_step_s`` points plus one per sample."""
    ts = np.asarray(sample_times, dtype=float)
    if len(ts) < 2:
        return ts.copy()
    gaps = np.diff(ts)
    counts = np.maximum(1, np.ceil(gaps / max_step_s - 1e-9).astype(np.intp))
    # each interval's points a + (b - a) j / n, j = 1..n, all intervals at once
    owner = np.repeat(np.arange(len(gaps)), counts)
    j = np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts) + 1
    inner = ts[owner] + gaps[owner] * j / counts[owner]
    inner[np.cumsum(counts) - 1] = ts[1:]  # each interval ends on its sample exactly
    return np.concatenate([ts[:1], inner])


def compress_gains(gains: Array, change: float) -> NDArray[np.intp]:
    """Indices of the design points kept as gain times: the first, and each whose gain
    differs from the last kept one by more than ``change`` (relative, Frobenius)."""
    from tracking.kernels import compress_gains_compiled

    flat = np.ascontiguousarray(gains.reshape(len(gains), -1), dtype=float)
    return np.asarray(compress_gains_compiled(flat, float(change)), dtype=np.intp)


def reachable_subspace(A: Array, B: Array, points: int = 200, rtol: float = 1e-6) -> Array:
    """An orthonormal basis ``T (n, r)`` of the smallest subspace that holds the columns of
    every ``B_k`` and is invariant under every ``A_k`` (at up to ``points`` of the
    linearisations ``A (N, n, n)``, ``B (N, n, m)``, evenly spread, ends included).

    Directions outside it are unreachable from the inputs along the whole reference at
    first order.  Computed by the Krylov closure ``V <- V + A_k V`` until the rank
    stops growing (at most ``n`` rounds); ranks by singular values above ``rtol`` of the
    largest (the Gram matrix's eigenvalues: 1e-12 of the largest, above its rounding), the
    matrices first scaled to unit norm."""
    n = A.shape[1]
    idx = np.unique(np.linspace(0, len(A) - 1, min(points, len(A))).round().astype(int))
    As = A[idx] / np.maximum(np.abs(A[idx]).max(axis=(1, 2), keepdims=True), 1e-300)
    Bs = B[idx] / np.maximum(np.abs(B[idx]).max(axis=(1, 2), keepdims=True), 1e-300)

    def basis(M: Array) -> Array:
        # the column space of a wide M from the eigenvectors of its n x n Gram matrix
        # (singular values are the square roots of its eigenvalues)
        eigenvalues, U = np.linalg.eigh(M @ M.T)
        sv = np.sqrt(np.clip(eigenvalues[::-1], 0.0, None))
        rank = int(np.sum(sv > rtol * sv[0])) if sv.size and sv[0] > 0 else 0
        return U[:, ::-1][:, :rank]

    V = basis(np.concatenate(list(Bs), axis=1))
    for _ in range(n):
        if V.shape[1] in (0, n):
            break
        # [V, A_0 V, A_1 V, ...] side by side, as one batched product
        images = np.matmul(As, V).transpose(1, 0, 2).reshape(n, -1)
        grown = basis(np.concatenate([V, images], axis=1))
        if grown.shape[1] == V.shape[1]:
            break
        V = grown
    return V


def hold_cost(Phi: Array, Gamma: Array, Qd: Array, Rd: Array, doublings: int = 10) -> Array:
    """Cost-to-go of holding a time-invariant step ``(Phi, Gamma)`` with running weights
    ``Qd`` (a vector: its diagonal, or a matrix) and ``diag(Rd)`` (per step) for
    ``2^doublings`` steps, by the doubling
    algorithm (each doubling squares the horizon's transition: ten of them, 1024 steps,
    cost a few 12 x 12 solves where the recursion would take a thousand steps).

    ``A_0 = Phi, G_0 = Gamma Rd^-1 Gamma^T, H_0 = Qd``;
    ``W = I + G_k H_k``, ``A_k+1 = A_k W^-1 A_k``, ``G_k+1 = G_k + A_k W^-1 G_k A_k^T``,
    ``H_k+1 = H_k + A_k^T H_k W^-1 A_k``: ``H_k`` is the ``2^k``-step cost-to-go, which
    converges to the DARE's solution where one exists; an uncontrollable neutral mode
    (the roll of the paper's REMUS) only makes its own part grow with the horizon."""
    n = Phi.shape[0]
    A = Phi.copy()
    G = Gamma @ np.diag(1.0 / Rd) @ Gamma.T
    H = (np.diag(Qd) if np.ndim(Qd) == 1 else np.array(Qd)).astype(float)
    eye = np.eye(n)
    for _ in range(doublings):
        W = eye + G @ H
        WA = np.linalg.solve(W, A)
        WG = np.linalg.solve(W, G)
        A, G, H = A @ WA, G + A @ WG @ A.T, H + A.T @ H @ WA
        G, H = 0.5 * (G + G.T), 0.5 * (H + H.T)
    return H


def riccati_sweep(
    Phi: Array, Gamma: Array, h: Array, Q: Array, R: Array, terminal: Array
) -> tuple[Array, Array]:
    """Gains ``K (N, m, n)`` of the discrete finite-horizon LQR over the steps
    ``(Phi_k, Gamma_k, h_k)`` from the terminal cost-to-go ``terminal`` (n x n), and the
    cost-to-go ``P_0``, swept backwards; ``Q`` is the state weight's diagonal or the
    matrix, ``R`` the control weight's diagonal (both per second).

    The recursion of :func:`riccati_sweep_numpy`, compiled
    (:mod:`tracking.kernels`, imported on the first call: numba's import and
    cache load cost a process about 0.8 s once)."""
    from tracking.kernels import riccati_sweep_compiled

    n = Phi.shape[1]
    Qm = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q)
    c = np.ascontiguousarray
    gains, P = riccati_sweep_compiled(
        c(Phi, dtype=float),
        c(Gamma, dtype=float),
        c(h, dtype=float),
        c(np.broadcast_to(Qm, (n, n)), dtype=float),
        c(R, dtype=float),
        c(terminal, dtype=float),
    )
    return np.asarray(gains), np.asarray(P)


def riccati_sweep_numpy(
    Phi: Array, Gamma: Array, h: Array, Q: Array, R: Array, terminal: Array
) -> tuple[Array, Array]:
    """:func:`riccati_sweep` as a plain numpy loop: its definition, and the reference
    the compiled kernel is tested against (about 25 times slower)."""
    n_steps, n, m = Gamma.shape
    gains = np.empty((n_steps, m, n))
    P = np.array(terminal, dtype=float)
    Qm = np.diag(Q) if np.ndim(Q) == 1 else np.asarray(Q)
    Rd = R[None, :] * h[:, None]
    for k in range(n_steps - 1, -1, -1):
        F, G = Phi[k], Gamma[k]
        PF = P @ F
        PG = P @ G
        S = G.T @ PG
        S[np.diag_indices(m)] += Rd[k]
        K = np.linalg.solve(S, PG.T @ F)
        P = F.T @ (PF - PG @ K)
        P += Qm * h[k]
        P = 0.5 * (P + P.T)
        gains[k] = K
    return gains, P


class TrackingDesignError(Exception):
    """No gains could be computed along the reference: the design's linear algebra broke
    down (a singular step of the sweep, a non-finite gain), which extreme models and
    feedforwards can cause.  ``reason`` says where; the plan or refinement it was for
    is then reported as not flyable, not as a failed request."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def design_tracking(
    plant: Plant,
    reference: Trajectory,
    weights: TrackingWeights | None = None,
    *,
    max_step_s: float = 0.05,
    gain_change: float = 0.02,
    gains_at_samples: bool = True,
) -> TrackingController:
    """The time-varying LQR along ``reference`` for ``plant`` (its dynamics; the current
    does not enter the linearisation): designed on the grid of :func:`design_grid`,
    returned at the gain times of :func:`compress_gains`.

    Raises :class:`TrackingDesignError` where the sweep breaks down numerically
    (schemathesis found two vehicles whose metrics spread over nine to twelve decades:
    the holding cost's ``I + G H`` was singular to working precision, or the compiled
    sweep met a zero pivot in ``S``)."""
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            controller = _design(
                plant, reference, weights, max_step_s, gain_change, gains_at_samples
            )
    except (np.linalg.LinAlgError, ZeroDivisionError, FloatingPointError) as error:
        raise TrackingDesignError(
            f"the Riccati sweep broke down ({type(error).__name__}: {error})"
        ) from error
    if not np.all(np.isfinite(controller.gains)):
        raise TrackingDesignError("the Riccati sweep gave non-finite gains")
    return controller


def _design(
    plant: Plant,
    reference: Trajectory,
    weights: TrackingWeights | None,
    max_step_s: float,
    gain_change: float,
    gains_at_samples: bool,
) -> TrackingController:
    w = weights or TrackingWeights()
    t = np.asarray(reference.t_s, dtype=float)
    m = plant.actuators.size
    max_controls = np.asarray(plant.actuators.max_controls, dtype=float)
    scale = control_scale(max_controls, reference.controls, t) * w.control_fraction
    Q = w.state_weight
    R = 1.0 / scale**2
    hold = hold_controls(plant.dynamics, reference)
    if len(t) < 2:
        gains = np.zeros((len(t), m, ERROR_SIZE))
        return TrackingController(
            reference, t, gains, max_controls, w, scale, hold, current_ned=plant.current_ned
        )
    grid = design_grid(t, max(max_step_s, float(t[-1] - t[0]) / MAX_DESIGN_STEPS))
    h = np.diff(grid)
    n_steps = len(h)
    # the error dynamics linearised at the start of each step (ZOH over the step), and
    # on the continuation after the end with the holding controls (at rest, or a
    # straight run: either is time-invariant in the body-frame error, so the terminal
    # cost is that of holding it for ever)
    after = continued_state(reference, 0.0)

    def linearised(steps: NDArray[np.intp]) -> tuple[Array, Array]:
        """``A, B`` at design steps ``steps`` (index ``n_steps``: the continuation)."""
        x, u = interpolate_reference(reference, grid[np.minimum(steps, n_steps - 1)])
        x[steps == n_steps], u[steps == n_steps] = after, hold
        return error_jacobians(plant.dynamics, x, u)

    # everything at once for a reference of up to DESIGN_CHUNK steps; a longer one (a
    # survey's 6250 s transect: 125 000 steps, 588 MiB of arrays at once) is linearised,
    # discretised and swept a chunk at a time, backwards, which gives the same gains
    everything = np.arange(n_steps + 1)
    A_all, B_all = linearised(everything) if n_steps <= DESIGN_CHUNK else (None, None)

    def at(steps: NDArray[np.intp]) -> tuple[Array, Array]:
        if A_all is not None and B_all is not None:
            return A_all[steps], B_all[steps]
        return linearised(steps)

    # the sweep on the reachable subspace only (coordinates z = T^T e, see the module
    # docstring); T is orthonormal, so the weights become T^T diag(Q) T.  T comes from
    # at most 200 linearisations spread over the steps and the continuation
    spread = np.unique(np.linspace(0, n_steps, min(200, n_steps + 1)).round().astype(int))
    T = reachable_subspace(*at(spread), points=len(spread))
    Q_z, R_z = T.T @ np.diag(Q) @ T, R
    terminal, hold_z = _terminal(at(np.array([n_steps])), T, Q_z, R_z, max_step_s)
    # the gains wanted: at the samples only (the gain designed for the step that starts
    # there): a client's integrator stops (or restarts) at every sample and every gain
    # time, and gain times between the samples doubled the closed loop's stops for
    # 1e-7 m of accuracy (bench/bench_tracking.py, part 3)
    # (``gains_at_samples=False`` keeps every design point a candidate, for comparison)
    wanted = np.searchsorted(grid, t) if gains_at_samples else everything
    wanted_gains = _swept_gains(at, h, wanted, T, (Q_z, R_z, terminal), hold_z[0] @ T.T)
    keep = compress_gains(wanted_gains, gain_change)
    if wanted[keep[-1]] != n_steps:
        keep = np.append(keep, len(wanted) - 1)  # the hold gain from the end on
    growth = _growth(at(np.arange(0, n_steps, max(1, n_steps // 64)))[0], T)
    return TrackingController(
        reference,
        grid[wanted[keep]],
        wanted_gains[keep],
        max_controls,
        w,
        scale,
        hold,
        *growth,
        current_ned=np.array(plant.current_ned, dtype=float),
    )


def _swept_gains(
    at: Callable[[NDArray[np.intp]], tuple[Array, Array]],
    h: Array,
    wanted: NDArray[np.intp],
    T: Array,
    costs: tuple[Array, Array, Array],
    hold_gain: Array,
) -> Array:
    """The gains ``(len(wanted), m, 12)`` at the design steps ``wanted`` (index
    ``len(h)``: the hold gain from the end on), swept backwards from the terminal cost
    ``DESIGN_CHUNK`` steps at a time (``at``: the steps' ``A, B``; ``costs = (Q_z,
    R_z, terminal)`` on the reachable coordinates ``T``)."""
    Q_z, R_z, P = costs
    n_steps = len(h)
    wanted_gains = np.empty((len(wanted), *hold_gain.shape))
    wanted_gains[wanted == n_steps] = hold_gain
    for stop in range(n_steps, 0, -DESIGN_CHUNK):
        steps = np.arange(max(0, stop - DESIGN_CHUNK), stop)
        A, B = at(steps)
        Phi, Gamma = zero_order_hold(A, B, h[steps])
        gains_z, P = riccati_sweep(T.T @ Phi @ T, T.T @ Gamma, h[steps], Q_z, R_z, P)
        inside = (wanted >= steps[0]) & (wanted < stop)
        wanted_gains[inside] = gains_z[wanted[inside] - steps[0]] @ T.T
    return wanted_gains


def _terminal(
    hold_jacobians: tuple[Array, Array], T: Array, Q_z: Array, R_z: Array, step_s: float
) -> tuple[Array, Array]:
    """The terminal cost of holding the end for ever (the reachable coordinates ``T``,
    steps of ``step_s``) and the gain that holds it, from the continuation's ``A, B``."""
    h_hold = np.array([step_s])
    Phi_hold, Gamma_hold = zero_order_hold(*hold_jacobians, h_hold)
    Phi_hold_z, Gamma_hold_z = T.T @ Phi_hold @ T, T.T @ Gamma_hold
    terminal = hold_cost(Phi_hold_z[0], Gamma_hold_z[0], Q_z * step_s, R_z * step_s)
    hold_z = riccati_sweep(Phi_hold_z, Gamma_hold_z, h_hold, Q_z, R_z, terminal)[0]
    return terminal, hold_z


def _growth(A_probe: Array, T: Array) -> tuple[float, int, float]:
    """The open-loop error dynamics' largest growth rate (1/s) at the probed steps, the
    number of directions outside the reachable subspace ``T`` and their growth rate."""
    growth = float(np.linalg.eigvals(A_probe).real.max())
    U, _, _ = np.linalg.svd(T, full_matrices=True)
    complement = U[:, T.shape[1] :]
    uncontrolled = (
        float(np.linalg.eigvals(complement.T @ A_probe @ complement).real.max())
        if complement.shape[1]
        else 0.0
    )
    return growth, complement.shape[1], uncontrolled
