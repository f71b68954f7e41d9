"""The closed loop simulated as a client flies it: CVODES on the full dynamics with the
feedback ``u = clip(u_r - K_k e, -max_controls, max_controls)`` evaluated continuously.

On the ``k``-th interval ``[t_k, t_k+1]`` of the reference's samples the reference
state and feedforward are the linear interpolations of samples ``k`` and ``k+1``
(quaternion normalised), and ``K_k`` holds: exactly the law of
:class:`tracking.lqr.TrackingController`.  One CVODES integrator over the grid of
sample and gain times takes each interval's data (its sample interval's end points, the
gain) as casadi's piecewise-constant integrator input, so the whole run is one call
into compiled code; it restarts at every grid time, where the gain or the
interpolation's slope changes.

The states come at the sample times; deviations, control peaks and saturation are
measured there.
"""

from __future__ import annotations

import re
from collections import OrderedDict
from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.dynamics import CASADI_BUILD_LOCK, STATE_SIZE, DynamicsModel, _content_key
from tracking.errors import ERROR_SIZE, error_state_casadi
from tracking.lqr import TrackingController

Array = NDArray[np.float64]

_RUNS: OrderedDict[tuple[object, ...], ca.Function] = OrderedDict()
_CACHED = 32
# CVODES steps allowed per interval: a tracked run takes a handful; more means the
# closed loop is blowing up, and the run should say so rather than grind on
MAX_STEPS = 2_000


def _run_function(
    model: DynamicsModel, times: tuple[float, ...], rtol: float, atol: float
) -> ca.Function:
    """CVODES over the whole reference: ``x0`` and the per-interval inputs ``U`` (one
    column per interval ``k``: ``(t_k, h_k, x_k[13], x_k1[13], u_k[m], u_k1[m],
    vec(K_k)[12 m])``, piecewise constant, which is casadi's ``u`` input of an
    integrator) and ``p = (max_controls[m], current_ned[3])``; states at the sample
    times.  The integrator restarts at every sample (the gain and the interpolation
    kink there) without leaving compiled code."""
    key = (_content_key(model.vehicle, model.actuators), times, rtol, atol)
    with CASADI_BUILD_LOCK:
        run = _RUNS.get(key)
        if run is not None:
            _RUNS.move_to_end(key)
            return run
        run = _build_run(model, times, rtol, atol)
        _RUNS[key] = run
        if len(_RUNS) > _CACHED:
            _RUNS.popitem(last=False)
        return run


def _build_run(
    model: DynamicsModel, times: tuple[float, ...], rtol: float, atol: float
) -> ca.Function:
    m = model.actuators.size
    x = ca.SX.sym("x", STATE_SIZE)
    t = ca.SX.sym("t")
    tk = ca.SX.sym("t_k")
    h = ca.SX.sym("h")
    xa = ca.SX.sym("x_k", STATE_SIZE)
    xb = ca.SX.sym("x_k1", STATE_SIZE)
    ua = ca.SX.sym("u_k", m)
    ub = ca.SX.sym("u_k1", m)
    gain = ca.SX.sym("K", m, ERROR_SIZE)
    bound = ca.SX.sym("max_controls", m)
    current = ca.SX.sym("current_ned", 3)
    tau = (t - tk) / h
    x_ref = (1 - tau) * xa + tau * xb
    u_ref = (1 - tau) * ua + tau * ub
    u = ca.fmin(ca.fmax(u_ref - gain @ error_state_casadi(x, x_ref), -bound), bound)
    dae = {
        "x": x,
        "t": t,
        "u": ca.vertcat(tk, h, xa, xb, ua, ub, ca.vec(gain)),
        "p": ca.vertcat(bound, current),
        "ode": model.function(x, u, current),
    }
    options = {
        "abstol": atol,
        "reltol": rtol,
        "linear_multistep_method": "adams",
        "nonlinear_solver_iteration": "functional",
        "max_num_steps": MAX_STEPS,
    }
    return ca.integrator("closed_loop", "cvodes", dae, times[0], list(times[1:]), options)


@dataclass(frozen=True)
class ClosedLoopRun:
    """States ``(N, 13)`` at the reference's sample times ``t_s`` (quaternions
    normalised), or ``success`` False with the integrator's reason."""

    t_s: Array
    states: Array
    success: bool
    message: str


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
    ref = controller.reference
    t = np.asarray(ref.t_s, dtype=float)
    x_start = np.asarray(x0, dtype=float).reshape(STATE_SIZE)
    if len(t) < 2:
        return ClosedLoopRun(t, x_start[None, :], True, "ok")
    # intervals: between consecutive sample or gain times; on each, the containing
    # sample interval's end points and the gain that holds
    times = np.union1d(t, controller.t_s[(controller.t_s > t[0]) & (controller.t_s < t[-1])])
    starts = times[:-1]
    k = np.clip(np.searchsorted(t, starts, side="right") - 1, 0, len(t) - 2)
    g = controller.gain_index(starts)
    m = model.actuators.size
    n = len(starts)
    states, controls = ref.states, ref.controls
    K = np.asarray(controller.gains[g], dtype=float)  # (n, m, 12), column-major vec below
    bounds = np.where(
        np.isfinite(controller.max_controls), controller.max_controls, np.finfo(float).max
    )
    U = np.concatenate(
        [
            t[None, k],
            (t[k + 1] - t[k])[None, :],
            states[k].T,
            states[k + 1].T,
            controls[k].T.reshape(m, n),
            controls[k + 1].T.reshape(m, n),
            K.transpose(0, 2, 1).reshape(n, ERROR_SIZE * m).T,
        ]
    )
    p = np.concatenate([bounds, np.asarray(current_ned, dtype=float).reshape(3)])
    run = _run_function(model, tuple(float(v) for v in times), rtol, atol)
    try:
        out = np.asarray(run(x0=x_start, p=p, u=U)["xf"]).T
    except RuntimeError as error:  # CVODES gave up (a blow-up, too many steps)
        flag = re.search(r'CVode returned "([^"]+)"', str(error))
        why = flag.group(1) if flag else str(error).splitlines()[-1]
        return ClosedLoopRun(t, np.full((len(t), STATE_SIZE), np.nan), False, f"CVODES: {why}")
    # the states at the sample times
    x_all = np.vstack([x_start[None, :], out])[np.searchsorted(times, t)]
    if not np.all(np.isfinite(x_all)):
        return ClosedLoopRun(t, x_all, False, "the closed-loop state became non-finite")
    x_all[:, 3:7] /= np.linalg.norm(x_all[:, 3:7], axis=1, keepdims=True)
    return ClosedLoopRun(t, x_all, True, "ok")
