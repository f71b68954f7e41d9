"""Rigid-body vehicle models: kinetic-energy metric, quadratic drag, restoring forces.

Frames and units: body frame at the origin of the body axes (x forward, y
starboard, z down); spatial frame NED with gravity along +z.  The metric ``G``
(6x6, SPD) is the generalised inertia including added mass, acting on body
velocities ``xi = (nu, Omega)`` (m/s, rad/s): kinetic energy ``xi^T G xi / 2``
(paper eqs. 5-8).  Its blocks carry kg, kg m and kg m^2.  Drag is the body
force/moment ``-D_i xi_i |xi_i|`` with ``D_i >= 0`` (kg/m for translation,
kg m^2 for rotation; paper eq. 14).  Weight ``W`` and buoyancy ``B`` (N) act
at ``r_G`` and ``r_B`` (m, body frame) along +z and -z of NED.

A physical vehicle (``models.remus100``) has two more velocity-dependent forces, both
zero for the paper's vehicles:

- ``drag_coupling`` (6 x 6, zero diagonal): quadratic drag of one velocity on another
  axis, the force ``-C (xi |xi|)`` (Prestero's ``Yrr``, ``Zqq``, ``Mww``, ``Nvv``);
- ``lift`` (6 x 6 x 6): forces bilinear in the velocity, a (1,2)-tensor, the force
  ``F_i = lift[i, j, k] xi_j xi_k`` (N, N m): body lift and fin lift, ``Yuv u v`` and
  the like.  It holds only what the metric does not: the Kirchhoff terms (the Munk
  moment among them) come from ``ad*_xi G xi`` in the dynamics.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.errors import ModelError as ModelError  # re-exported: the library imports it from here

Array = NDArray[np.float64]

GRAVITY_MPS2 = 9.81


def _finite_array(value: ArrayLike, name: str, shape: tuple[int, ...]) -> Array:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelError(name, "must be numbers") from exc
    if arr.shape != shape:
        raise ModelError(name, f"must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ModelError(name, "must be finite (no NaN or infinity)")
    return arr


class Coefficient(NamedTuple):
    """A published model coefficient: its symbol, value, unit and where it is printed."""

    symbol: str
    value: float
    unit: str
    source: str


@dataclass(frozen=True, eq=False)
class Vehicle:
    """A submerged rigid body.  Arrays are copied and made read-only.

    Parameters
    ----------
    name : str
    mass_kg : float
        Dry mass m (kg); enters the restoring forces through ``W = m g`` only when
        ``weight_n`` is not given.
    metric : (6, 6) array
        Kinetic-energy metric ``G`` including added mass, symmetric positive definite.
    drag : (6,) array
        Quadratic drag coefficients ``D_1..D_6 >= 0``.
    weight_n, buoyancy_n : float
        ``W`` and ``B`` (N).
    cg_m, cb_m : (3,) arrays
        Centres of gravity and buoyancy in the body frame (m).
    drag_coupling : (6, 6) array
        Cross quadratic drag: the force ``-drag_coupling @ (xi |xi|)``; zero diagonal
        (the diagonal is ``drag``).  Zero by default.
    lift : (6, 6, 6) array
        Forces bilinear in the velocity, ``F_i = lift[i, j, k] xi_j xi_k``.  Zero by
        default.
    coefficients : tuple of Coefficient
        The published numbers the model was built from, with their sources (reported,
        not used by the dynamics).
    """

    name: str
    mass_kg: float
    metric: Array
    drag: Array
    weight_n: float
    buoyancy_n: float
    cg_m: Array = field(default_factory=lambda: np.zeros(3))
    cb_m: Array = field(default_factory=lambda: np.zeros(3))
    drag_coupling: Array = field(default_factory=lambda: np.zeros((6, 6)))
    lift: Array = field(default_factory=lambda: np.zeros((6, 6, 6)))
    coefficients: tuple[Coefficient, ...] = ()

    def __post_init__(self) -> None:
        if not np.isfinite(self.mass_kg) or self.mass_kg <= 0:
            raise ModelError("mass_kg", "must be a positive finite number")
        G = _finite_array(self.metric, "metric", (6, 6))
        if not np.allclose(G, G.T, rtol=1e-12, atol=1e-12 * np.abs(G).max()):
            raise ModelError("metric", "must be symmetric")
        G = 0.5 * (G + G.T)
        eigenvalues = np.linalg.eigvalsh(G)
        if eigenvalues[0] <= 1e-12 * eigenvalues[-1]:
            raise ModelError(
                "metric", f"must be positive definite (smallest eigenvalue {eigenvalues[0]:.3g})"
            )
        D = _finite_array(self.drag, "drag", (6,))
        if np.any(D < 0):
            raise ModelError("drag", "coefficients must be >= 0 (drag dissipates energy)")
        for name in ("weight_n", "buoyancy_n"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise ModelError(name, "must be a finite number >= 0")
        cg = _finite_array(self.cg_m, "cg_m", (3,))
        cb = _finite_array(self.cb_m, "cb_m", (3,))
        C = _finite_array(self.drag_coupling, "drag_coupling", (6, 6))
        if np.any(np.diag(C) != 0.0):
            raise ModelError("drag_coupling", "the diagonal must be zero (it is `drag`)")
        L = _finite_array(self.lift, "lift", (6, 6, 6))
        arrays = (
            ("metric", G),
            ("drag", D),
            ("cg_m", cg),
            ("cb_m", cb),
            ("drag_coupling", C),
            ("lift", L),
        )
        for name, arr in arrays:
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "mass_kg", float(self.mass_kg))
        object.__setattr__(self, "weight_n", float(self.weight_n))
        object.__setattr__(self, "buoyancy_n", float(self.buoyancy_n))
        object.__setattr__(self, "coefficients", tuple(self.coefficients))

    # -- derived quantities ------------------------------------------------

    @property
    def metric_inverse(self) -> Array:
        """``G^{-1}`` (the musical map G#)."""
        return np.asarray(np.linalg.inv(self.metric))

    @property
    def is_diagonal(self) -> bool:
        G = self.metric
        return bool(np.all(G == np.diag(np.diag(G))))

    @property
    def has_restoring_forces(self) -> bool:
        """True unless neutrally buoyant with C_G = C_B (then gravity and buoyancy cancel)."""
        return bool(
            self.weight_n != self.buoyancy_n
            or np.any(self.weight_n * self.cg_m != self.buoyancy_n * self.cb_m)
        )

    def restoring_wrench(self, rotation: ArrayLike) -> Array:
        """Generalised restoring force (N, N m; body frame) at attitude ``R`` (body to NED).

        Weight ``W e3`` acts at ``r_G`` and buoyancy ``-B e3`` at ``r_B`` (NED, e3 down);
        in the body frame ``k = R^T e3``, so the force is ``(W - B) k`` and the moment
        ``r_G x W k - r_B x B k``.  With ZYX Euler angles, ``k = (-s theta, c theta s phi,
        c theta c phi)``, which reproduces paper eq. 13 times ``G``.
        """
        k = np.asarray(rotation, dtype=float)[2, :]  # = R^T e3
        force = (self.weight_n - self.buoyancy_n) * k
        moment = np.cross(self.weight_n * self.cg_m - self.buoyancy_n * self.cb_m, k)
        return np.concatenate([force, moment])

    @property
    def has_lift(self) -> bool:
        """True when forces bilinear in the velocity or cross drag act (a physical model)."""
        return bool(np.any(self.lift != 0.0) or np.any(self.drag_coupling != 0.0))

    def drag_wrench(self, xi: ArrayLike) -> Array:
        """Drag force and moment ``-D xi |xi| - C (xi |xi|)`` (N, N m; body frame) at body
        velocity ``xi`` relative to the water."""
        v = np.asarray(xi, dtype=float)
        return -self.drag * v * np.abs(v) - self.drag_coupling @ (v * np.abs(v))

    def lift_wrench(self, xi: ArrayLike) -> Array:
        """The bilinear forces ``lift[i, j, k] xi_j xi_k`` (N, N m; body frame)."""
        v = np.asarray(xi, dtype=float)
        return np.asarray(np.einsum("ijk,j,k->i", self.lift, v, v))

    def without_viscous_forces(self) -> Vehicle:
        """The same vehicle in an ideal fluid: no drag, no cross drag, no lift (lift is
        circulation, a viscous effect)."""
        return replace(
            self, drag=np.zeros(6), drag_coupling=np.zeros((6, 6)), lift=np.zeros((6, 6, 6))
        )


def diagonal_vehicle(
    name: str,
    mass_kg: float,
    metric_diagonal: ArrayLike,
    drag: ArrayLike,
    *,
    weight_n: float | None = None,
    buoyancy_n: float | None = None,
    cg_m: ArrayLike = (0.0, 0.0, 0.0),
    cb_m: ArrayLike = (0.0, 0.0, 0.0),
) -> Vehicle:
    """Vehicle with ``G = diag(m1, m2, m3, j1, j2, j3)`` (paper eq. 33); neutrally
    buoyant (``W = B = m g``) unless told otherwise."""
    diagonal = _finite_array(metric_diagonal, "metric", (6,))
    weight = mass_kg * GRAVITY_MPS2 if weight_n is None else weight_n
    buoyancy = weight if buoyancy_n is None else buoyancy_n
    return Vehicle(
        name=name,
        mass_kg=mass_kg,
        metric=np.diag(diagonal),
        drag=np.asarray(drag, dtype=float),
        weight_n=weight,
        buoyancy_n=buoyancy,
        cg_m=np.asarray(cg_m, dtype=float),
        cb_m=np.asarray(cb_m, dtype=float),
    )


def rigid_body_metric(
    mass_kg: float,
    inertia_origin_kgm2: ArrayLike,
    cg_m: ArrayLike,
    added_mass: ArrayLike | None = None,
) -> Array:
    """Metric of paper eq. 6 for a body whose C_G is off the body origin:

        G = [[m I + M_f, -m hat(r_G) + C_f^T], [m hat(r_G) + C_f, J_b + J_f]]

    ``inertia_origin_kgm2`` is ``J_b`` about the body origin (3x3) and ``added_mass`` the
    6x6 added-mass matrix ``[[M_f, C_f^T], [C_f, J_f]]`` (zero when omitted)."""
    r = np.asarray(cg_m, dtype=float)
    r_hat = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    G = np.zeros((6, 6))
    G[:3, :3] = mass_kg * np.eye(3)
    G[:3, 3:] = -mass_kg * r_hat
    G[3:, :3] = mass_kg * r_hat
    G[3:, 3:] = np.asarray(inertia_origin_kgm2, dtype=float)
    if added_mass is not None:
        G = G + np.asarray(added_mass, dtype=float)
    return G


REMUS100_METRIC = (31.43, 66.0, 66.0, 0.0704, 4.88, 4.88)
# Prestero's rigid-body inertias about C_B (kg m^2), missing from the paper's eq. 42
REMUS100_INERTIA_KGM2 = (0.177, 3.45, 3.45)
REMUS100_DRAG = (3.9, 131.0, 131.0, 0.13, 188.0, 94.0)
REMUS100_MASS_KG = 30.5


def remus100_paper() -> Vehicle:
    """The paper's REMUS 100 (Section 6, eq. 42, from Prestero 2001): neutrally
    buoyant, C_G = C_B at the body origin."""
    return diagonal_vehicle("remus100-paper", REMUS100_MASS_KG, REMUS100_METRIC, REMUS100_DRAG)


def remus100_righting() -> Vehicle:
    """REMUS 100 of the paper with C_G 2 cm below C_B (a righting moment), still W = B."""
    return diagonal_vehicle(
        "remus100-righting",
        REMUS100_MASS_KG,
        REMUS100_METRIC,
        REMUS100_DRAG,
        cg_m=(0.0, 0.0, 0.02),
    )


def remus100_paper_inertia() -> Vehicle:
    """The paper's reduced REMUS 100 with the rigid-body inertias added to the rotational
    entries of its metric (eq. 42 gives the added inertias only): ``j = (0.0704 + 0.177,
    4.88 + 3.45, 4.88 + 3.45)`` kg m^2 (Prestero 2001's Ixx, Iyy = Izz); otherwise as
    printed (diagonal, neutrally buoyant, C_G = C_B)."""
    metric = np.array(REMUS100_METRIC, dtype=float)
    metric[3:] += REMUS100_INERTIA_KGM2
    return diagonal_vehicle("remus100-paper-inertia", REMUS100_MASS_KG, metric, REMUS100_DRAG)


def remus100() -> Vehicle:
    """The physical REMUS 100 of Prestero 2001: rigid-body inertia, C_G 1.96 cm below
    C_B, 7 N positive buoyancy, full added mass, quadratic and cross drag, body and fin
    lift (``models.remus100`` gives every coefficient with its source)."""
    # imported here: models.remus100 builds on this module
    from models.remus100 import remus100_vehicle

    return remus100_vehicle()


VEHICLE_PRESETS = {
    "remus100-paper": remus100_paper,
    "remus100-righting": remus100_righting,
    "remus100-paper-inertia": remus100_paper_inertia,
    "remus100": remus100,
}


def vehicle_preset(name: str) -> Vehicle:
    """A preset by name; ``ModelError`` naming ``vehicle`` if unknown."""
    try:
        return VEHICLE_PRESETS[name]()
    except KeyError:
        known = ", ".join(sorted(VEHICLE_PRESETS))
        raise ModelError("vehicle", f"unknown preset {name!r} (known: {known})") from None
