"""The REMUS 100's forces, group by group, against Prestero's own equations of motion.

Prestero (2001), as ``models/remus100.py`` cites him, writes the vehicle's six equations
as scalar sums (body frame, origin at the centre of buoyancy, x forward, y starboard,
z down; SI units, angles in rad):

    m [u' - v r + w q - x_g (q^2 + r^2) + y_g (p q - r') + z_g (p r + q')] = sum X
    m [v' - w p + u r - y_g (r^2 + p^2) + z_g (q r - p') + x_g (q p + r')] = sum Y
    m [w' - u q + v p - z_g (p^2 + q^2) + x_g (r p - q') + y_g (r q + p')] = sum Z
    I_xx p' + (I_zz - I_yy) q r + m [y_g (w' - u q + v p) - z_g (v' - w p + u r)] = sum K
    I_yy q' + (I_xx - I_zz) r p + m [z_g (u' - v r + w q) - x_g (w' - u q + v p)] = sum M
    I_zz r' + (I_yy - I_xx) p q + m [x_g (v' - w p + u r) - y_g (u' - v r + w q)] = sum N

with, on the right, the hydrostatics, the quadratic drag ``X_uu u|u|``, the cross drag
``Y_rr r|r|``, the added mass (``X_ud u'`` and the cross terms ``X_wq = Z_wd``, ...), the
combined lift/Munk coefficients (``Y_uv u v``, ...), the fins (``Y_uudr u^2 delta_r``,
...) and the propeller (``X_prop``, ``K_prop``).  This file writes those sums in plain
numpy, term by term, from the coefficients the module exports (so that it holds for
either published ``Y_vv``: what it checks is the equations' structure, their signs,
factors and units), and compares each coefficient group with the model's dynamics
(``models.dynamics``, the casadi function the simulator and the OCP use): the
difference the group makes to ``G xi'`` at one chosen state, the group removed from
the model against the group's own terms in Prestero's sums.

Tolerance: the two sides do the same arithmetic in another order; measured agreement
3e-16 to 7e-16 of the group's largest force (N, N m), and 1.0e-13 for the cross drag
(0.046 N at this state, the difference of two forces of several N); asserted 1e-12.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import models.remus100 as remus
from models.dynamics import DynamicsModel
from models.vehicle import GRAVITY_MPS2, ModelError, Vehicle

# The chosen state: every velocity component non-zero (u > 0, as Prestero's u^2 fin
# terms assume), a banked, pitched, turned attitude, and commands off zero.
XI = np.array([1.4, 0.12, -0.08, 0.05, -0.07, 0.09])  # (u, v, w, p, q, r): m/s, rad/s
ROLL, PITCH, YAW = 0.1, -0.15, 0.6  # rad, ZYX
RPM, RUDDER_DEG, STERN_DEG = 1400.0, 5.0, -3.0
RTOL = 1e-12  # of the group's largest force (measured at most 1.0e-13, the cross drag)


def state() -> np.ndarray:
    # scipy's quaternion is (x, y, z, w); the model's (w, x, y, z), body to NED
    x, y, z, w = Rotation.from_euler("ZYX", [YAW, PITCH, ROLL]).as_quat()
    return np.concatenate([[3.0, -2.0, 15.0], [w, x, y, z], XI])


def commands(rpm: float = RPM, rudder: float = RUDDER_DEG, stern: float = STERN_DEG) -> np.ndarray:
    # the model's commands in SI: rad/s and rad (remus100-fins: propeller, rudder, stern)
    return np.array([rpm * 2 * np.pi / 60, np.radians(rudder), np.radians(stern)])


# -- Prestero's equations, plain numpy ----------------------------------------------


def mass() -> float:
    return remus.WEIGHT_N / GRAVITY_MPS2


def rigid_body_matrix() -> np.ndarray:
    """The accelerations' coefficients on the left of Prestero's equations (``x_g = y_g
    = 0`` for REMUS; inertia about the origin, no products of inertia)."""
    m, zg = mass(), remus.ZG_M
    Ixx, Iyy, Izz = remus.INERTIA_KGM2
    M = np.zeros((6, 6))
    M[0, 0] = M[1, 1] = M[2, 2] = m
    M[0, 4] = m * zg  # X: m z_g q'
    M[1, 3] = -m * zg  # Y: -m z_g p'
    M[3, 1] = -m * zg  # K: -m z_g v'
    M[4, 0] = m * zg  # M: m z_g u'
    M[3, 3], M[4, 4], M[5, 5] = Ixx, Iyy, Izz
    return M


def added_mass_matrix() -> np.ndarray:
    """Prestero's acceleration derivatives moved to the left: ``-X_ud`` on ``u'`` in X,
    ``-Y_rd`` on ``r'`` in Y, ``-N_vd`` on ``v'`` in N, ..."""
    a = remus.ADDED_MASS
    M = np.zeros((6, 6))
    M[0, 0] = -a["X_ud"]
    M[1, 1], M[1, 5] = -a["Y_vd"], -a["Y_rd"]
    M[2, 2], M[2, 4] = -a["Z_wd"], -a["Z_qd"]
    M[3, 3] = -a["K_pd"]
    M[4, 2], M[4, 4] = -a["M_wd"], -a["M_qd"]
    M[5, 1], M[5, 5] = -a["N_vd"], -a["N_rd"]
    return M


def rigid_body_terms(xi: np.ndarray) -> np.ndarray:
    """The velocity terms of the left sides, moved to the right (``x_g = y_g = 0``)."""
    u, v, w, p, q, r = xi
    m, zg = mass(), remus.ZG_M
    Ixx, Iyy, Izz = remus.INERTIA_KGM2
    return -np.array(
        [
            m * (-v * r + w * q + zg * p * r),
            m * (-w * p + u * r + zg * q * r),
            m * (-u * q + v * p - zg * (p**2 + q**2)),
            (Izz - Iyy) * q * r - m * zg * (-w * p + u * r),
            (Ixx - Izz) * r * p + m * zg * (-v * r + w * q),
            (Iyy - Ixx) * p * q,
        ]
    )


def hydrostatic_terms() -> np.ndarray:
    """Weight at C_G (``z_g`` below C_B), buoyancy at the origin (Prestero's X_HS ...)."""
    W, B, zg = remus.WEIGHT_N, remus.BUOYANCY_N, remus.ZG_M
    sp, cp, st, ct = np.sin(ROLL), np.cos(ROLL), np.sin(PITCH), np.cos(PITCH)
    return np.array(
        [-(W - B) * st, (W - B) * ct * sp, (W - B) * ct * cp, -zg * W * ct * sp, -zg * W * st, 0]
    )


def drag_terms(xi: np.ndarray) -> np.ndarray:
    u, v, w, p, q, r = xi
    d = remus.DRAG
    return np.array(
        [
            d["X_uu"] * u * abs(u),
            d["Y_vv"] * v * abs(v),
            d["Z_ww"] * w * abs(w),
            d["K_pp"] * p * abs(p),
            d["M_qq"] * q * abs(q),
            d["N_rr"] * r * abs(r),
        ]
    )


def cross_drag_terms(xi: np.ndarray) -> np.ndarray:
    u, v, w, p, q, r = xi
    c = remus.CROSS_DRAG
    return np.array(
        [0, c["Y_rr"] * r * abs(r), c["Z_qq"] * q * abs(q), 0, c["M_ww"] * w * abs(w),
         c["N_vv"] * v * abs(v)]
    )  # fmt: skip


def munk_and_added_mass_parts() -> dict[str, float]:
    """Prestero's added-mass parts of the combined coefficients (``Y_ura = X_ud``,
    ``M_uwa = -(Z_wd - X_ud)``, the Munk moment, ...)."""
    a = remus.ADDED_MASS
    return {
        "Y_uv": 0.0,
        "Z_uw": 0.0,
        "Y_ur": a["X_ud"],
        "Z_uq": -a["X_ud"],
        "M_uw": -(a["Z_wd"] - a["X_ud"]),
        "M_uq": -a["Z_qd"],
        "N_uv": -(a["X_ud"] - a["Y_vd"]),
        "N_ur": a["Y_rd"],
    }


def added_mass_cross_terms(xi: np.ndarray) -> np.ndarray:
    """Prestero's added-mass cross terms (his table: ``X_wq = Z_wd``, ``X_qq = Z_qd``,
    ``X_vr = -Y_vd``, ``X_rr = -Y_rd``, ``Y_wp = -Z_wd``, ``Y_pq = -Z_qd``, ``Z_vp =
    Y_vd``, ``Z_rp = Y_rd``, ``M_vp = -Y_rd``, ``M_rp = K_pd - N_rd``, ``N_wp = Z_qd``,
    ``N_pq = -K_pd + M_qd``) and the added-mass parts of the combined ones."""
    u, v, w, p, q, r = xi
    a = remus.ADDED_MASS
    part = munk_and_added_mass_parts()
    return np.array(
        [
            a["Z_wd"] * w * q + a["Z_qd"] * q * q - a["Y_vd"] * v * r - a["Y_rd"] * r * r,
            -a["Z_wd"] * w * p - a["Z_qd"] * p * q + part["Y_ur"] * u * r,
            a["Y_vd"] * v * p + a["Y_rd"] * r * p + part["Z_uq"] * u * q,
            0.0,
            -a["Y_rd"] * v * p + (a["K_pd"] - a["N_rd"]) * r * p + part["M_uw"] * u * w
            + part["M_uq"] * u * q,
            a["Z_qd"] * w * p + (-a["K_pd"] + a["M_qd"]) * p * q + part["N_uv"] * u * v
            + part["N_ur"] * u * r,
        ]
    )  # fmt: skip


def combined_terms(xi: np.ndarray, minus_added_mass: bool) -> np.ndarray:
    """The combined lift coefficients' terms (``Y_uv u v + Y_ur u r``, ...); with
    ``minus_added_mass`` their body- and fin-lift parts only."""
    u, v, w, p, q, r = xi
    c = dict(remus.COMBINED)
    if minus_added_mass:
        c = {k: value - munk_and_added_mass_parts()[k] for k, value in c.items()}
    return np.array(
        [0, c["Y_uv"] * u * v + c["Y_ur"] * u * r, c["Z_uw"] * u * w + c["Z_uq"] * u * q, 0,
         c["M_uw"] * u * w + c["M_uq"] * u * q, c["N_uv"] * u * v + c["N_ur"] * u * r]
    )  # fmt: skip


def fin_terms(xi: np.ndarray, rudder_deg: float, stern_deg: float) -> np.ndarray:
    u = xi[0]
    f = remus.FINS
    dr, ds = np.radians(rudder_deg), np.radians(stern_deg)
    return np.array(
        [0, f["Y_uudr"] * u**2 * dr, f["Z_uuds"] * u**2 * ds, 0, f["M_uuds"] * u**2 * ds,
         f["N_uudr"] * u**2 * dr]
    )  # fmt: skip


def propeller_terms(rpm: float, u: float) -> np.ndarray:
    """Prestero's ``X_prop`` and ``K_prop`` at his operating point (1500 rpm, the speed
    where thrust meets axial drag, ``-X_uu u^2 = X_prop``), carried to another rpm and
    speed by the open-water law ``T ~ n^2 K_T(J)``, ``J = (1 - w) u / (n D)``, with
    K_T and K_Q the straight lines through Allen et al.'s published points (0 and
    0.6632), D = 0.14 m, 1 - w = 0.944 (the module's [M] source)."""

    def law(n_rps: float, speed: float, k0: float, k1: float) -> float:
        J = 0.944 * speed / (n_rps * 0.14)
        return n_rps**2 * (k0 + (k1 - k0) / 0.6632 * J)

    n0, u0 = remus.NOMINAL_RPM / 60, np.sqrt(remus.PROPELLER["X_prop"] / -remus.DRAG["X_uu"])
    n = rpm / 60
    thrust = remus.PROPELLER["X_prop"] * law(n, u, 0.4566, 0.1798) / law(n0, u0, 0.4566, 0.1798)
    roll = remus.PROPELLER["K_prop"] * law(n, u, 0.0700, 0.0312) / law(n0, u0, 0.0700, 0.0312)
    return np.array([thrust, 0, 0, roll, 0, 0])


# -- the model ----------------------------------------------------------------------


def generalised_force(vehicle: Vehicle, sigma: np.ndarray) -> np.ndarray:
    """``G xi'`` of the model's dynamics at the chosen state (N, N m; body frame)."""
    actuators = remus.remus100_actuators("remus100-fins", remus.remus100_vehicle())
    xdot = DynamicsModel(vehicle, actuators).state_derivative(state(), sigma)
    return vehicle.metric @ xdot[7:]


def close(model: np.ndarray, oracle: np.ndarray) -> None:
    scale = np.abs(oracle).max()
    assert scale > 1e-3, oracle  # the group acts at this state: the check can fail
    np.testing.assert_allclose(model, oracle, rtol=0, atol=RTOL * scale)


def test_the_metric_is_prestero_s_rigid_body_and_added_mass() -> None:
    # the accelerations' coefficients: G = M_RB + M_A as his equations write them
    G = remus.remus100_vehicle().metric
    np.testing.assert_allclose(G, rigid_body_matrix() + added_mass_matrix(), rtol=0, atol=1e-12)


def test_the_whole_right_hand_side_is_prestero_s() -> None:
    # every group at once: G xi' = the sum of all of Prestero's terms
    oracle = (
        rigid_body_terms(XI)
        + hydrostatic_terms()
        + drag_terms(XI)
        + cross_drag_terms(XI)
        + added_mass_cross_terms(XI)
        + combined_terms(XI, minus_added_mass=True)
        + fin_terms(XI, RUDDER_DEG, STERN_DEG)
        + propeller_terms(RPM, XI[0])
    )
    close(generalised_force(remus.remus100_vehicle(), commands()), oracle)


GROUPS = [
    pytest.param({"drag": np.zeros(6)}, lambda: drag_terms(XI), id="drag"),
    pytest.param(
        {"drag_coupling": np.zeros((6, 6))}, lambda: cross_drag_terms(XI), id="cross-drag"
    ),
    pytest.param({"lift": np.zeros((6, 6, 6))}, lambda: combined_terms(XI, True), id="lift"),
    pytest.param(
        {"metric": rigid_body_matrix()}, lambda: added_mass_cross_terms(XI), id="added-mass"
    ),
]


@pytest.mark.parametrize(("removed", "oracle"), GROUPS)
def test_each_vehicle_group_is_prestero_s(
    removed: dict[str, np.ndarray], oracle: Callable[[], np.ndarray]
) -> None:
    full = remus.remus100_vehicle()
    without = dataclasses.replace(full, **removed)
    difference = generalised_force(full, commands()) - generalised_force(without, commands())
    close(difference, oracle())


def test_lift_and_added_mass_together_are_the_combined_coefficients() -> None:
    # Prestero's combined Y_uv, Y_ur, ... hold the added-mass parts that the metric
    # supplies here: removing both must take away exactly the combined terms and the
    # pure added-mass cross terms (no double counting, none left out)
    full = remus.remus100_vehicle()
    without = dataclasses.replace(full, lift=np.zeros((6, 6, 6)), metric=rigid_body_matrix())
    difference = generalised_force(full, commands()) - generalised_force(without, commands())
    cross_only = added_mass_cross_terms(XI) - combined_terms(XI, False) + combined_terms(XI, True)
    close(difference, cross_only + combined_terms(XI, minus_added_mass=False))


def test_the_fins_are_prestero_s() -> None:
    v = remus.remus100_vehicle()
    difference = generalised_force(v, commands()) - generalised_force(v, commands(RPM, 0.0, 0.0))
    close(difference, fin_terms(XI, RUDDER_DEG, STERN_DEG))
    # each pair on its own axes: the rudder in sway and yaw, the stern planes in heave
    # and pitch
    rudder = generalised_force(v, commands(RPM, RUDDER_DEG, 0.0)) - generalised_force(
        v, commands(RPM, 0.0, 0.0)
    )
    close(rudder, fin_terms(XI, RUDDER_DEG, 0.0))


def test_the_propeller_is_prestero_s() -> None:
    v = remus.remus100_vehicle()
    difference = generalised_force(v, commands()) - generalised_force(v, commands(0.0))
    close(difference, propeller_terms(RPM, XI[0]))


def test_the_propeller_at_prestero_s_operating_point() -> None:
    # at 1500 rpm and the straight-run speed the thrust and the roll moment are his
    # X_prop = 3.86 N and K_prop = -0.543 N m, and thrust meets the axial drag
    u0 = np.sqrt(remus.PROPELLER["X_prop"] / -remus.DRAG["X_uu"])
    assert remus.nominal_speed_mps() == pytest.approx(u0, rel=1e-15)
    p = remus.propeller()
    omega = remus.NOMINAL_RPM * 2 * np.pi / 60
    assert float(p.thrust(omega, u0)) == pytest.approx(remus.PROPELLER["X_prop"], rel=1e-12)
    assert -float(p.torque(omega, u0)) == pytest.approx(remus.PROPELLER["K_prop"], rel=1e-12)
    # propeller similarity: at the same advance ratio (twice the rpm, twice the speed)
    # thrust and torque grow with n^2
    twice = float(p.thrust(2 * omega, 2 * u0)) / float(p.thrust(omega, u0))
    assert twice == pytest.approx(4.0, rel=1e-12)


def test_the_presets_fins_are_prestero_s() -> None:
    # remus100-no-rudder: the propeller and the stern planes, commanded; no sway or yaw
    # force from any command.  remus100-rudder-jammed: the rudder held at 5 deg, a
    # constant Prestero fin force Y_uudr u^2 delta_r (and N_uudr) with no command
    v = remus.remus100_vehicle()
    no_rudder = remus.remus100_actuators("remus100-no-rudder", v)
    assert no_rudder.names == ("propeller", "stern_planes")
    jammed = remus.remus100_actuators("remus100-rudder-jammed", v)
    assert jammed.names == ("propeller", "stern_planes")  # the jammed rudder is no command
    assert [part.name for part in jammed.parts] == ["propeller", "rudder", "stern_planes"]
    x = state()
    for actuators, sigma, rudder_deg in [
        (no_rudder, np.array([commands()[0], commands()[2]]), 0.0),
        (jammed, np.array([commands()[0], commands()[2]]), 5.0),
    ]:
        model = DynamicsModel(v, actuators)
        xi_dot = model.state_derivative(x, sigma)[7:]
        off = model.state_derivative(x, np.array([commands()[0], 0.0]))[7:]
        fins = v.metric @ (xi_dot - off)  # the stern planes' share
        close(fins, fin_terms(XI, 0.0, STERN_DEG))
        free = DynamicsModel(v, remus.remus100_actuators("remus100-fins", v))
        unjammed = free.state_derivative(x, np.array([commands()[0], 0.0, 0.0]))[7:]
        if rudder_deg:  # the jammed rudder's force, against the same state with none
            close(v.metric @ (off - unjammed), fin_terms(XI, rudder_deg, 0.0))
        else:
            np.testing.assert_allclose(v.metric @ (off - unjammed), 0.0, atol=1e-12)


def test_the_published_table_is_what_the_model_flies() -> None:
    # the coefficient table the service lists (GET /v1/vehicles) against the numbers
    # the dynamics use: the mass, the metric's inertia, the drag, the propeller's
    # diameter, wake, K_T and K_Q lines, the fins' limit; and the sources named where
    # the republications disagree
    v = remus.remus100_vehicle()
    table = {c.symbol: c for c in v.coefficients}
    p, fin = remus.propeller(), remus.rudder()
    assert table["m"].value == pytest.approx(v.mass_kg, rel=1e-15)
    assert table["m"].value == pytest.approx(remus.WEIGHT_N / GRAVITY_MPS2, rel=1e-15)
    np.testing.assert_allclose(
        [table[s].value for s in ("I_xx", "I_yy", "I_zz")], remus.INERTIA_KGM2, rtol=1e-15
    )
    np.testing.assert_allclose(
        [-table[s].value for s in ("X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr")],
        v.drag,
        rtol=1e-15,
    )
    assert table["D_prop"].value == p.diameter_m
    assert table["1 - w"].value == pytest.approx(1.0 - p.wake_fraction, rel=1e-15)
    assert table["K_T(0)"].value == p.kt[0] and table["K_Q(0)"].value == p.kq[0]
    J = 0.6632
    assert table["K_T(0.6632)"].value == pytest.approx(p.kt[0] + p.kt[1] * J, rel=1e-12)
    assert table["K_Q(0.6632)"].value == pytest.approx(p.kq[0] + p.kq[1] * J, rel=1e-12)
    assert table["delta_max"].value == fin.max_deflection_deg
    assert table["X_prop"].value == p.nominal_thrust_n
    assert table["K_prop"].value == -p.nominal_torque_nm
    assert "-0.0141" in table["K_pd"].source and "c_d = 0.2" in table["X_uu"].source


@pytest.mark.parametrize("angle", [20.5, -25.0, float("nan")])
def test_a_jammed_rudder_beyond_its_stop_is_refused_naming_the_parameter(angle: float) -> None:
    # within +-20 deg (the fins' stop, delta_max), as the preset's parameter says
    with pytest.raises(ModelError) as refused:
        remus.remus100_actuators("remus100-rudder-jammed", rudder_jammed_deg=angle)
    assert refused.value.field == "actuators.parameters.rudder_jammed_deg"
    at_the_stop = remus.remus100_actuators("remus100-rudder-jammed", rudder_jammed_deg=-20.0)
    assert [p.jammed_deg for p in at_the_stop.jammed] == [-20.0]


@pytest.mark.parametrize("net", [-50.0, -3.0, 0.0, 2.26, 50.0])
def test_the_ballast_sets_the_buoyancy_the_table_and_the_dynamics_use(net: float) -> None:
    # remus100_vehicle(net_buoyancy_n): "the weight stays 299 N, the buoyancy is
    # 299 + net_buoyancy_n", in the published table (GET /v1/vehicles) as in the model
    v = remus.remus100_vehicle(net)
    table = {c.symbol: c for c in v.coefficients}
    assert v.weight_n == table["W"].value == 299.0
    assert v.buoyancy_n == pytest.approx(299.0 + net, abs=1e-12)
    assert table["B"].value == pytest.approx(299.0 + net, abs=1e-12)
    assert f"{net:g} N" in table["B"].source
    # the default is the mission's 7 N: 306 N of buoyancy, [S]'s number
    assert {c.symbol: c for c in remus.remus100_vehicle().coefficients}["B"].value == 306.0


@pytest.mark.parametrize("net", [50.5, -50.5, 60.0, float("nan"), float("inf")])
def test_a_ballast_beyond_50_n_or_not_finite_is_refused(net: float) -> None:
    # "ModelError on vehicle.parameters.net_buoyancy_n unless finite and within +-50 N"
    # (the edges themselves are accepted: the test above)
    with pytest.raises(ModelError) as refused:
        remus.remus100_vehicle(net)
    assert refused.value.field == "vehicle.parameters.net_buoyancy_n"
