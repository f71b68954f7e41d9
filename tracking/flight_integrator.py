"""Closed-loop flights in compiled code: an embedded Runge-Kutta pair with error control
(Dormand and Prince's 8(5,3) by default, their 5(4) beside it; first stage same as
last) in numba, stepping the closed loop hold interval by hold interval, its right-hand
side the C that casadi generates for :func:`tracking.closed_loop._closed_loop_dae`
(:mod:`tracking.compiled_rhs`), called through a function pointer without leaving
machine code.

Why this and not CVODES.  The law ``u = clip(u_r - K e, -max_controls,
max_controls)`` has a kink or a jump at every sample and gain time (the interpolation's
slope, the gain), and is one smooth function of ``(t, x)`` in between (the clip apart,
which the error control meets like any other loss of smoothness).  CVODES, a multistep
method, carries its history across those times and pays for it in failed error tests
and cut orders (489 of the straight plan's 1820 steps); a one-step method has no
history to lose: each interval starts from its own first stage (shared with the last
stage before where the gain does not change: the law is continuous to the bit there).
The kink or the step sets off the closed loop's fast modes, so an interval's first step
is at most the one proposed after the previous interval's first step, and the steps
grow through the interval.  On the straight plan one step of DOP853 covers each hold
interval.

Each case (plant, start, current) is flown alone with its own steps and error control,
all cases of a plan in one call; a case that blows up fails alone.  The error norm is
the root mean square over the 13 states of the local error over ``atol + rtol |x|``,
as CVODES's (and, for 8(5,3), Hairer's combination of its two estimates, as scipy's
DOP853); the state's quaternion is integrated as it is and normalised at the samples
(:func:`tracking.closed_loop.sampled_run`), as CVODES's flight does.  The grid is flown
``FLIGHT_CHUNK`` intervals at a time, carrying the state, the last stage and the step
proposals across, so that the memory of a flight is its result's whatever its length.

Where there is no C compiler (or the plants' library is not built yet: it is compiled
in the background from a plant's third flight), :func:`fly_compiled` answers ``None``
and the verification flies CVODES as before
(:func:`tracking.closed_loop.simulate_flights`).

The function pointer is called through a numba intrinsic (a cast of the address to
casadi's ``int f(const double**, double**, long long*, double*, int)``), so that the
compiled integrator is one machine-code function for every library (numba caches it on
disk, ``cache=True``) rather than one compiled per library with the address inside.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, cast

import numba
import numpy as np
from llvmlite import ir
from numba import types
from numba.extending import intrinsic
from numpy.typing import NDArray

from models.dynamics import CASADI_BUILD_LOCK, STATE_SIZE, DynamicsModel, _content_key
from tracking.closed_loop import (
    ClosedLoopRun,
    Flight,
    _closed_loop_dae,
    flight_grid,
    flight_times,
    interval_data,
    sampled_run,
)
from tracking.compiled_rhs import compiled_library, forget_library
from tracking.lqr import TrackingController

Array = NDArray[np.float64]

# steps (accepted or rejected) allowed per hold interval: a tracked flight takes one to
# a few; thousands mean the closed loop is blowing up (CVODES's MAX_STEPS likewise)
MAX_STEPS = 2_000
# the rtol of the verification's compiled flights (atol the same): against an
# independent DOP853 flight at rtol 1e-10, the test plans end within 1e-6 m (measured in
# tests/tracking/test_flight_integrator.py)
RTOL = 1e-9
METHOD = "dop853"
# hold intervals flown per call: their data (8 (28 + 14 m) bytes each) and the states at
# the grid times are held for one chunk at a time
FLIGHT_CHUNK = 4096

OK, TOO_MUCH_WORK, NOT_FINITE, STEP_UNDERFLOW, RHS_FAILED = 0, 1, 2, 3, 4
_MESSAGES = {
    TOO_MUCH_WORK: f"compiled flight: more than {MAX_STEPS} steps in a hold interval "
    "(the closed loop is blowing up)",
    NOT_FINITE: "the closed-loop state became non-finite",
    STEP_UNDERFLOW: "compiled flight: the step size fell below the time's resolution",
    RHS_FAILED: "compiled flight: the right-hand side failed",
}


@intrinsic
def _call_casadi(
    typingctx: Any, fn: Any, arg: Any, res: Any, iw: Any, w: Any
) -> Any:  # pragma: no cover - compiled
    """``fn(arg, res, iw, w, 0)`` for a casadi-generated C function at address ``fn``
    (the other arguments: addresses of its argument and result pointer arrays and of
    its integer and real work)."""
    if not all(isinstance(a, types.Integer) for a in (fn, arg, res, iw, w)):
        return None
    signature = types.int32(fn, arg, res, iw, w)

    def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
        pointer = ir.IntType(8).as_pointer()
        function = ir.FunctionType(ir.IntType(32), [pointer] * 4 + [ir.IntType(32)])
        callee = builder.inttoptr(args[0], function.as_pointer())
        cast = [builder.inttoptr(a, pointer) for a in args[1:]]
        return builder.call(callee, [*cast, ir.Constant(ir.IntType(32), 0)])

    return signature, codegen


# what the compiled code calls it as (an intrinsic's Python signature has the typing
# context first, which mypy would otherwise read as an argument)
_call = cast(Callable[[int, int, int, int, int], int], _call_casadi)


class _Pair:
    """An explicit embedded Runge-Kutta pair in first-same-as-last form: ``c (s,)`` and
    ``a (s, s - 1)``, whose last row is the weights of the solution (so the last stage
    is the right-hand side at the step's end, the next step's first); the error
    weights ``e (s,)`` (and ``e3``, the second estimate of Dormand and Prince's 8(5,3),
    zero for a plain pair); the step control's exponent (one over the estimate's order
    plus one)."""

    def __init__(self, c: Array, a: Array, e: Array, e3: Array | None, exponent: float) -> None:
        self.c, self.a, self.e = c, a, e
        self.e3 = np.zeros_like(e) if e3 is None else e3
        self.combined = e3 is not None
        self.exponent = exponent


def _dopri5() -> _Pair:
    """Dormand and Prince's 5(4) (Hairer, Norsett and Wanner, Solving ODEs I, II.5)."""
    c = np.array([0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0])
    a = np.zeros((7, 6))
    a[1, :1] = [1 / 5]
    a[2, :2] = [3 / 40, 9 / 40]
    a[3, :3] = [44 / 45, -56 / 15, 32 / 9]
    a[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
    a[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
    a[6, :6] = [35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
    # the fifth-order weights less the fourth-order ones
    e = np.array([71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40])
    return _Pair(c, a, e, None, 1 / 5)


def _dop853() -> _Pair:
    """Dormand and Prince's 8(5,3), the coefficients as scipy's DOP853 holds them."""
    from scipy.integrate._ivp import dop853_coefficients as d

    stages = d.N_STAGES  # 12, and the solution's end as the 13th
    c = np.append(d.C[:stages], 1.0)
    a = np.zeros((stages + 1, stages))
    a[:stages, :stages] = d.A[:stages, :stages]
    a[stages] = d.B
    return _Pair(c, a, np.asarray(d.E5), np.asarray(d.E3), 1 / 8)


PAIRS = {"dopri5": _dopri5(), "dop853": _dop853()}


# inlined at numba's level (as the single kernel was): called as functions, the helpers
# cost 9 % of a flight (3.11 against 2.85 ms on the straight plan), inlined 0.96 of it
@numba.njit(cache=True, nogil=True, inline="always")
def _rhs(call: Any, t: float, x: Array, k: Array) -> bool:  # pragma: no cover - compiled
    """``k = f(t, x)`` through casadi's C function; ``call``: its address, argument and
    result pointer arrays, integer and real work, and the arrays its arguments ``t``,
    ``x`` and result point at (a tuple: numba passes it without boxing).  Whether the
    function succeeded."""
    fn, argv, resv, iw, w, t_in, x_in, out = call
    t_in[0] = t
    x_in[:] = x
    flag = _call(fn, argv.ctypes.data, resv.ctypes.data, iw.ctypes.data, w.ctypes.data)
    k[:] = out
    return flag == 0


@numba.njit(cache=True, nogil=True, inline="always")
def _try_step(
    call: Any, pair: Any, t: float, h: float, y: Array, K: Array, work: Any, scales: Any
) -> float:  # pragma: no cover - compiled
    """One step of the pair from ``(t, y)`` with ``K[0] = f(t, y)``: the stages in ``K``,
    the solution in ``work[0]`` (``work[1]``: the stages' states), and the error norm
    (``inf`` where a stage failed or is not finite).  ``scales = (rtol, atol, exponent,
    combined)``."""
    c, a, e, e3 = pair
    rtol, atol, _, combined = scales
    y_new, y_stage = work
    stages = a.shape[0]
    S = y.shape[0]
    for s in range(1, stages):
        for i in range(S):
            acc = 0.0
            for r in range(s):
                acc += a[s, r] * K[r, i]
            y_stage[i] = y[i] + h * acc
        if s == stages - 1:
            y_new[:] = y_stage
        if not _rhs(call, t + c[s] * h, y_stage, K[s]):
            return np.inf
    err = 0.0
    err3 = 0.0
    for i in range(S):
        local = 0.0
        local3 = 0.0
        for r in range(stages):
            local += e[r] * K[r, i]
            local3 += e3[r] * K[r, i]
        scale = atol + rtol * max(abs(y[i]), abs(y_new[i]))
        err += (local / scale) ** 2
        err3 += (local3 / scale) ** 2
    if not combined:
        err = abs(h) * np.sqrt(err / S)
    elif err > 0.0 or err3 > 0.0:
        # Hairer's estimate for 8(5,3): the fifth-order error, damped where the
        # third-order one says the step is far from the asymptotic regime (as scipy's
        # DOP853 computes it)
        err = abs(h) * err / np.sqrt((err + 0.01 * err3) * S)
    return err if np.isfinite(err) else np.inf


@numba.njit(cache=True, nogil=True)
def _fly_interval(
    call: Any,
    pair: Any,
    span: Any,
    y: Array,
    K: Array,
    steps: Any,
    counts: NDArray[np.int64],
    scales: Any,
) -> int:  # pragma: no cover - compiled
    """Step ``y`` (``K[0] = f`` there) over the hold interval ``span = (t, t_end)``:
    ``steps = (h_next, h_first, work)`` in and out (the proposed step, the one proposed
    after the previous interval's first step, and two work states), ``counts =
    [accepted, rejected]``; ``scales = (rtol, atol, exponent, combined, max_steps)``.
    ``OK`` or the failure."""
    t, t_end = span
    stages = pair[1].shape[0]
    exponent = scales[2]
    max_steps = scales[4]
    proposals, work = steps
    y_new = work[0]
    h_next, h_first = proposals[0], proposals[1]
    first = True
    tries = 0
    while t < t_end:
        tries += 1
        if tries > max_steps:
            return TOO_MUCH_WORK
        last = h_next >= t_end - t
        h = t_end - t if last else h_next
        if h <= 1e-15 * max(1.0, abs(t)) and not last:
            return STEP_UNDERFLOW
        err = _try_step(call, pair, t, h, y, K, work, scales[:4])
        if not np.isfinite(err):
            # a stage left the domain (or the numbers): a much shorter step
            counts[1] += 1
            h_next = 0.2 * h
        elif err <= 1.0:
            counts[0] += 1
            t = t_end if last else t + h
            y[:] = y_new
            K[0] = K[stages - 1]  # first same as last
            factor = 0.9 * err**-exponent if err > 0.0 else 10.0
            grown = h * min(10.0, max(0.2, factor))
            # a last step cut short to the interval's end says little of the steps
            # that follow: not grown from it
            h_next = max(grown, h_next) if h < h_next else grown
            if first:
                h_first = h_next
                first = False
        else:
            counts[1] += 1
            h_next = h * max(0.2, 0.9 * err**-exponent)
        proposals[0], proposals[1] = h_next, h_first
    for i in range(y.shape[0]):
        if not np.isfinite(y[i]):
            return NOT_FINITE
    return OK


@numba.njit(cache=True, nogil=True)
def _fly_case(
    call: Any,
    pair: Any,
    times: Array,
    data: Array,
    y: Array,
    K: Array,
    steps: Array,
    grid: Any,
) -> tuple[int, Array, NDArray[np.int64]]:  # pragma: no cover - compiled
    """One case over the intervals ``j`` from ``first_interval`` on (``grid =
    (first_interval, gain_start, scales)``): the casadi call's ``u`` (its last array,
    ``call[3]``'s pointee) set to each interval's data; ``y``, ``K[0]`` and ``steps``
    carried in and out.  The status, the states at the grid times and the steps'
    counts per interval."""
    first_interval, gain_start, scales = grid
    n = times.shape[0] - 1
    S = y.shape[0]
    u_in = call[8]
    states = np.full((n + 1, S), np.nan)
    counts = np.zeros((n, 2), dtype=np.int64)
    states[first_interval] = y
    if steps[0] <= 0.0:  # the start: the first interval cuts it, its error test too
        steps[0] = times[n] - times[0]
        steps[1] = steps[0]
    inner = call[:8]
    work = (np.empty(S), np.empty(S))
    for j in range(first_interval, n):
        # the first stage afresh where the gain changes; where it does not, the law is
        # continuous to the last bit (the interpolation at tau = 1 of one sample
        # interval is the next one's at tau = 0: (1 - 1) x_k + 1 x_k1 = x_k1), and the
        # last stage of the previous interval is this one's first
        fresh = j == 0
        if not fresh:
            for i in range(gain_start, data.shape[1]):
                if data[j, i] != data[j - 1, i]:
                    fresh = True
                    break
        u_in[:] = data[j]
        if fresh and not _rhs(inner, times[j], y, K[0]):
            return RHS_FAILED, states, counts
        # just after a sample or gain time the local error is larger than at the end
        # of the interval before: the kink of the interpolation or the gain's step sets
        # off the closed loop's fast modes, which die out within the interval
        # (measured on the schema's plan: the first step at the proposal carried over
        # failed its test, err 2 to 4, in every interval, the steps then growing
        # through it).  So an interval's first step is at most the one proposed after
        # the previous interval's first step
        if j > 0:  # (j is 1 or more in a chunk that goes on)
            steps[0] = min(steps[0], steps[1])
        span = (times[j], times[j + 1])
        failed = _fly_interval(inner, pair, span, y, K, (steps, work), counts[j], scales)
        if failed != OK:
            return failed, states, counts
        states[j + 1] = y
    return OK, states, counts


@numba.njit(cache=True, nogil=True)
def fly_intervals(
    libraries: Any,
    times: Array,
    data: Array,
    params: Array,
    carried: Any,
    first_interval: int,
    pair: Any,
    scales: Any,
) -> tuple[Array, NDArray[np.int64]]:  # pragma: no cover - compiled
    """Fly each of ``F`` cases over the hold intervals ``[times[j], times[j+1]]`` (s),
    ``j`` from ``first_interval`` (0, or 1 to go on from a previous call whose last
    interval is this one's first, given for its data only).

    ``libraries = (functions, sizes)``: ``functions (F,)`` the address of each case's
    casadi function ``(t, x[13], p, u) -> xdot[13]``, ``sizes (F, 4)`` its work sizes
    (``sz_arg, sz_res, sz_iw, sz_w``);
    ``data (n, nu)``: interval ``j``'s input ``u`` (C order, one row an interval);
    ``params (F, np)``: each case's ``p``.  ``carried = (y_io, k_io, carry, status)``,
    from call to call, in and out: ``y_io (F, 13)`` the states at
    ``times[first_interval]``, ``k_io (F, 13)`` the right-hand sides there (read when
    going on), ``carry (F, 2)`` the proposed step and the proposed first step of a law
    (0: none yet), ``status (F,)`` ``OK`` or the failure (a failed case is not flown
    on).  ``pair = (c, a, e, e3)`` (:class:`_Pair`); ``scales = (rtol, atol, exponent,
    combined, max_steps, gain_start)``, ``gain_start`` where the gain begins in a row
    of ``data``.  Tuples, not objects: a numba kernel takes arrays and numbers.
    Returns the states ``(F, n + 1, 13)`` at the grid times (``nan`` where not flown)
    and the accepted and rejected steps in each interval ``(F, n, 2)``."""
    y_io, k_io, carry, status = carried
    functions, sizes = libraries
    F = y_io.shape[0]
    n = times.shape[0] - 1
    S = y_io.shape[1]
    out_states = np.full((F, n + 1, S), np.nan)
    counts = np.zeros((F, n, 2), dtype=np.int64)
    K = np.empty((pair[1].shape[0], S))
    y = np.empty(S)
    t_in = np.empty(1)
    x_in = np.empty(S)
    res = np.empty(S)
    u_in = np.empty(data.shape[1])
    grid = (first_interval, scales[5], scales[:5])
    for f in range(F):
        if status[f] != OK:
            continue
        argv = np.zeros(max(sizes[f, 0], 4), dtype=np.intp)
        resv = np.zeros(max(sizes[f, 1], 1), dtype=np.intp)
        iw = np.zeros(max(sizes[f, 2], 1), dtype=np.int64)
        w = np.zeros(max(sizes[f, 3], 1))
        p_in = params[f].copy()
        argv[0] = t_in.ctypes.data
        argv[1] = x_in.ctypes.data
        argv[2] = p_in.ctypes.data
        argv[3] = u_in.ctypes.data
        resv[0] = res.ctypes.data
        # p_in in the tuple too: numba frees an array after its last use, and casadi
        # reads it through argv's address (without it, a chunk's flight read freed
        # memory for its bounds and current: a test of chunked flights caught it)
        call = (functions[f], argv, resv, iw, w, t_in, x_in, res, u_in, p_in)
        y[:] = y_io[f]
        K[0] = k_io[f]
        steps = carry[f].copy()
        failed, states, counts[f] = _fly_case(call, pair, times, data, y, K, steps, grid)
        if failed != OK:
            status[f] = failed
            continue
        out_states[f] = states
        y_io[f] = y
        k_io[f] = K[0]
        carry[f] = steps
    return out_states, counts


def _kernel_arguments(pair: _Pair, rtol: float, atol: float, m: int) -> tuple[Any, Any]:
    """The pair and the step control as :func:`fly_intervals` takes them."""
    scales = (
        float(rtol),
        float(atol),
        float(pair.exponent),
        bool(pair.combined),
        MAX_STEPS,
        _gain_start(m),
    )
    return (pair.c, pair.a, pair.e, pair.e3), scales


def _gain_start(m: int) -> int:
    """Where the gain begins in an interval's data of :func:`flight_grid` (``m``
    inputs): after ``t_k, h_k``, two states and two feedforwards."""
    return 2 + 2 * STATE_SIZE + 2 * m


class _Library:
    """A compiled right-hand side loaded by ctypes: its function's address and work
    sizes.  The handle stays loaded as long as the process (libraries are few)."""

    def __init__(self, path: Path) -> None:
        self.handle = ctypes.CDLL(str(path))
        function = self.handle.closed_loop_rhs
        self.address = int(ctypes.cast(function, ctypes.c_void_p).value or 0)
        work = self.handle.closed_loop_rhs_work
        sizes = [ctypes.c_longlong() for _ in range(4)]
        work.restype = ctypes.c_int
        if work(*(ctypes.byref(v) for v in sizes)) != 0 or not self.address:
            raise OSError(f"{path}: no closed_loop_rhs in it")
        self.sizes = [int(v.value) for v in sizes]
        # the intrinsic calls it with doubles and 8-byte integers (casadi_real and
        # casadi_int, double and long long by default): the library says which
        int_size = self.handle.closed_loop_rhs_casadi_int_size
        real_size = self.handle.closed_loop_rhs_casadi_real_size
        if (int_size(), real_size()) != (8, 8):
            raise OSError(f"{path}: casadi_int or casadi_real is not 8 bytes")
        self.path = path


_libraries: dict[str, _Library] = {}
_libraries_lock = threading.Lock()


def _library(model: DynamicsModel, *, wait: bool, perturbed: bool = False) -> _Library | None:
    """The compiled single-plant right-hand side of ``model`` (the graph CVODES flies
    a single flight on; ``perturbed``: the one with a model error's parameters, which
    flies every model of the uncertainty box), or ``None`` (not compiled yet, no
    compiler, not loadable)."""
    key = (_content_key(model.vehicle, model.actuators), (perturbed,))
    with CASADI_BUILD_LOCK:
        graph = _closed_loop_dae((model,), (perturbed,))
    found = compiled_library(key, graph, wait=wait)
    if found is None:
        return None
    path, digest = found
    with _libraries_lock:
        library = _libraries.get(digest)
        if library is None:
            try:
                library = _libraries[digest] = _Library(path)
            except (OSError, AttributeError):
                forget_library(digest)
                return None
    return library


def compile_flights(models: Sequence[DynamicsModel], *, perturbed: bool = False) -> bool:
    """Compile (or load) each plant's right-hand side now (``perturbed``: its model
    errors' one too, which the uncertainty box flies): whether all are ready."""
    flags = (False, True) if perturbed else (False,)
    return all(
        _library(model, wait=True, perturbed=flag) is not None for model in models for flag in flags
    )


def _libraries_of(flights: Sequence[Flight], wait: bool) -> list[_Library] | None:
    """Each flight's library, or ``None`` where one is not built: one library per
    distinct plant (each counts once toward its compilation), the perturbed flights (the
    uncertainty box) one more for all of them."""
    by_plant: dict[object, _Library] = {}
    keys = []
    for flight in flights:
        perturbed = flight.perturbation is not None
        key = (_content_key(flight.model.vehicle, flight.model.actuators), perturbed)
        keys.append(key)
        if key not in by_plant:
            library = _library(flight.model, wait=wait, perturbed=perturbed)
            if library is None:
                return None
            by_plant[key] = library
    return [by_plant[key] for key in keys]


def fly_compiled(
    controller: TrackingController,
    flights: Sequence[Flight],
    *,
    rtol: float = RTOL,
    atol: float | None = None,
    wait: bool = False,
    method: str = METHOD,
) -> list[ClosedLoopRun] | None:
    """Fly ``controller`` on each of ``flights`` with the compiled integrator (the pair
    ``method`` of :data:`PAIRS`): the states at the reference's sample times, as
    :func:`tracking.closed_loop.simulate_flights` gives them, or ``None`` where a
    plant's right-hand side is not compiled (``wait``: compile it now rather than in
    the background)."""
    pair = PAIRS[method]
    flights = tuple(flights)
    if not flights:
        return []
    ref = controller.reference
    t = np.asarray(ref.t_s, dtype=float)
    if len(t) < 2:
        return [
            sampled_run(t, np.asarray(f.x0, dtype=float).reshape(1, STATE_SIZE).copy())
            for f in flights
        ]
    libraries = _libraries_of(flights, wait)
    if libraries is None:
        return None
    m = flights[0].model.actuators.size
    times = flight_times(controller)
    n = len(times) - 1
    F = len(flights)
    functions = np.array([lib.address for lib in libraries], dtype=np.intp)
    sizes = np.array([lib.sizes for lib in libraries], dtype=np.int64)
    _, bounds = interval_data(controller, times, m, 0, 0)
    params = _params(bounds, flights)
    y = np.array([np.asarray(f.x0, dtype=float).reshape(STATE_SIZE) for f in flights])
    k = np.zeros_like(y)
    carry = np.zeros((F, 2))
    status = np.zeros(F, dtype=np.int64)
    at_samples = np.searchsorted(times, t)  # where each sample is on the grid
    kernel = _kernel_arguments(pair, rtol, rtol if atol is None else atol, m)
    sampled = np.empty((F, len(t), STATE_SIZE))
    sampled[:, 0] = y
    # the grid in chunks of FLIGHT_CHUNK intervals: the intervals' data and the states
    # at the grid times are held for one chunk at a time, whatever the duration
    for lo in range(0, n, FLIGHT_CHUNK):
        hi = min(n, lo + FLIGHT_CHUNK)
        first = 0 if lo == 0 else 1  # going on: the previous interval's data too
        U, _ = interval_data(controller, times, m, lo - first, hi)
        states, _ = fly_intervals(
            (functions, sizes),
            times[lo - first : hi + 1],
            np.ascontiguousarray(U.T),
            params,
            (y, k, carry, status),
            first,
            *kernel,
        )
        inside = (at_samples > lo) & (at_samples <= hi)
        sampled[:, inside] = states[:, at_samples[inside] - (lo - first)]
    return [_run(t, sampled[i], int(status[i])) for i in range(F)]


def _run(t: Array, states: Array, status: int) -> ClosedLoopRun:
    """A case's run from its states at the samples (a view of all cases' array, not
    copied) and its status."""
    if status != OK:
        nan = np.full((len(t), STATE_SIZE), np.nan)
        return ClosedLoopRun(t, nan, False, _MESSAGES[status])
    return sampled_run(t, states)


def _params(bounds: Array, flights: Sequence[Flight]) -> Array:
    """Each flight's ``p`` (one row a flight): the bounds, its current and its model
    error's parameters, zero-padded to the longest (a library reads its own only)."""
    rows = [
        np.concatenate(
            [
                bounds,
                np.asarray(f.current_ned, dtype=float).reshape(3),
                np.zeros(0) if f.perturbation is None else np.asarray(f.perturbation, float),
            ]
        )
        for f in flights
    ]
    width = max(len(r) for r in rows)
    return np.array([np.pad(r, (0, width - len(r))) for r in rows])


def flight_steps(
    controller: TrackingController,
    flights: Sequence[Flight],
    rtol: float = RTOL,
    method: str = METHOD,
) -> NDArray[np.int64]:
    """Accepted and rejected steps ``(F, n, 2)`` of each compiled flight in each
    interval (for the benchmarks); the libraries must be built
    (:func:`compile_flights`)."""
    pair = PAIRS[method]
    libraries = [
        _library(f.model, wait=True, perturbed=f.perturbation is not None) for f in flights
    ]
    if any(lib is None for lib in libraries):
        raise RuntimeError("no compiled right-hand side")
    m = flights[0].model.actuators.size
    times, U, bounds = flight_grid(controller, m)
    params = _params(bounds, flights)
    y = np.array([np.asarray(f.x0, dtype=float) for f in flights])
    carried = (y, np.zeros_like(y), np.zeros((len(flights), 2)), np.zeros(len(y), dtype=np.int64))
    _, counts = fly_intervals(
        (
            np.array([lib.address for lib in libraries if lib], dtype=np.intp),
            np.array([lib.sizes for lib in libraries if lib], dtype=np.int64),
        ),
        times,
        np.ascontiguousarray(U.T),
        params,
        carried,
        0,
        *_kernel_arguments(pair, rtol, rtol, m),
    )
    return np.asarray(counts)


def warm_up() -> None:
    """Compile (or load from numba's cache) the integrator, flying no case: called by
    :func:`tracking.kernels.warm_up` (the container image's build), so that a first
    request does not wait for numba."""
    nu = _gain_start(1) + 12
    for pair in PAIRS.values():
        carried = (
            np.zeros((0, STATE_SIZE)),
            np.zeros((0, STATE_SIZE)),
            np.zeros((0, 2)),
            np.zeros(0, dtype=np.int64),
        )
        fly_intervals(
            (np.zeros(0, dtype=np.intp), np.zeros((0, 4), dtype=np.int64)),
            np.array([0.0, 1.0]),
            np.zeros((1, nu)),
            np.zeros((0, 4)),
            carried,
            0,
            *_kernel_arguments(pair, 1e-9, 1e-9, 1),
        )
