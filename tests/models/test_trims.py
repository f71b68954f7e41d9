"""Trims of the physical REMUS 100 (``models.trims``) against independent truths.

- The residual from an independent evaluation of the dynamics: Prestero's equations
  written here term by term from the coefficient tables (Kirchhoff by the numpy
  oracle, restoring forces by Fossen's formula, drag, lift, fins and propeller from
  the published numbers), not the casadi function: every velocity rate below 1e-14
  at the trim (measured 9.3e-16 over the six cases: the solver's contract is 1e-10,
  and its Newton polish reaches rounding, which this bound holds it to).
- Simulated (the project's DOP853, rtol 1e-12) from the trim placed anywhere, the
  body velocity stays constant over 20 s (measured 4.8e-10 to 2.6e-9 on the straight
  runs, whose sway-yaw divergence grows errors as e^(0.73 t), asserted 1e-8; 1.3e-14
  to 2.1e-14 on the turns, asserted 2e-13) and the position follows the stated line,
  circle or helix (measured 1e-10 to 3.3e-9 m straight, asserted 3e-8; 5.5e-14 to
  1.3e-13 m turning, asserted 1.5e-12) at the stated radius (measured 1.1e-14
  relative, asserted 1e-13) and turn rate (measured 2e-15 rad/s, asserted 2e-14).
- An independent integration (scipy's solve_ivp, Radau) of a helix agrees (velocity
  measured 1.1e-15, asserted 1e-14; position 2.6e-13 m, asserted 3e-12).
- The eigenvalues against central differences of the independent equations in
  (roll, pitch, xi): 3.4e-10 1/s on turns (asserted 3e-9), 9e-7 on the straight run
  (asserted 1e-5).
- Stern planes jammed: the depth rate is solved for; the ballast parameter's bounds.
- A command beyond its bound is ``infeasible`` naming it; a rudder given with a turn
  rate is refused.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from models.dynamics import DynamicsModel, simulate
from models.physical_actuators import DEG_PER_RAD, RPM_PER_RAD_S, physical_actuator_set
from models.remus100 import (
    ADDED_MASS,
    COMBINED,
    CROSS_DRAG,
    DRAG,
    FINS,
    PROPELLER,
    WEIGHT_N,
    ZG_M,
    nominal_speed_mps,
    propeller,
    remus100_actuators,
    remus100_vehicle,
    rudder,
    stern_planes,
)
from models.se3 import quaternion_to_rotation
from models.trims import envelope, placed, solve_trim, state_at
from models.vehicle import ModelError
from tests.oracles import fossen_restoring, kirchhoff_momentum_rate


def model(net_buoyancy_n: float = 7.0, preset: str = "remus100-fins") -> DynamicsModel:
    v = remus100_vehicle(net_buoyancy_n)
    return DynamicsModel(v, remus100_actuators(preset, v))


def prestero_rates(net_buoyancy_n: float, x: np.ndarray, rpm: float, rudder: float,
                   stern: float) -> np.ndarray:  # fmt: skip
    """The velocity rates of Prestero's model, written independently of models/:
    ``G xi' = ad*_xi G xi + drag + lift + restoring + propeller + fins``."""
    G = remus100_vehicle(net_buoyancy_n).metric  # the metric is checked in test_remus100
    u, v, w, p, q, r = x[7:13]
    a = ADDED_MASS
    # the combined coefficients less their added-mass (Kirchhoff) part, which the oracle
    # below supplies (Prestero's formulas: Y_ura = X_ud, Munk M_uwa = -(Z_wd - X_ud), ...)
    Y_uv, Z_uw = COMBINED["Y_uv"], COMBINED["Z_uw"]
    Y_ur = COMBINED["Y_ur"] - a["X_ud"]
    Z_uq = COMBINED["Z_uq"] + a["X_ud"]
    M_uw = COMBINED["M_uw"] + (a["Z_wd"] - a["X_ud"])
    N_uv = COMBINED["N_uv"] + (a["X_ud"] - a["Y_vd"])
    M_uq = COMBINED["M_uq"] + a["Z_qd"]
    N_ur = COMBINED["N_ur"] - a["Y_rd"]
    force = np.array(
        [
            DRAG["X_uu"] * u * abs(u),
            DRAG["Y_vv"] * v * abs(v) + CROSS_DRAG["Y_rr"] * r * abs(r) + Y_uv * u * v
            + Y_ur * u * r + FINS["Y_uudr"] * u * abs(u) * rudder,
            DRAG["Z_ww"] * w * abs(w) + CROSS_DRAG["Z_qq"] * q * abs(q) + Z_uw * u * w
            + Z_uq * u * q + FINS["Z_uuds"] * u * abs(u) * stern,
            DRAG["K_pp"] * p * abs(p),
            DRAG["M_qq"] * q * abs(q) + CROSS_DRAG["M_ww"] * w * abs(w) + M_uw * u * w
            + M_uq * u * q + FINS["M_uuds"] * u * abs(u) * stern,
            DRAG["N_rr"] * r * abs(r) + CROSS_DRAG["N_vv"] * v * abs(v) + N_uv * u * v
            + N_ur * u * r + FINS["N_uudr"] * u * abs(u) * rudder,
        ]
    )  # fmt: skip
    # the propeller: Prestero's thrust and torque at 1500 rpm and u0 = sqrt(X_prop/-X_uu),
    # shaped by Allen et al.'s K_T(J), K_Q(J) (D = 0.14 m, u_a = 0.944 u)
    n, n0, u0 = rpm / 60.0, 1500.0 / 60.0, math.sqrt(PROPELLER["X_prop"] / -DRAG["X_uu"])

    def shaped(k0: float, k1: float) -> float:
        return (k0 * n * n + k1 * 0.944 * u / 0.14 * n) / (
            k0 * n0 * n0 + k1 * 0.944 * u0 / 0.14 * n0
        )

    force[0] += PROPELLER["X_prop"] * shaped(0.4566, (0.1798 - 0.4566) / 0.6632)
    force[3] += PROPELLER["K_prop"] * shaped(0.0700, (0.0312 - 0.0700) / 0.6632)
    R = quaternion_to_rotation(x[3:7])
    roll, pitch = math.atan2(R[2, 1], R[2, 2]), -math.asin(R[2, 0])
    weight, buoyancy = WEIGHT_N, WEIGHT_N + net_buoyancy_n
    force += fossen_restoring(weight, buoyancy, np.array([0, 0, ZG_M]), np.zeros(3), roll, pitch)
    return np.linalg.solve(G, kirchhoff_momentum_rate(G, x[7:13], force))


CASES = [
    ("level run", 1250.0, {}),
    ("level turn by rate", 1250.0, {"turn_rate_rad_s": math.radians(6.0)}),
    ("level turn by rudder", 1500.0, {"rudder_rad": math.radians(-10.0)}),
    ("straight climb", 1300.0, {"depth_rate_mps": -0.4}),
    ("straight dive", 1500.0, {"depth_rate_mps": 0.1}),
    ("helix", 1250.0, {"turn_rate_rad_s": math.radians(-5.0), "depth_rate_mps": -0.2}),
]


@pytest.mark.parametrize(("name", "rpm", "request_"), CASES, ids=[c[0] for c in CASES])
def test_trim_is_an_equilibrium_of_prestero_equations(
    name: str, rpm: float, request_: dict[str, float]
) -> None:
    trim = solve_trim(model(), rpm, **request_)
    assert trim.status == "trimmed", trim.reason
    assert trim.residual <= 1e-10
    rpm_, rudder, stern = trim.api_commands
    assert rpm_ == pytest.approx(rpm, abs=1e-9)
    rates = prestero_rates(7.0, trim.state, rpm, rudder / DEG_PER_RAD, stern / DEG_PER_RAD)
    assert np.max(np.abs(rates)) < 1e-14, (name, rates)  # measured 9.3e-16
    # the motion the request asked for, from the state itself
    velocity = quaternion_to_rotation(trim.state[3:7]) @ trim.state[7:10]
    assert velocity[2] == pytest.approx(request_.get("depth_rate_mps", 0.0), abs=1e-10)
    omega_ned = quaternion_to_rotation(trim.state[3:7]) @ trim.state[10:13]
    assert np.allclose(omega_ned[:2], 0.0, atol=1e-12)  # a turn about the vertical only
    if "turn_rate_rad_s" in request_:
        assert omega_ned[2] == pytest.approx(request_["turn_rate_rad_s"], abs=1e-12)
    if "rudder_rad" in request_:
        assert rudder == pytest.approx(-10.0, abs=1e-12)
    # margins in API units against the preset's bounds
    bounds = {m.name: m.bound for m in trim.margins}
    assert bounds == pytest.approx({"propeller": 1500.0, "rudder": 20.0, "stern_planes": 20.0})
    for m in trim.margins:
        assert m.margin == pytest.approx(m.bound - abs(m.value))


@pytest.mark.parametrize(("name", "rpm", "request_"), CASES, ids=[c[0] for c in CASES])
def test_simulated_trim_keeps_its_velocity_and_flies_its_helix(
    name: str, rpm: float, request_: dict[str, float]
) -> None:
    m = model()
    trim = solve_trim(m, rpm, **request_)
    origin, heading = np.array([120.0, -40.0, 30.0]), 2.1
    t = np.linspace(0.0, 20.0, 21)
    sim = simulate(m, placed(trim, origin, heading), lambda _t: trim.controls, t, rtol=1e-12,
                   atol=1e-12)  # fmt: skip
    assert sim.success
    # the straight runs diverge in sway-yaw (e^(0.73 t)), the turns hold: bounds
    # about 10x the measured figures of each kind (module docstring)
    turning = "turn_rate_rad_s" in request_ or "rudder_rad" in request_
    velocity_bound, position_bound = (2e-13, 1.5e-12) if turning else (1e-8, 3e-8)
    drift = np.max(np.abs(sim.states[:, 7:13] - trim.state[7:13]))
    assert drift < velocity_bound, (name, drift)
    expected = np.array([origin + trim.pose_at(tk, heading)[0] for tk in t])
    assert np.max(np.linalg.norm(sim.states[:, :3] - expected, axis=1)) < position_bound
    # the whole state, attitude included, as state_at gives it (quaternions up to sign)
    for tk, x in zip(t, sim.states, strict=True):
        exact = state_at(trim, float(tk), origin, heading)
        q = exact[3:7] * np.sign(exact[3:7] @ x[3:7])
        assert np.max(np.abs(np.r_[exact[:3], q, exact[7:]] - x)) < position_bound
    # the radius and rate the trim states, from the simulated path itself: the
    # horizontal path stays at one distance from the circle's centre
    assert math.isfinite(trim.radius_m) == turning  # the turns, and only they, have one
    if turning:
        horizontal = sim.states[:, :2]
        centre = origin[:2] + trim.pose_at(math.pi / abs(trim.turn_rate_rad_s), heading)[0][:2]
        centre = 0.5 * (origin[:2] + centre)  # half a turn later: the far side
        distances = np.linalg.norm(horizontal - centre, axis=1)
        np.testing.assert_allclose(distances, trim.radius_m, rtol=1e-13, atol=0)
        R = [quaternion_to_rotation(x[3:7]) for x in sim.states]
        headings = np.unwrap([math.atan2(Rk[1, 0], Rk[0, 0]) for Rk in R])
        rates = np.diff(headings) / np.diff(t)
        np.testing.assert_allclose(rates, trim.turn_rate_rad_s, rtol=0, atol=2e-14)


def test_helix_by_an_independent_integrator() -> None:
    """Radau (implicit, another method and error control) on Prestero's equations
    written here, positions by R nu: the helix's velocity stays and its depth changes at
    the stated rate."""
    trim = solve_trim(model(2.26), 1400.0, turn_rate_rad_s=math.radians(8.0), depth_rate_mps=0.15)
    assert trim.status == "trimmed", trim.reason
    rpm, rudder, stern = trim.api_commands

    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        q = x[3:7] / np.linalg.norm(x[3:7])
        w_, x_, y_, z_ = q
        p, qq, r = x[10:13]
        q_dot = 0.5 * np.array([-x_ * p - y_ * qq - z_ * r, w_ * p + y_ * r - z_ * qq,
                                w_ * qq - x_ * r + z_ * p, w_ * r + x_ * qq - y_ * p])  # fmt: skip
        xi_dot = prestero_rates(2.26, x, rpm, rudder / DEG_PER_RAD, stern / DEG_PER_RAD)
        return np.concatenate([quaternion_to_rotation(q) @ x[7:10], q_dot, xi_dot])

    sol = solve_ivp(rhs, (0.0, 30.0), trim.state, method="Radau", rtol=1e-11, atol=1e-12,
                    t_eval=[0.0, 10.0, 20.0, 30.0])  # fmt: skip
    assert sol.success
    # measured 1.1e-15 (velocity), 3.6e-15 m (depth), 2.6e-13 m (position); bounds ~10x
    assert np.max(np.abs(sol.y[7:13].T - trim.state[7:13])) < 1e-14
    assert sol.y[2, -1] == pytest.approx(0.15 * 30.0, abs=5e-14)
    expected = trim.pose_at(30.0)[0]
    assert np.linalg.norm(sol.y[:3, -1] - expected) < 3e-12
    assert trim.radius_m == pytest.approx(trim.horizontal_speed_mps / math.radians(8.0))


def test_a_command_past_its_bound_is_infeasible_and_named() -> None:
    # 15 deg/s at 1500 rpm needs about 26 deg of rudder
    trim = solve_trim(model(2.26), 1500.0, turn_rate_rad_s=math.radians(15.0))
    assert trim.status == "infeasible"
    assert trim.reason.startswith("rudder at -2"), trim.reason
    name = trim.reason.split(" at ")[0]
    worst = next(m for m in trim.margins if m.name == name)
    assert worst.margin < 0 and f"bound {worst.bound:.4g}" in trim.reason
    assert trim.residual <= 1e-10  # a trim of the unbounded model: only its bound fails
    # a gentler turn is trimmed
    assert solve_trim(model(2.26), 1500.0, turn_rate_rad_s=math.radians(9.0)).status == "trimmed"
    # and where no trim exists at all (1000 rpm: the fins cannot hold 7 N of buoyancy
    # at any angle, the solve diverges), the reason names the equation left
    none = solve_trim(model(), 900.0)
    assert none.status == "infeasible" and none.reason.startswith("no trim at 900 rpm")


def test_bad_requests_name_the_field() -> None:
    with pytest.raises(ModelError) as exc:
        solve_trim(model(), 1200.0, turn_rate_rad_s=0.1, rudder_rad=0.1)
    assert exc.value.field == "rudder_deg"
    with pytest.raises(ModelError) as exc:
        solve_trim(model(preset="remus100-no-rudder"), 1200.0, rudder_rad=0.1)
    assert exc.value.field == "rudder_deg"
    for bad in (float("nan"), 60.0, -50.5):
        with pytest.raises(ModelError) as exc:
            remus100_vehicle(bad)
        assert exc.value.field == "vehicle.parameters.net_buoyancy_n"
    # the ballast is the buoyancy less the 299 N weight, and its coefficient says so
    v = remus100_vehicle(-3.0)
    assert v.buoyancy_n == pytest.approx(296.0) and v.weight_n == 299.0
    assert next(c for c in v.coefficients if c.symbol == "B").value == pytest.approx(296.0)


def test_a_set_without_rudder_trims_where_it_turns() -> None:
    """Without a rudder the propeller's roll torque is not cancelled: the vehicle trims
    in a slow turn (the turn rate is solved for), an exact motion all the same."""
    m = model(preset="remus100-no-rudder")
    trim = solve_trim(m, 1300.0)
    assert trim.status == "trimmed", trim.reason
    assert abs(trim.turn_rate_rad_s) > 1e-4  # it does turn
    sim = simulate(m, trim.state, lambda _t: trim.controls, np.linspace(0, 10, 3), rtol=1e-12,
                   atol=1e-12)  # fmt: skip
    assert np.max(np.abs(sim.states[:, 7:13] - trim.state[7:13])) < 1e-8


def test_trim_speed_at_the_operating_point() -> None:
    """Neutral buoyancy and a level run: thrust = axial drag, the thesis's 1.544 m/s at
    1500 rpm up to the sideslip and trim angles (within 1 %)."""
    trim = solve_trim(model(0.0), 1500.0)
    assert np.linalg.norm(trim.state[7:10]) == pytest.approx(nominal_speed_mps(), rel=0.01)
    assert trim.api_commands[0] == pytest.approx(1500.0 / RPM_PER_RAD_S * RPM_PER_RAD_S)


def test_envelope_entries_are_trims_within_the_margin() -> None:
    points = envelope(model(), [1000.0, 1300.0], control_margin=0.1)
    low, high = points
    assert low.level.status == "infeasible" or low.note  # 7 N: no level run at 1000 rpm
    assert low.starboard is None and low.dive is None
    assert high.level.status == "trimmed"
    for trim in (high.starboard, high.port, high.dive, high.climb):
        assert trim is not None and trim.status == "trimmed"
        assert all(m.fraction >= 0.1 - 1e-9 for m in trim.margins)
    assert high.starboard is not None and high.port is not None
    assert high.dive is not None and high.climb is not None
    assert high.starboard.turn_rate_rad_s > 0 > high.port.turn_rate_rad_s
    assert high.dive.depth_rate_mps > 0 > high.climb.depth_rate_mps
    # the least radius: a slightly faster turn passes the margin (the scan's last step)
    faster = solve_trim(model(), 1300.0, turn_rate_rad_s=high.starboard.turn_rate_rad_s + 0.01)
    assert faster.status == "infeasible" or any(m.fraction < 0.1 for m in faster.margins)
    # the steepest climb rides the 30 deg pitch bound (the margin is far: 0.54 of the
    # stern planes' bound left): its pitch within the bisection's step of 30 deg
    # (measured 29.9986 deg; 0.05 m/s / 256 moves the pitch by about 0.006 deg), and
    # a climb 0.005 m/s steeper pitches past 30 deg
    assert 30.0 - 0.02 < math.degrees(high.climb.pitch_rad) <= 30.0 + 1e-9
    steeper = solve_trim(model(), 1300.0, depth_rate_mps=high.climb.depth_rate_mps - 0.005)
    assert steeper.status == "trimmed" and math.degrees(steeper.pitch_rad) > 30.0
    # the steepest dive is the edge of the trims within the bounds, not of the margin
    # (0.57 of the stern planes' bound left there): 0.005 m/s steeper the stern planes
    # jump past their bound (measured 8.6 deg to 24.9 deg: the trims fold, the buoyancy
    # wins; so near the fold the reason is the bound or, when Newton's polish stops
    # at 1.4e-10, the residual: both were seen, the stern planes past their bound either way)
    deeper = solve_trim(model(), 1300.0, depth_rate_mps=high.dive.depth_rate_mps + 0.005)
    assert deeper.status == "infeasible", deeper.reason
    assert next(m for m in deeper.margins if m.name == "stern_planes").margin < 0, deeper


def test_jammed_stern_planes_trim_where_they_climb_or_dive() -> None:
    """Stern planes jammed at -5 deg hold no level run: the depth rate is solved for
    (measured 0.245 m/s down at 1400 rpm), and the trim is an exact motion."""
    v = remus100_vehicle()
    parts = [propeller(), stern_planes(jammed_deg=-5.0), rudder()]
    m = DynamicsModel(v, physical_actuator_set(v, parts, reference_speed_mps=nominal_speed_mps()))
    trim = solve_trim(m, 1400.0)
    assert trim.status == "trimmed", trim.reason
    assert abs(trim.depth_rate_mps) > 0.05
    rpm, rudder_deg = trim.api_commands
    rates = prestero_rates(7.0, trim.state, rpm, 0.0, 0.0)  # the jammed fin added below
    fin = math.radians(-5.0) * trim.state[7] ** 2
    wrench = np.zeros(6)
    wrench[2], wrench[4] = FINS["Z_uuds"] * fin, FINS["M_uuds"] * fin
    wrench[1] = FINS["Y_uudr"] * trim.state[7] ** 2 * rudder_deg / DEG_PER_RAD
    wrench[5] = FINS["N_uudr"] * trim.state[7] ** 2 * rudder_deg / DEG_PER_RAD
    G = v.metric
    assert np.max(np.abs(rates + np.linalg.solve(G, wrench))) < 1e-9
    # a level run asked of it is refused with the equation left
    level = solve_trim(m, 1400.0, depth_rate_mps=0.0)
    assert level.status == "infeasible" and "equation is left" in level.reason


@pytest.mark.parametrize(("name", "rpm", "request_"), CASES[:3], ids=[c[0] for c in CASES[:3]])
def test_eigenvalues_from_finite_differences_of_the_independent_equations(
    name: str, rpm: float, request_: dict[str, float]
) -> None:
    """The linearisation in the turning frame: central differences (step 1e-7) of
    Prestero's equations written here, in (roll, pitch, xi), against the trim's
    eigenvalues from the casadi Jacobian (measured agreement 3.4e-10 1/s on the turns,
    asserted 3e-9; 9e-7 on the straight run, where p = q = r = 0 and a central
    difference of x|x| at 0 is off by the step, asserted 1e-5 1/s)."""
    from models.se3 import euler_zyx_to_rotation, rotation_to_quaternion

    trim = solve_trim(model(), rpm, **request_)
    rpm_, rudder, stern = trim.api_commands

    def flow(s: np.ndarray) -> np.ndarray:
        roll, pitch, xi = s[0], s[1], s[2:]
        x = np.r_[np.zeros(3), rotation_to_quaternion(euler_zyx_to_rotation(roll, pitch, 0.0)), xi]
        p, q, r = xi[3:]
        euler_rates = [
            p + (q * math.sin(roll) + r * math.cos(roll)) * math.tan(pitch),
            q * math.cos(roll) - r * math.sin(roll),
        ]
        rates = prestero_rates(7.0, x, rpm_, rudder / DEG_PER_RAD, stern / DEG_PER_RAD)
        return np.r_[euler_rates, rates]

    s0 = np.r_[trim.roll_rad, trim.pitch_rad, trim.state[7:13]]
    assert np.max(np.abs(flow(s0))) < 1e-14  # an equilibrium of the reduced flow too (6.6e-16)
    h = 1e-7
    A = np.column_stack([(flow(s0 + h * e) - flow(s0 - h * e)) / (2 * h) for e in np.eye(8)])
    expected = np.sort_complex(np.linalg.eigvals(A))
    got = np.sort_complex(trim.eigenvalues)
    bound = 3e-9 if request_ else 1e-5
    assert np.max(np.abs(got - expected)) < bound, (got, expected)
