"""The physical REMUS 100 of Prestero (2001), its propeller and its fins.

Source: T. Prestero, "Verification of a six-degree of freedom simulation model for the
REMUS autonomous underwater vehicle", MIT/WHOI thesis, 2001.  The thesis itself was
not at hand; its coefficient tables are republished in public code, and every number
here is taken from (and cross-checked between) these republications:

- ``[A]``: W. Ariza Ramirez, ``ArizaWilmerUTAS/Path-Following``, ``REMUS.m`` ("based
  in Prestero 2001"): the full set as Prestero's simulator writes it;
- ``[H]``: R. Hall and S. Anstee, "Trim calculation methods for a dynamical model of the
  REMUS 100 AUV", DSTO-TR-2576 (2011), its coefficient file by D. Sgarioto (DTA, 2006;
  "most are Prestero's estimates");
- ``[S]``: ``gtri/scrimmage``, ``UUV6DOF.xml`` ("values taken from ... Prestero"):
  mass, buoyancy, inertia, C_G, drag, the added-mass matrix;
- ``[M]``: ``cybergalactic/MSS``, ``VESSELS/remus100.m``: only the propeller's
  open-water curves (Allen, Vorus and Prestero 2000, "Propulsion system performance
  enhancements on REMUS AUVs") and the fin limit.  Its hull model (Fossen's 1.6 m
  spheroid, Munk moments set to zero) is a different vehicle and is not used.

Where the republications disagree the choice is stated beside the number.  The set is
[A]'s, the listing of the simulator Prestero compared with his sea trials: its
``Y_vv = -1310`` (not [S]'s -131) makes the model turn as the trials did
(``tests/models/test_remus100_trials.py``, docs/remus100.md, Validation).  The thesis's
table numbers could not be checked, so the source given is the republication.

Frames: body origin at the centre of buoyancy, x forward, y starboard, z down.  Signs are
Prestero's: a coefficient is the force derivative (``Y = Y_uv u v``); drag coefficients
are negative.

What the metric already holds (no double counting)
--------------------------------------------------
The dynamics take the Kirchhoff forces from the metric: ``ad*_xi G xi`` with
``G = M_RB + M_A`` is the rigid-body and added-mass Coriolis force, the Munk moment
among it.  Prestero's *combined* coefficients add these to body and fin lift:

- ``M_uw = 24.0`` and ``N_uv = -24.0`` contain the Munk moments ``M_uwa = -(Z_wd -
  X_ud) = 34.57`` and ``N_uva = -(X_ud - Y_vd) = -34.57``;
- ``Y_ur = 5.22``, ``Z_uq = -5.22``, ``M_uq = -2.0``, ``N_ur = -2.0`` contain the
  added-mass terms ``Y_ura = X_ud``, ``Z_uqa = -X_ud``, ``M_uqa = -Z_qd``,
  ``N_ura = Y_rd``;
- ``Y_uv`` and ``Z_uw`` contain none (``ad*`` has no ``u v`` term in sway);
- the added-mass cross terms (``X_wq``, ``X_qq``, ``X_vr``, ``X_rr``, ``Y_wp``, ``Y_pq``,
  ``Z_vp``, ``Z_rp``, ``M_vp``, ``M_rp``, ``N_wp``, ``N_pq``) are all Kirchhoff terms.

So the vehicle's ``lift`` tensor holds the combined value minus its added-mass part, and
no added-mass cross term: ``tests/models/test_remus100.py`` checks that ``ad*_xi G xi``
reproduces the published cross terms.
"""

from __future__ import annotations

import numpy as np

from models.physical_actuators import FinPair, PhysicalActuatorSet, Propeller, physical_actuator_set
from models.vehicle import GRAVITY_MPS2, Coefficient, ModelError, Vehicle, rigid_body_metric

A = "[A] ArizaWilmerUTAS/Path-Following REMUS.m (Prestero 2001)"
H = "[H] Hall & Anstee 2011, DSTO-TR-2576, Sgarioto's coefficient file (Prestero 2001)"
S = "[S] gtri/scrimmage UUV6DOF.xml (Prestero 2001)"
M = "[M] cybergalactic/MSS VESSELS/remus100.m (Allen, Vorus & Prestero 2000)"

U, V, W, P, Q, R = range(6)  # indices of xi = (u, v, w, p, q, r)

# --- mass, hydrostatics, inertia ---------------------------------------------------
WEIGHT_N = 299.0
# net buoyancy B - W (N, positive up): operators ballast the vehicle for each mission, so
# it is a parameter of the preset (``remus100_vehicle(net_buoyancy_n=...)``); the default
# is [S]'s 306 N - 299 N.  Prestero's stern-plane trials ran at +2.26 N (TRIAL_NET_BUOYANCY_N)
DEFAULT_NET_BUOYANCY_N = 7.0
TRIAL_NET_BUOYANCY_N = 2.26
BUOYANCY_N = WEIGHT_N + DEFAULT_NET_BUOYANCY_N
MAX_NET_BUOYANCY_N = 50.0  # a sixth of the weight: far beyond any REMUS 100 ballast
ZG_M = 0.0196
INERTIA_KGM2 = (0.177, 3.45, 3.45)
# --- added mass (Prestero's derivatives, negative on the diagonal) ----------------
ADDED_MASS = {
    "X_ud": -0.93,
    "Y_vd": -35.5,
    "Z_wd": -35.5,
    "K_pd": -0.0704,
    "M_qd": -4.88,
    "N_rd": -4.88,
    "Y_rd": 1.93,
    "N_vd": 1.93,
    "Z_qd": -1.93,
    "M_wd": -1.93,
}
# --- quadratic drag: force = coefficient * x |x| ------------------------------------
# Y_vv = -1310 as [A] (Prestero's simulator, the one his sea trials were compared with)
# and [H]: with it the model turns as the trials did (docs/remus100.md, Validation); [S]'s
# -131 (sway and heave symmetric) turned 30 % too tightly.  Z_ww = -131 as [A] and [S].
DRAG = {"X_uu": -1.62, "Y_vv": -1310.0, "Z_ww": -131.0, "K_pp": -0.130, "M_qq": -188.0,
        "N_rr": -94.0}  # fmt: skip
CROSS_DRAG = {"Y_rr": 0.632, "Z_qq": -0.632, "M_ww": 3.18, "N_vv": -3.18}
# --- the combined lift, Munk and added-mass coefficients (force = c * x_j x_k) ------
COMBINED = {"Y_uv": -28.6, "Y_ur": 5.22, "Z_uw": -28.6, "Z_uq": -5.22, "M_uw": 24.0,
            "M_uq": -2.0, "N_uv": -24.0, "N_ur": -2.0}  # fmt: skip
# --- fins and propeller ----------------------------------------------------------
FINS = {"Y_uudr": 9.64, "N_uudr": -6.15, "Z_uuds": -9.64, "M_uuds": -6.15}
PROPELLER = {"X_prop": 3.86, "K_prop": -0.543}
NOMINAL_RPM = 1500.0
MAX_FIN_DEG = 20.0


def added_mass_matrix() -> np.ndarray:
    """``M_A`` (6 x 6, positive definite): minus Prestero's added-mass derivatives."""
    a = ADDED_MASS
    MA = np.diag([-a["X_ud"], -a["Y_vd"], -a["Z_wd"], -a["K_pd"], -a["M_qd"], -a["N_rd"]])
    MA[V, R] = MA[R, V] = -a["Y_rd"]  # Y_rd = N_vd
    MA[W, Q] = MA[Q, W] = -a["Z_qd"]  # Z_qd = M_wd
    return MA


def kirchhoff_parts() -> dict[str, float]:
    """The added-mass part of each combined coefficient (Prestero's formulas)."""
    a = ADDED_MASS
    return {
        "Y_uv": 0.0,
        "Y_ur": a["X_ud"],
        "Z_uw": 0.0,
        "Z_uq": -a["X_ud"],
        "M_uw": -(a["Z_wd"] - a["X_ud"]),  # the Munk moment
        "M_uq": -a["Z_qd"],
        "N_uv": -(a["X_ud"] - a["Y_vd"]),  # the Munk moment
        "N_ur": a["Y_rd"],
    }


LIFT_INDEX = {
    "Y_uv": (V, U, V),
    "Y_ur": (V, U, R),
    "Z_uw": (W, U, W),
    "Z_uq": (W, U, Q),
    "M_uw": (Q, U, W),
    "M_uq": (Q, U, Q),
    "N_uv": (R, U, V),
    "N_ur": (R, U, R),
}


def lift_tensor() -> np.ndarray:
    """Body and fin lift: the combined coefficients minus their Kirchhoff parts."""
    L = np.zeros((6, 6, 6))
    parts = kirchhoff_parts()
    for name, (i, j, k) in LIFT_INDEX.items():
        L[i, j, k] = COMBINED[name] - parts[name]
    return L


def _coefficients(net_buoyancy_n: float = DEFAULT_NET_BUOYANCY_N) -> tuple[Coefficient, ...]:
    """The published coefficient table with its sources, force group by force group:
    weight, buoyancy and inertia; added mass; drag and cross drag; body lift (the
    combined coefficients); fin lift; the propeller and the fins' limit."""
    return (
        *_rigid_body_coefficients(net_buoyancy_n),
        *_added_mass_coefficients(),
        *_drag_coefficients(),
        *_body_lift_coefficients(),
        *_fin_lift_coefficients(),
        *_actuator_coefficients(),
    )


def _rigid_body_coefficients(net_buoyancy_n: float) -> list[Coefficient]:
    """Weight, buoyancy (the weight plus the mission's net buoyancy, N), mass, the
    centre of gravity's offset and the inertia about the centre of buoyancy."""
    return [
        Coefficient("W", WEIGHT_N, "N", f"{A} (W = 2.99e2); {S} (mass 30.479 kg)"),
        Coefficient(
            "B",
            WEIGHT_N + net_buoyancy_n,
            "N",
            f"W + net_buoyancy_n ({net_buoyancy_n:g} N; default {DEFAULT_NET_BUOYANCY_N:g}: "
            f"{S}'s 306.0); [A] has 3.1e2 'incorrect', [H] W + 0.75 lbf = 302.3 (the DSTO "
            f"trim); Prestero's stern-plane trials +{TRIAL_NET_BUOYANCY_N:g} N",
        ),
        Coefficient("m", WEIGHT_N / GRAVITY_MPS2, "kg", f"W / g as {A}"),
        Coefficient("z_g", ZG_M, "m", f"{A}; {H}; {S} (C_G below C_B, origin at C_B)"),
        Coefficient("I_xx", INERTIA_KGM2[0], "kg m^2", f"{A}; {H}; {S} (about C_B)"),
        Coefficient("I_yy", INERTIA_KGM2[1], "kg m^2", f"{A}; {H}; {S}"),
        Coefficient("I_zz", INERTIA_KGM2[2], "kg m^2", f"{A}; {H}; {S}"),
    ]


def _added_mass_coefficients() -> list[Coefficient]:
    out = []
    added_units = {"X_ud": "kg", "Y_vd": "kg", "Z_wd": "kg", "K_pd": "kg m^2", "M_qd": "kg m^2",
                   "N_rd": "kg m^2", "Y_rd": "kg m", "N_vd": "kg m", "Z_qd": "kg m",
                   "M_wd": "kg m"}  # fmt: skip
    for name, value in ADDED_MASS.items():
        source = f"{A}; {H}; {S}"
        if name == "K_pd":
            source = (
                f"{A}; {H}; the paper's 0.0704 (eq. 42).  [S] has -0.0141, which the "
                "published M_rp = 4.86 = K_pd - N_rd implies (1 % off with -0.0704)"
            )
        out.append(Coefficient(name, value, added_units[name], source))
    return out


def _drag_coefficients() -> list[Coefficient]:
    """Quadratic drag (axial, cross-flow, rotational) and the cross-drag terms."""
    out = []
    drag_units = {"X_uu": "kg/m", "Y_vv": "kg/m", "Z_ww": "kg/m", "K_pp": "kg m^2/rad^2",
                  "M_qq": "kg m^2/rad^2", "N_rr": "kg m^2/rad^2"}  # fmt: skip
    for name, value in DRAG.items():
        source = f"{A}; {H}"
        if name == "X_uu":
            source = f"{A}; {S} ([H] computes -2.94 from its own c_d = 0.2)"
        if name == "Y_vv":
            source = (
                f"{A} (-1.31e3, the simulator Prestero compared with his sea trials); {H} "
                f"(-1310); {S} has -131.  -1310 matches the trials' turn (about 9 deg/s at "
                "4 deg of rudder, 1500 rpm; -131 gives 12); docs/remus100.md, Validation"
            )
        if name == "Z_ww":
            source = (
                f"{A}; {S} (-131.0); [H] -1310.  [A]'s value: with [H]'s the stern-plane "
                "steps lag the sea trials further (pitch 17.3 and -21.8 deg at 3.8 s against "
                "20.3 and -28.0 with -131; the trials 24.5 and -36.5)"
            )
        out.append(Coefficient(name, value, drag_units[name], source))
    cross_units = {"Y_rr": "kg m/rad^2", "Z_qq": "kg m/rad^2", "M_ww": "kg", "N_vv": "kg"}
    for name, value in CROSS_DRAG.items():
        out.append(Coefficient(name, value, cross_units[name], f"{A}; {H}"))
    return out


def _body_lift_coefficients() -> list[Coefficient]:
    """The combined coefficients (body lift plus the Munk moment's added-mass part)."""
    out = []
    parts = kirchhoff_parts()
    combined_units = {"Y_uv": "kg/m", "Y_ur": "kg/rad", "Z_uw": "kg/m", "Z_uq": "kg/rad",
                      "M_uw": "kg", "M_uq": "kg m/rad", "N_uv": "kg",
                      "N_ur": "kg m/rad"}  # fmt: skip
    for name, value in COMBINED.items():
        out.append(
            Coefficient(
                name,
                value,
                combined_units[name],
                f"{A}; {H} (combined; its added-mass part {parts[name]:+.4g} comes from the "
                f"metric, the lift tensor holds {value - parts[name]:+.4g})",
            )
        )
    return out


def _fin_lift_coefficients() -> list[Coefficient]:
    out = []
    fin_units = {"Y_uudr": "kg/(m rad)", "N_uudr": "kg/rad", "Z_uuds": "kg/(m rad)",
                 "M_uuds": "kg/rad"}  # fmt: skip
    for name, value in FINS.items():
        out.append(Coefficient(name, value, fin_units[name], f"{A}; {H}"))
    return out


def _actuator_coefficients() -> list[Coefficient]:
    """The propeller at its operating point and the fins' deflection limit."""
    return [
        Coefficient(
            "X_prop",
            PROPELLER["X_prop"],
            "N",
            f"Prestero's thrust at {NOMINAL_RPM:g} rpm; {A} writes it 1.5698e-4 n|n| "
            "(n rad/s), 3.87 N at 1500 rpm",
        ),
        Coefficient(
            "K_prop",
            PROPELLER["K_prop"],
            "N m",
            f"{A} (-5.43e-1; written -2.242e-5 n|n|, -0.553 N m at 1500 rpm)",
        ),
        Coefficient("n_0", NOMINAL_RPM, "rpm", f"the operating point of {A}'s X_prop, K_prop"),
        Coefficient("D_prop", 0.14, "m", f"{M} (5.5 in; [H] d_prop = 5.5 in)"),
        Coefficient("1 - w", 0.944, "1", f"{M} (V_a = 0.944 U)"),
        Coefficient("K_T(0)", 0.4566, "1", f"{M} (Wageningen B3-71.8 fit)"),
        Coefficient("K_T(0.6632)", 0.1798, "1", M),
        Coefficient("K_Q(0)", 0.0700, "1", M),
        Coefficient("K_Q(0.6632)", 0.0312, "1", M),
        Coefficient(
            "delta_max",
            MAX_FIN_DEG,
            "deg",
            f"{M} (max_ui: rudder, stern plane).  Prestero's trial vehicle stops its fins at "
            "+-13.6 deg (stall near 12 deg); set max_deflection_deg 13.6 in a physical list "
            "to fly it (docs/remus100.md, Fins)",
        ),
    ]


def remus100_vehicle(net_buoyancy_n: float = DEFAULT_NET_BUOYANCY_N) -> Vehicle:
    """The physical REMUS 100 (``remus100``): see the module docstring for the sources.

    Parameters
    ----------
    net_buoyancy_n
        Buoyancy minus weight (N, positive: the vehicle floats up), the mission's
        ballast; the weight stays 299 N, the buoyancy is ``299 + net_buoyancy_n``.
        ``ModelError`` on ``vehicle.parameters.net_buoyancy_n`` unless finite and within
        +-50 N.
    """
    if not (np.isfinite(net_buoyancy_n) and abs(net_buoyancy_n) <= MAX_NET_BUOYANCY_N):
        raise ModelError(
            "vehicle.parameters.net_buoyancy_n",
            f"must be a finite force within +-{MAX_NET_BUOYANCY_N:g} N (got {net_buoyancy_n!r})",
        )
    metric = rigid_body_metric(
        WEIGHT_N / GRAVITY_MPS2, np.diag(INERTIA_KGM2), (0.0, 0.0, ZG_M), added_mass_matrix()
    )
    drag = -np.array([DRAG[k] for k in ("X_uu", "Y_vv", "Z_ww", "K_pp", "M_qq", "N_rr")])
    coupling = np.zeros((6, 6))
    coupling[V, R] = -CROSS_DRAG["Y_rr"]
    coupling[W, Q] = -CROSS_DRAG["Z_qq"]
    coupling[Q, W] = -CROSS_DRAG["M_ww"]
    coupling[R, V] = -CROSS_DRAG["N_vv"]
    return Vehicle(
        name="remus100",
        mass_kg=WEIGHT_N / GRAVITY_MPS2,
        metric=metric,
        drag=drag,
        weight_n=WEIGHT_N,
        buoyancy_n=WEIGHT_N + float(net_buoyancy_n),
        cg_m=np.array([0.0, 0.0, ZG_M]),
        cb_m=np.zeros(3),
        drag_coupling=coupling,
        lift=lift_tensor(),
        coefficients=_coefficients(float(net_buoyancy_n)),
    )


def nominal_speed_mps() -> float:
    """The straight-run speed at the nominal rpm, where thrust meets axial drag."""
    return float(np.sqrt(PROPELLER["X_prop"] / -DRAG["X_uu"]))


def propeller(**overrides: float) -> Propeller:
    """The REMUS 100 propeller: Prestero's thrust and torque at 1500 rpm, shaped in the
    advance ratio by Allen et al.'s open-water curves ([M])."""
    kt0, kt1 = 0.4566, (0.1798 - 0.4566) / 0.6632
    kq0, kq1 = 0.0700, (0.0312 - 0.0700) / 0.6632
    parameters: dict[str, object] = {
        "name": "propeller",
        "nominal_rpm": NOMINAL_RPM,
        "nominal_thrust_n": PROPELLER["X_prop"],
        "nominal_torque_nm": -PROPELLER["K_prop"],
        "nominal_speed_mps": nominal_speed_mps(),
        "max_rpm": NOMINAL_RPM,
        "diameter_m": 0.14,
        "wake_fraction": 1.0 - 0.944,
        "kt": (kt0, kt1),
        "kq": (kq0, kq1),
        **overrides,
    }
    return Propeller(**parameters)  # type: ignore[arg-type]


def rudder(**overrides: float) -> FinPair:
    """The rudder pair: ``Y_uudr``, ``N_uudr`` ([A], [H]), limit +-20 deg ([M])."""
    return FinPair(
        name="rudder",
        plane="rudder",
        force_coefficient=FINS["Y_uudr"],
        moment_coefficient=FINS["N_uudr"],
        max_deflection_deg=overrides.pop("max_deflection_deg", MAX_FIN_DEG),
        **overrides,  # type: ignore[arg-type]
    )


def stern_planes(**overrides: float) -> FinPair:
    """The stern-plane pair: ``Z_uuds``, ``M_uuds`` ([A], [H]), limit +-20 deg ([M])."""
    return FinPair(
        name="stern_planes",
        plane="stern",
        force_coefficient=FINS["Z_uuds"],
        moment_coefficient=FINS["M_uuds"],
        max_deflection_deg=overrides.pop("max_deflection_deg", MAX_FIN_DEG),
        **overrides,  # type: ignore[arg-type]
    )


PHYSICAL_PRESETS = ("remus100-fins", "remus100-no-rudder", "remus100-rudder-jammed")


def remus100_actuators(
    preset: str = "remus100-fins",
    vehicle: Vehicle | None = None,
    *,
    rudder_jammed_deg: float = 5.0,
) -> PhysicalActuatorSet:
    """The REMUS 100's actuator presets: ``remus100-fins`` (propeller, rudder, stern
    planes), ``remus100-no-rudder`` (the rudder removed), ``remus100-rudder-jammed`` (the
    rudder fixed at ``rudder_jammed_deg``: a constant disturbance)."""
    v = vehicle if vehicle is not None else remus100_vehicle()
    parts: list[Propeller | FinPair]
    if preset == "remus100-fins":
        parts = [propeller(), rudder(), stern_planes()]
    elif preset == "remus100-no-rudder":
        parts = [propeller(), stern_planes()]
    elif preset == "remus100-rudder-jammed":
        if not np.isfinite(rudder_jammed_deg) or abs(rudder_jammed_deg) > MAX_FIN_DEG:
            raise ModelError(
                "actuators.parameters.rudder_jammed_deg",
                f"must be a finite angle within +-{MAX_FIN_DEG:g} deg",
            )
        parts = [propeller(), rudder(jammed_deg=float(rudder_jammed_deg)), stern_planes()]
    else:
        known = ", ".join(PHYSICAL_PRESETS)
        raise ModelError("actuators.preset", f"unknown preset {preset!r} (known: {known})")
    return physical_actuator_set(v, parts, reference_speed_mps=nominal_speed_mps())


__all__ = [
    "PHYSICAL_PRESETS",
    "added_mass_matrix",
    "kirchhoff_parts",
    "lift_tensor",
    "nominal_speed_mps",
    "propeller",
    "remus100_actuators",
    "remus100_vehicle",
    "rudder",
    "stern_planes",
]
