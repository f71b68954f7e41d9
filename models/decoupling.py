"""Decoupling vector fields of an actuator set, and kinematic controllability.

A body-velocity field ``V`` in ``span Y`` is *decoupling* (a rank-one kinematic
reduction, Bullo & Lewis) when ``nabla~_V V`` is in ``span Y`` too; then every
reparameterisation ``gamma' = s'(t) V`` is followed exactly by the controls of
``Y sigma = s'' V + s'^2 nabla~_V V``.  Here ``nabla~_V V = nabla_V V + G^{-1} D
V|V|`` (viscous fluid) or ``nabla_V V`` (ideal fluid), see
:mod:`models.connection`.

Method.  Write ``V = Q y`` with ``Q`` an orthonormal basis of ``span Y`` (6 x m)
and let ``A`` be an orthonormal basis of its complement.  The condition is
``A nabla~_{Qy} Qy = 0``: ``6 - m`` homogeneous quadratic equations in ``y``.
The drag part ``sum_i c_i V_i |V_i|`` is a quadratic form on each orthant of
``V``; only components whose drag leaves ``span Y`` (``c_i != 0``) matter, and
for each sign pattern ``s`` of those the system ``y^T Q_k^s y = 0`` holds on
the closed polyhedral cone ``{s_i V_i >= 0}``.

The real solution set of each system is decomposed exactly, by recursion on
linear subspaces ``L``:

- a quadric that is semidefinite on ``L`` vanishes exactly on its kernel;
- a rank-two indefinite quadric is a product of two linear forms: split into
  the two hyperplanes;
- with two or more independent quadrics, the singular members of their pencil
  (generalised eigenvalues) are searched for such a semidefinite or rank-two
  member, which lies in the ideal as well;
- when no quadric vanishes on ``L`` and none of these applies, what is left is
  reported as a *cone*: ``L`` with its equations (and sign conditions).

Every step keeps the solution set whole, so the families are complete by
construction; every reported member is then re-checked against the definition
(relative residual at most ``1e-9``) and the tests check completeness against
an independent numerical search.  Linear pieces become *subspace* families when
every member of ``L`` is decoupling (both signs), or *ray* / sign-restricted
sectors when drag makes only one orientation exact.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import linalg
from scipy.optimize import least_squares, linprog

from models.actuators import COORDINATE_NAMES
from models.connection import connection_with_drag, levi_civita
from models.lru import LRU
from models.plant import Plant
from models.se3 import lie_bracket
from models.vehicle import ModelError, Vehicle

Array = NDArray[np.float64]
Fluid = Literal["ideal", "viscous"]
FamilyKind = Literal["subspace", "ray", "cone"]

DECOUPLING_TOLERANCE = 1e-9  # relative residual of nabla~_V V outside span Y
SPAN_TOLERANCE = 1e-9  # relative distance of V from span Y
_ZERO = 1e-10  # relative size below which an eigenvalue or a quadric counts as zero
_MEMBERS_PER_FAMILY = 6
_SAMPLE_ATTEMPTS = 8  # random tries per wanted member of a single-quadric piece
_SLICES = 12  # random linear slices tried on a piece of several quadrics
_SECTOR_STARTS = 6  # local searches before a sign sector counts as empty
_VELOCITY_NAMES = ("u", "v", "w", "p", "q", "r")


# --- results -------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class DecouplingFamily:
    """A family of decoupling fields.

    Attributes
    ----------
    kind : {"subspace", "ray", "cone"}
        ``subspace``: every ``basis @ y`` is decoupling.  ``ray``: the positive
        multiples of ``basis[:, 0]`` only.  ``cone``: ``V = basis @ y`` with
        ``y^T Q y = 0`` for each ``Q`` in ``equations`` and ``s V[i] >= 0`` for each
        ``(i, s)`` in ``sign_conditions``.
    basis : (6, r) array
        Orthonormal columns (body-velocity coordinates) spanning the family.
    equations : tuple of (r, r) arrays
    sign_conditions : tuple of (int, int)
        0-based velocity component and sign.
    members : (k, 6) array
        Unit-norm members, each verified decoupling.
    """

    kind: FamilyKind
    basis: Array
    equations: tuple[Array, ...]
    sign_conditions: tuple[tuple[int, int], ...]
    members: Array

    @property
    def dimension(self) -> int:
        return int(self.basis.shape[1])

    def contains(self, v: ArrayLike, tol: float = 1e-9) -> bool:
        """Whether ``v`` is a member (up to a relative tolerance)."""
        V = np.asarray(v, dtype=float)
        n = float(np.linalg.norm(V))
        if n == 0.0:
            return True
        V = V / n
        y = self.basis.T @ V
        if np.linalg.norm(V - self.basis @ y) > tol:
            return False
        if self.kind == "ray" and y[0] < 0:
            return False
        if any(s * V[i] < -tol for i, s in self.sign_conditions):
            return False
        return all(abs(y @ Q @ y) <= tol * max(1.0, float(np.abs(Q).max())) for Q in self.equations)

    @property
    def description(self) -> str:
        """Human-readable summary naming coordinate axes where the basis has them."""
        vectors = ", ".join(_describe_vector(self.basis[:, k]) for k in range(self.dimension))
        if self.kind == "ray":
            text = f"ray: positive multiples of {vectors}"
        elif self.kind == "subspace":
            text = f"subspace of dimension {self.dimension}: span{{{vectors}}}"
        else:
            text = f"cone in span{{{vectors}}} with {len(self.equations)} quadratic equation(s)"
        if self.sign_conditions:
            signs = ", ".join(
                f"{_VELOCITY_NAMES[i]} {'>=' if s > 0 else '<='} 0" for i, s in self.sign_conditions
            )
            text += f"; {signs}"
        return text


@dataclass(frozen=True, eq=False)
class CandidateCheck:
    """The check of one candidate field ``V``.

    ``span_residual``: ``|V - P V| / |V|`` with ``P`` the orthogonal projector on
    ``span Y``.  ``residual``: the part of ``nabla~_V V`` outside ``span Y`` relative
    to the size of the terms that make it (see :func:`relative_decoupling_residual`).
    ``acceleration``: ``nabla~_V V`` itself (m/s^2, rad/s^2 per unit speed^2)."""

    in_span: bool
    span_residual: float
    decoupling: bool
    residual: float
    acceleration: Array


@dataclass(frozen=True, eq=False)
class DecouplingResult:
    """All decoupling families of an actuator set, and what their Lie algebra spans.

    ``lie_algebra_basis`` (6 x k) spans the Lie algebra generated by every decoupling
    field (rays and sign-restricted sectors included); ``missing_directions`` spans
    its orthogonal complement in se(3): the directions no concatenation of kinematic
    motions can change.  ``kinematically_controllable`` uses the sufficient condition
    of Chow's theorem: the fields whose negatives are decoupling too (subspaces, and
    cones without sign conditions) generate all of se(3).  With drag, rays alone may
    still reach more than this condition certifies; the planner searches them anyway.
    """

    fluid: Fluid
    input_fields: Array
    families: tuple[DecouplingFamily, ...]
    lie_algebra_basis: Array
    lie_algebra_dimension: int
    kinematically_controllable: bool
    missing_directions: Array
    fully_actuated: bool
    elapsed_s: float

    @property
    def missing_direction_names(self) -> tuple[str, ...]:
        """The missing directions in words: an axis name (``heave``, ``pitch``, ...)
        where the direction is a coordinate axis, else its 6-vector."""
        return tuple(
            _describe_vector(self.missing_directions[:, k])
            for k in range(self.missing_directions.shape[1])
        )


# --- the check of a candidate ----------------------------------------------------


def _span_basis(fields: Array) -> tuple[Array, Array]:
    """Orthonormal bases of ``span Y`` (6 x m) and of its complement (6 x (6-m))."""
    q, _ = np.linalg.qr(fields, mode="complete")
    m = fields.shape[1]
    return q[:, :m], q[:, m:]


def _drag(vehicle: Vehicle, fluid: Fluid) -> Array | None:
    if fluid not in ("ideal", "viscous"):
        raise ModelError("fluid", "must be 'ideal' or 'viscous'")
    return None if fluid == "ideal" else np.asarray(vehicle.drag)


def _residual_scale(vehicle: Vehicle, drag: Array | None, v: Array) -> float:
    """An upper bound on the size of ``nabla~_V V`` made of the sizes of its terms:
    the relative residual divides by it, so rounding in cancelling terms stays small."""
    G = vehicle.metric
    Ginv = vehicle.metric_inverse
    scale = np.linalg.norm(Ginv, 2) * np.linalg.norm(G, 2) * float(v @ v)
    if drag is not None:
        scale += np.linalg.norm(Ginv @ np.diag(drag), 2) * float(v @ v)
    return float(scale)


def relative_decoupling_residual(plant: Plant, v: ArrayLike) -> tuple[float, Array]:
    """``(|A^T nabla~_V V| / scale, nabla~_V V)`` with ``A`` the complement of ``span Y``
    (the plant's input fields), ``V = v`` in body-velocity coordinates and the scale of
    :func:`_residual_scale`; ``nabla~_V V`` in m/s^2 and rad/s^2 per unit speed^2."""
    V = np.asarray(v, dtype=float)
    vehicle = plant.vehicle
    drag = _drag(vehicle, plant.fluid)
    acc = connection_with_drag(vehicle.metric, drag, V)
    _, complement = _span_basis(plant.actuators.fields)
    scale = _residual_scale(vehicle, drag, V)
    if scale == 0.0 or complement.shape[1] == 0:
        return 0.0, acc
    return float(np.linalg.norm(complement.T @ acc)) / scale, acc


def check_candidate(plant: Plant, v: ArrayLike) -> CandidateCheck:
    """Is ``v`` in ``span Y``, is it decoupling, and by how much does it miss.

    Parameters
    ----------
    plant : Plant
        The vehicle, its actuators (``Y``, body-velocity coordinates) and the fluid;
        the current does not enter (it only adds to the position rate).
    v : (6,) array_like
        The candidate field in body-velocity coordinates ``(u, v, w, p, q, r)``
        (m/s, rad/s per unit of the motion's parameter).
    """
    V = np.asarray(v, dtype=float).reshape(-1)
    if V.shape != (6,) or not np.all(np.isfinite(V)):
        raise ModelError("candidate", "must be a finite 6-vector")
    n = float(np.linalg.norm(V))
    if n == 0.0:
        raise ModelError("candidate", "is a field of zeros")
    fields = plant.actuators.fields
    span, _ = _span_basis(fields)
    span_residual = float(np.linalg.norm(V - span @ (span.T @ V))) / n
    residual, acc = relative_decoupling_residual(plant, V)
    in_span = span_residual <= SPAN_TOLERANCE
    return CandidateCheck(
        in_span=in_span,
        span_residual=span_residual,
        decoupling=in_span and residual <= DECOUPLING_TOLERANCE,
        residual=residual,
        acceleration=acc,
    )


# --- exact decomposition of a system of quadrics ---------------------------------


@dataclass(frozen=True)
class _Piece:
    """A component of the real zero set: the subspace ``basis`` (m x r, in span
    coordinates) and the quadrics left on it (empty: every point is a zero)."""

    basis: Array
    quadrics: tuple[Array, ...]


def _null_space_of_rows(rows: Array, basis: Array) -> Array:
    """Orthonormal basis (m x r') of ``{basis @ z : rows @ z = 0}``."""
    kernel = linalg.null_space(np.atleast_2d(rows))
    return basis @ kernel


def _independent(quadrics: list[Array]) -> list[Array]:
    """A basis of the linear span of the quadrics (normalised), via SVD."""
    if not quadrics:
        return []
    r = quadrics[0].shape[0]
    stack = np.array([q.reshape(-1) / np.abs(q).max() for q in quadrics])
    _, s, vt = np.linalg.svd(stack, full_matrices=False)
    keep = s > _ZERO * s[0]
    out = [vt[k].reshape(r, r) for k in range(int(keep.sum()))]
    return [0.5 * (q + q.T) for q in out]


def _real_rows(forms: list[NDArray[np.complex128]]) -> Array:
    """Rows of the real linear conditions ``Re f . y = 0`` and ``Im f . y = 0``."""
    rows = []
    for f in forms:
        for part in (f.real, f.imag):
            if np.abs(part).max() > _ZERO * np.abs(f).max():
                rows.append(part)
    return np.array(rows)


def _split(q: NDArray[np.complex128] | Array) -> list[Array] | None:
    """Real zeros of ``y^T q y`` when ``q`` (real or complex symmetric) factors into
    linear forms or is semidefinite: a list of row blocks, the zero set being the
    union of their kernels; ``None`` when it does neither.

    A real semidefinite ``q`` vanishes exactly on its kernel.  A symmetric ``q`` of
    rank one is ``c c^T``; of rank two it is ``C K C^T`` with ``K`` a binary form,
    which factors over the complex numbers: ``(l1 . y)(l2 . y)``.  A real ``y`` kills
    a complex form ``l`` exactly when it kills ``Re l`` and ``Im l``."""
    big = np.abs(q).max()
    if big == 0.0:
        return None
    if not np.iscomplexobj(q) or np.abs(np.imag(q)).max() <= _ZERO * big:
        qr = np.real(q)
        lam, vec = np.linalg.eigh(0.5 * (qr + qr.T))
        tol = _ZERO * np.abs(lam).max()
        if not ((lam > tol).any() and (lam < -tol).any()):
            return [vec[:, np.abs(lam) > tol].T]
    u, sv, vh = np.linalg.svd(q)
    rank = int((sv > _ZERO * sv[0]).sum())
    if rank == 1:
        return [_real_rows([vh[0].conj()])]
    if rank != 2:
        return None
    C = u[:, :2]  # spans the range of q; q symmetric, so q = C K C^T
    K = np.linalg.pinv(C) @ q @ np.linalg.pinv(C).T  # q = C K C^T on the range
    k11, k12, k22 = K[0, 0], 0.5 * (K[0, 1] + K[1, 0]), K[1, 1]
    c1, c2 = C[:, 0], C[:, 1]
    if abs(k11) > _ZERO * np.abs(K).max():
        disc = np.sqrt(k12 * k12 - k11 * k22 + 0j)
        roots = [(-k12 + disc) / k11, (-k12 - disc) / k11]
        forms = [c1 - r * c2 for r in roots]  # w1 - r w2, with w = C^T y
    else:  # K = 2 k12 w1 w2 + k22 w2^2 = w2 (2 k12 w1 + k22 w2)
        forms = [c2, 2 * k12 * c1 + k22 * c2]
    return [_real_rows([f]) for f in forms]


def _pencil_members(quadrics: list[Array]) -> list[NDArray[np.complex128]]:
    """Singular members ``Q_a - lambda Q_b`` (lambda possibly complex) of each pencil."""
    members = []
    for a in range(len(quadrics)):
        for b in range(a + 1, len(quadrics)):
            qa, qb = quadrics[a], quadrics[b]
            try:
                lams = linalg.eigvals(qa, qb)
            except (linalg.LinAlgError, ValueError):
                continue
            members += [qa - lam * qb for lam in lams if np.isfinite(lam)]
    return members


def _decompose(basis: Array, quadrics: tuple[Array, ...]) -> list[_Piece]:
    """Real zero set of ``{y in span(basis) : y^T Q y = 0 for Q in quadrics}``."""
    r = basis.shape[1]
    if r == 0:
        return []
    restricted = [basis.T @ q @ basis for q in quadrics]
    scale = max((np.abs(q).max() for q in quadrics), default=0.0)
    restricted = [q for q in restricted if np.abs(q).max() > _ZERO * max(scale, 1e-300)]
    if not restricted:
        return [_Piece(basis, ())]
    independent = _independent(restricted)
    candidates = independent + (_pencil_members(independent) if len(independent) > 1 else [])
    for q in candidates:
        blocks = _split(q)
        if blocks is None:
            continue
        out = []
        for rows in blocks:
            sub = _null_space_of_rows(rows, np.eye(r)) if rows.size else np.eye(r)
            out += _decompose(basis @ sub, quadrics)
        return out
    return [_Piece(basis, tuple(independent))]


# --- the analysis -------------------------------------------------------------------


def _same_subspace(a: Array, b: Array) -> bool:
    return a.shape == b.shape and bool(np.allclose(a @ a.T, b @ b.T, atol=1e-8))


def _contained(inner: Array, outer: Array) -> bool:
    return bool(np.linalg.norm(inner - outer @ (outer.T @ inner)) <= 1e-8)


def _orthonormal(vectors: Array) -> Array:
    """Orthonormal basis of the column span (6 x k)."""
    if vectors.size == 0:
        return np.zeros((6, 0))
    u, s, _ = np.linalg.svd(vectors, full_matrices=False)
    return u[:, s > 1e-9 * max(s[0], 1e-300)]


@dataclass(frozen=True)
class _System:
    """The quadratic system of one analysis, in span coordinates ``y`` (V = span @ y)."""

    span: Array  # 6 x m, orthonormal
    geodesic: tuple[Array, ...]  # A_k . nabla_V V as forms in y
    drag_rows: Array  # (6-m) x 6: A^T G^{-1} diag(D)
    relevant: tuple[int, ...]  # components whose drag leaves span Y

    def quadrics(self, signs: dict[int, int]) -> tuple[Array, ...]:
        out = []
        for k, n_k in enumerate(self.geodesic):
            q = n_k.copy()
            for i in self.relevant:
                ell = self.span[i]
                q += self.drag_rows[k, i] * signs[i] * np.outer(ell, ell)
            out.append(q)
        return tuple(out)


def _build_system(vehicle: Vehicle, fields: Array, drag: Array | None) -> _System:
    span, complement = _span_basis(fields)
    m = span.shape[1]
    G = vehicle.metric
    table = np.array(
        [
            [complement.T @ levi_civita(G, span[:, a], span[:, b]) for b in range(m)]
            for a in range(m)
        ]
    )  # m x m x (6-m)
    geodesic = tuple(0.5 * (table[:, :, k] + table[:, :, k].T) for k in range(6 - m))
    if drag is None:
        return _System(span, geodesic, np.zeros((6 - m, 6)), ())
    drag_rows = complement.T @ vehicle.metric_inverse @ np.diag(drag)
    if drag_rows.size == 0:  # six inputs: nothing leaves span Y
        return _System(span, geodesic, drag_rows, ())
    size = np.abs(drag_rows).max()
    relevant = tuple(
        i
        for i in range(6)
        if np.abs(span[i]).max() > 1e-12
        and np.abs(drag_rows[:, i]).max() > _ZERO * max(size, 1e-300)
    )
    return _System(span, geodesic, drag_rows, relevant)


def _sign_rows(system: _System, basis: Array, signs: dict[int, int]) -> list[tuple[int, Array]]:
    """Sign constraints ``s_i V_i >= 0`` as rows in the coordinates of ``basis`` (m x r),
    for the relevant components that vary on it and have a sign in ``signs``.

    A sector's conditions leave out the components its face holds at zero (the implicit
    equalities of :func:`_polyhedral_face`): on the face's basis their rows are rounding
    (at most 3.6e-13 for the thrusters of 1e6 N at 1 km that schemathesis found, whose
    lookup here raised a KeyError), not constraints."""
    rows = []
    for i in system.relevant:
        if i not in signs:
            continue
        row = signs[i] * (system.span[i] @ basis)
        if np.abs(row).max() > 1e-12:
            rows.append((i, row))
    return rows


def _polyhedral_face(basis: Array, rows: list[tuple[int, Array]]) -> tuple[Array, list[int]] | None:
    """The smallest face of ``{z : row . z >= 0}`` holding the cone's relative interior:
    returns the basis of its span and the components still constrained (or None if the
    cone is only the origin)."""
    current = basis
    active = list(rows)
    while True:
        r = current.shape[1]
        if r == 0:
            return None
        if not active:
            return current, []
        A = np.array([row for _, row in active])  # in coordinates of `basis`
        coords = basis.T @ current  # r_basis x r
        A_cur = A @ coords
        if _sector_centre(A_cur, min_slack=1e-9) is not None:  # the cone has an interior
            return current, [i for i, _ in active]
        # some constraints are implicit equalities: find them one at a time
        found = False
        for k, (_, row) in enumerate(active):
            obj = np.concatenate([-(row @ coords), [0.0]])
            res_k = linprog(
                obj,
                A_ub=np.hstack([-A_cur, np.zeros((len(active), 1))]),
                b_ub=np.zeros(len(active)),
                bounds=[(-1, 1)] * r + [(0, 0)],
                method="highs",
            )
            if res_k.status == 0 and -res_k.fun <= 1e-9:
                current = _null_space_of_rows((row @ coords)[None, :], current)
                del active[k]
                found = True
                break
        if not found:  # numerically degenerate: keep the cone as it is
            return current, [i for i, _ in active]


def _random_members(
    system: _System,
    basis: Array,
    quadrics: tuple[Array, ...],
    sign_rows: list[tuple[int, Array]],
    rng: np.random.Generator,
    count: int,
) -> list[Array]:
    """Unit-norm points of the piece (in span coordinates ``y``), found by projecting
    random points of the sector onto the quadrics with least squares."""
    r = basis.shape[1]
    restricted = [basis.T @ q @ basis for q in quadrics]
    rows = np.array([row for _, row in sign_rows]) if sign_rows else np.zeros((0, basis.shape[1]))
    rows_z = rows @ (basis.T @ basis) if rows.size else rows
    found: list[Array] = []
    single = _single_quadric_sampler(restricted[0]) if len(restricted) == 1 else None
    attempts = _SAMPLE_ATTEMPTS * count if len(restricted) <= 1 else _SLICES
    for _ in range(attempts):
        if len(found) >= count:
            break
        z0: Array = np.asarray(rng.standard_normal(r), dtype=float)
        if single is not None:
            point = single(z0)
            points = [] if point is None else [point]
        elif restricted:
            points = _slice_points(restricted, rng)
        else:
            points = [z0]
        for z in points:
            z = z / np.linalg.norm(z)
            for candidate in (z, -z):  # the quadrics are even: try both orientations
                if not rows_z.size or np.all(rows_z @ candidate >= -1e-12):
                    found.append(basis @ candidate)
                    break
    if not found and restricted:
        found = _search_sector(restricted, rows_z, rng)
        found = [basis @ z for z in found]
    return found[: max(count, 1)]


def _sector_centre(rows: Array, min_slack: float = 1e-12) -> Array | None:
    """A point deep inside ``{z : rows z >= 0}``: the largest slack ``t`` with
    ``rows z >= t`` in the unit box, by linear programming; None when the best slack is
    below ``min_slack`` (the cone has no interior)."""
    r = rows.shape[1]
    res = linprog(
        np.concatenate([np.zeros(r), [-1.0]]),
        A_ub=np.hstack([-rows, np.ones((rows.shape[0], 1))]),
        b_ub=np.zeros(rows.shape[0]),
        bounds=[(-1, 1)] * r + [(None, 1)],
        method="highs",
    )
    if res.status != 0 or -res.fun <= min_slack:
        return None
    return np.asarray(res.x[:r])


def _search_sector(quadrics: list[Array], rows: Array, rng: np.random.Generator) -> list[Array]:
    """Last resort for a piece whose slices met no point of its sector: local least
    squares from random points of the sector, with the sign conditions as hinge terms."""
    r = quadrics[0].shape[0]

    rows = rows.reshape(-1, r)

    def fun(z: Array) -> Array:
        hinge = np.minimum(rows @ z, 0.0)
        return np.concatenate([[z @ q @ z for q in quadrics], hinge, [z @ z - 1.0]])

    def jac(z: Array) -> Array:
        active = (rows @ z < 0.0)[:, None]
        return np.vstack([*(2.0 * q @ z for q in quadrics), rows * active, 2.0 * z])

    centre = _sector_centre(rows) if rows.size else None
    for k in range(_SECTOR_STARTS):
        z0: Array = np.asarray(rng.standard_normal(r), dtype=float)
        if centre is not None:  # start inside the sector, spread around its centre
            z0 = centre / np.linalg.norm(centre) + (0.1 * k / _SECTOR_STARTS) * z0
        sol = least_squares(
            fun, z0 / np.linalg.norm(z0), jac=jac, xtol=1e-15, ftol=1e-15, gtol=1e-15
        )
        if np.linalg.norm(sol.fun) < 1e-13:
            return [sol.x / np.linalg.norm(sol.x)]
    return []


def _slice_points(quadrics: list[Array], rng: np.random.Generator) -> list[Array]:
    """Real points of ``{z : z^T Q z = 0}`` (several quadrics) on random linear slices
    of the right codimension, found exactly by :func:`_decompose`: a slice meets the
    zero set in finitely many lines, which the pencil splitting separates."""
    r = quadrics[0].shape[0]
    k = len(quadrics)
    cuts = max(r - 1 - k, 0)
    slice_basis = linalg.null_space(rng.standard_normal((cuts, r))) if cuts else np.eye(r)
    points = []
    for piece in _decompose(slice_basis, tuple(quadrics)):
        if not piece.quadrics:
            points.append(piece.basis @ rng.standard_normal(piece.basis.shape[1]))
    return points


def _single_quadric_sampler(q: Array) -> Callable[[Array], Array | None]:
    """Exact zeros of one indefinite quadric: rescale the positive and negative
    eigen-components of a random point so that they cancel."""
    lam, vec = np.linalg.eigh(q)
    tol = _ZERO * np.abs(lam).max()
    pos, neg, zero = vec[:, lam > tol], vec[:, lam < -tol], vec[:, np.abs(lam) <= tol]

    def sample(z0: Array) -> Array | None:
        xp, xn = pos @ (pos.T @ z0), neg @ (neg.T @ z0)
        a, b = float(xp @ q @ xp), float(-(xn @ q @ xn))
        if a <= 0 or b <= 0:
            return None
        return xp / np.sqrt(a) + xn / np.sqrt(b) + zero @ (zero.T @ z0)

    return sample


def _analyse(plant: Plant) -> DecouplingResult:
    start = time.perf_counter()
    vehicle, fluid = plant.vehicle, plant.fluid
    fields = plant.actuators.fields
    m = fields.shape[1]
    drag = _drag(vehicle, fluid)
    rng = np.random.default_rng(20081)
    system = _build_system(vehicle, fields, drag)

    def verified(y_members: list[Array]) -> Array:
        out = []
        for y in y_members:
            v = system.span @ y
            v = v / np.linalg.norm(v)
            residual, _ = relative_decoupling_residual(plant, v)
            if residual <= DECOUPLING_TOLERANCE:
                out.append(v)
        return np.array(out).reshape(-1, 6)

    if m == 6:
        families: list[DecouplingFamily] = [
            DecouplingFamily("subspace", np.eye(6), (), (), np.eye(6))
        ]
    else:
        families = _families(system, m, rng, verified)

    lie, lie_sym = _lie_algebras(families)
    complement = linalg.null_space(lie.T) if lie.shape[1] < 6 else np.zeros((6, 0))
    return DecouplingResult(
        fluid=fluid,
        input_fields=fields,
        families=tuple(families),
        lie_algebra_basis=lie,
        lie_algebra_dimension=int(lie.shape[1]),
        kinematically_controllable=bool(lie_sym.shape[1] == 6),
        missing_directions=_tidy_directions(complement),
        fully_actuated=m == 6,
        elapsed_s=time.perf_counter() - start,
    )


def _tidy_directions(basis: Array) -> Array:
    """Snap an orthonormal basis to coordinate axes where it spans them (for people)."""
    if basis.shape[1] == 0:
        return basis
    projector = basis @ basis.T
    axes = [i for i in range(6) if projector[i, i] > 1 - 1e-9]
    if len(axes) == basis.shape[1]:
        return np.eye(6)[:, axes]
    return basis


def _subspace_fully_decoupling(system: _System, basis_y: Array) -> bool:
    """Exact test that every point of ``span @ basis_y`` is decoupling, for both signs:
    the geodesic part must vanish on it, and so must the drag part, whose terms
    ``V_i |V_i|`` are independent functions except for proportional components."""
    for q in system.geodesic:
        if np.abs(basis_y.T @ q @ basis_y).max() > _ZERO * max(np.abs(q).max(), 1e-300):
            return False
    if not system.relevant:
        return True
    forms = {i: system.span[i] @ basis_y for i in system.relevant}
    forms = {i: f for i, f in forms.items() if np.abs(f).max() > 1e-12}
    groups: list[tuple[Array, Array]] = []  # (unit linear form, summed coefficients)
    for i, f in forms.items():
        k = int(np.argmax(np.abs(f)))
        unit = f / f[k] * np.sign(f[k]) / np.linalg.norm(f)
        lam = f[k] / unit[k]  # f = lam * unit
        coeff = system.drag_rows[:, i] * lam * abs(lam)
        for g, (u, c) in enumerate(groups):
            if np.allclose(u, unit, atol=1e-10):
                groups[g] = (u, c + coeff)
                break
        else:
            groups.append((unit, coeff.copy()))
    size = np.abs(system.drag_rows).max()
    return all(np.abs(c).max() <= _ZERO * size for _, c in groups)


def _families(
    system: _System, m: int, rng: np.random.Generator, verified: Callable[[list[Array]], Array]
) -> list[DecouplingFamily]:
    """Decompose the system for every sign pattern and sort the pieces into families."""
    patterns: list[dict[int, int]] = [{}]
    for i in system.relevant:
        patterns = [{**p, i: s} for p in patterns for s in (1, -1)]

    subspaces: list[Array] = []  # y-bases fully decoupling
    sectors: list[tuple[Array, tuple[tuple[int, int], ...]]] = []
    cones: list[tuple[Array, tuple[Array, ...], tuple[tuple[int, int], ...]]] = []
    for signs in patterns:
        for piece in _decompose(np.eye(m), system.quadrics(signs)):
            rows = _sign_rows(system, piece.basis, signs)
            if not piece.quadrics:
                if _subspace_fully_decoupling(system, piece.basis):
                    if not any(_contained(piece.basis, s) for s in subspaces):
                        subspaces = [s for s in subspaces if not _contained(s, piece.basis)]
                        subspaces.append(piece.basis)
                    continue
                face = _polyhedral_face(piece.basis, rows)
                if face is None:
                    continue
                basis, constrained = face
                sectors.append((basis, tuple((i, signs[i]) for i in constrained)))
            else:
                conditions = tuple((i, signs[i]) for i, _ in rows)
                cones.append((piece.basis, piece.quadrics, conditions))

    families: list[DecouplingFamily] = []
    for basis_y in subspaces:
        members = verified([basis_y[:, k] for k in range(basis_y.shape[1])])
        families.append(
            DecouplingFamily("subspace", _orthonormal(system.span @ basis_y), (), (), members)
        )

    def covered(basis_y: Array) -> bool:
        return any(_contained(basis_y, s) for s in subspaces)

    seen_sectors: list[tuple[Array, tuple[tuple[int, int], ...]]] = []
    for basis_y, conditions in sectors:
        if covered(basis_y) or any(
            _same_subspace(basis_y, b) and c == conditions for b, c in seen_sectors
        ):
            continue
        seen_sectors.append((basis_y, conditions))
        signs = dict(conditions)
        rows = _sign_rows(system, basis_y, signs) if conditions else []
        if basis_y.shape[1] == 1:
            direction = basis_y[:, 0]
            if rows and rows[0][1][0] < 0:
                direction = -direction
            v = system.span @ direction
            unit = v[:, None] / np.linalg.norm(v)
            families.append(DecouplingFamily("ray", unit, (), conditions, verified([direction])))
            continue
        members = verified(_random_members(system, basis_y, (), rows, rng, _MEMBERS_PER_FAMILY))
        families.append(
            DecouplingFamily("cone", _orthonormal(system.span @ basis_y), (), conditions, members)
        )

    for basis_y, quadrics, conditions in cones:
        if covered(basis_y):
            continue
        rows = _sign_rows(system, basis_y, dict(conditions))
        members = verified(
            _random_members(system, basis_y, quadrics, rows, rng, _MEMBERS_PER_FAMILY)
        )
        if members.shape[0] == 0:
            continue  # no real point off the origin was found in this sector
        basis6 = _orthonormal(system.span @ basis_y)
        # the equations in the coordinates of basis6: y = basis_y z, V = span y = basis6 w
        to_z = basis_y.T @ system.span.T @ basis6  # z = to_z w
        equations = tuple(to_z.T @ (basis_y.T @ q @ basis_y) @ to_z for q in quadrics)
        families.append(DecouplingFamily("cone", basis6, equations, conditions, members))
    return families


def _lie_closure(generators: Array) -> Array:
    basis = _orthonormal(generators)
    while True:
        k = basis.shape[1]
        brackets = [
            lie_bracket(basis[:, a], basis[:, b]) for a in range(k) for b in range(a + 1, k)
        ]
        extended = _orthonormal(np.column_stack([basis, *brackets]) if brackets else basis)
        if extended.shape[1] == k:
            return basis
        basis = extended


def _lie_algebras(families: list[DecouplingFamily]) -> tuple[Array, Array]:
    """Lie algebra of all decoupling fields, and of those whose negatives are decoupling too
    (the symmetric part, which decides kinematic controllability by Chow's theorem)."""
    every, symmetric = [], []
    for f in families:
        span = f.basis if f.kind == "subspace" else f.members.T
        every.append(span)
        if f.kind == "subspace" or (f.kind == "cone" and not f.sign_conditions):
            symmetric.append(span)
    lie = _lie_closure(np.column_stack(every)) if every else np.zeros((6, 0))
    lie_sym = _lie_closure(np.column_stack(symmetric)) if symmetric else np.zeros((6, 0))
    return lie, lie_sym


_CACHE_SIZE = 256
_CACHE: LRU[tuple[bytes, bytes, bytes, str], DecouplingResult] = LRU(_CACHE_SIZE)


def analyse_decoupling(plant: Plant) -> DecouplingResult:
    """All decoupling families of the plant's actuators on its vehicle in its fluid.

    Parameters
    ----------
    plant : Plant
        The vehicle (metric ``G`` and drag ``D``), the actuators' input fields ``Y``
        (body-velocity coordinates) and the fluid (the vehicle's drag acts only in
        the viscous fluid).  The current does not enter: it only adds to the
        position rate, never to the connection.

    Results are cached (least recently used) on the numbers that decide them: the
    metric, the drag, the input fields and the fluid."""
    vehicle, fluid = plant.vehicle, plant.fluid
    _drag(vehicle, fluid)
    key = (
        vehicle.metric.tobytes(),
        vehicle.drag.tobytes(),
        plant.actuators.fields.tobytes(),
        fluid,
    )
    return _CACHE.get_or_build(key, lambda: _analyse(plant))


def clear_cache() -> None:
    """Forget cached analyses (benchmarks use it to time cold calls)."""
    _CACHE.clear()


def _describe_vector(v: Array) -> str:
    nz = np.flatnonzero(np.abs(v) > 1e-12)
    if nz.size == 1:
        return COORDINATE_NAMES[int(nz[0])]
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"
