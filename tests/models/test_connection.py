"""The connection against Kirchhoff's equations and its defining properties.

Oracle: ``tests/oracles.py`` (momentum form of Kirchhoff's equations, paper eq. 9).
Tolerances: 1e-10 relative to the size of the terms for random SPD metrics of
condition number <= 50 and unit-size velocities."""

from __future__ import annotations

import numpy as np
import pytest

from models import connection as con
from models.se3 import lie_bracket
from models.vehicle import remus100_paper
from tests.oracles import kirchhoff_velocity_rate, paper_eq9_acceleration, random_spd

RTOL = 1e-10


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(11)


def test_geodesic_acceleration_is_kirchhoff_for_random_metrics(rng: np.random.Generator) -> None:
    # along a free motion xi' = kirchhoff rate, and nabla_xi xi + xi' = 0 (geodesic)
    for _ in range(200):
        G = random_spd(rng)
        xi = rng.standard_normal(6)
        free_rate = kirchhoff_velocity_rate(G, xi)
        ours = con.geodesic_acceleration(G, xi)
        assert np.allclose(ours, -free_rate, atol=RTOL * np.abs(free_rate).max() + 1e-14)
        assert np.allclose(con.levi_civita(G, xi, xi), ours, atol=1e-12)


def test_paper_eq9_for_a_diagonal_metric(rng: np.random.Generator) -> None:
    diagonal = np.diag(remus100_paper().metric)
    for _ in range(50):
        xi, xi_dot = rng.standard_normal(6), rng.standard_normal(6)
        expected = paper_eq9_acceleration(diagonal, xi, xi_dot)
        assert np.allclose(
            xi_dot + con.geodesic_acceleration(np.diag(diagonal), xi), expected, atol=1e-11
        )


def test_torsion_free_and_metric_compatible(rng: np.random.Generator) -> None:
    for _ in range(50):
        G = random_spd(rng)
        a, b, c = rng.standard_normal((3, 6))
        torsion = con.levi_civita(G, a, b) - con.levi_civita(G, b, a) - lie_bracket(a, b)
        assert np.abs(torsion).max() < 1e-11
        # left-invariant fields have constant inner products: c(G(a, b)) = 0
        compat = con.levi_civita(G, c, a) @ G @ b + a @ G @ con.levi_civita(G, c, b)
        assert abs(compat) < 1e-9
        assert np.allclose(con.symmetric_product(G, a, b), con.symmetric_product(G, b, a))


def test_drag_enters_with_the_sign_the_controls_must_supply() -> None:
    v = remus100_paper()
    V = np.array([1.5, 0, 0, 0, 0, 0])
    acc = con.connection_with_drag(v.metric, v.drag, V)
    # steady surge at 1.5 m/s needs thrust D1 u^2 = 3.9 * 2.25 N forward
    assert np.allclose(v.metric @ acc, [3.9 * 2.25, 0, 0, 0, 0, 0], rtol=1e-14)
    # pure surge has no geodesic part (Omega x M nu = 0): reversing it reverses all
    assert np.allclose(con.connection_with_drag(v.metric, v.drag, -V), -acc)


def test_reversing_v_reverses_the_drag_but_not_the_geodesic_part(
    rng: np.random.Generator,
) -> None:
    """For a generic V the geodesic part is even in V (from Kirchhoff's equations, an
    independent formula: nabla_V V = -V' of the free motion) and the drag part odd."""
    v = remus100_paper()
    for _ in range(20):
        V = rng.standard_normal(6)
        forward = con.connection_with_drag(v.metric, v.drag, V)
        backward = con.connection_with_drag(v.metric, v.drag, -V)
        geodesic = -kirchhoff_velocity_rate(v.metric, V)
        drag = np.linalg.solve(v.metric, v.drag * V * np.abs(V))
        assert np.linalg.norm(geodesic) > 1e-2 * np.linalg.norm(drag)  # both parts matter
        assert np.allclose(forward, geodesic + drag, rtol=1e-12, atol=1e-12)
        assert np.allclose(backward, geodesic - drag, rtol=1e-12, atol=1e-12)


def test_drag_tensor_agrees_with_v_abs_v_on_its_orthant(rng: np.random.Generator) -> None:
    v = remus100_paper()
    for _ in range(20):
        V = rng.standard_normal(6)
        T = con.drag_tensor(v.metric, v.drag, np.sign(V))
        assert np.allclose(
            np.einsum("ijk,j,k->i", T, V, V), con.drag_acceleration(v.metric, v.drag, V), atol=1e-13
        )


def test_numeric_table_is_the_symbolic_table_evaluated() -> None:
    import sympy as sp

    v = remus100_paper()
    table = con.christoffel_table(v.metric)
    _, symbols = con.symbolic_metric()
    values = dict(zip(symbols, np.diag(v.metric), strict=True))
    for (i, j), entry in con.symbolic_christoffel_table().items():
        numeric = np.array([float(sp.N(e.subs(values))) for e in entry])
        assert np.allclose(table[i - 1, j - 1], numeric, atol=1e-12)


def test_stacks_of_fields_are_each_field_s_product(rng: np.random.Generator) -> None:
    # the planner evaluates the connection on stacks (N, 6) (its batched control
    # factors, planning/controls.py): each row is
    # that row's Kirchhoff rate (N = 4, not 6, so that a transposed solve cannot pass)
    G = random_spd(rng, condition=30.0)
    V = rng.standard_normal((4, 6))
    stacked = con.geodesic_acceleration(G, V)
    assert stacked.shape == (4, 6)
    for row, v in zip(stacked, V, strict=True):
        np.testing.assert_allclose(row, -kirchhoff_velocity_rate(G, v), rtol=1e-10, atol=1e-12)


def test_drag_tensor_on_the_orthants_boundaries() -> None:
    # velocities with zero components (pure surge; surge and yaw; one zero among
    # six) are where a vehicle mostly flies: np.sign gives 0 there (as the service's
    # drag_signs does), and Delta_s(V, V) must still be G^-1 D V|V|, computed here
    # from the definition (a solve, not the module's drag_acceleration), with the
    # components of sign 0 giving nothing: measured 2.0e-16 of the term; bound 2e-15
    v = remus100_paper()
    G, D = np.asarray(v.metric), np.asarray(v.drag)
    assert np.all(D > 0.0)  # every component's drag is seen
    for V in (
        np.array([1.5, 0, 0, 0, 0, 0.0]),
        np.array([1.5, 0, 0, 0, 0, -0.2]),
        np.array([-0.4, 0.1, 0.3, 0.0, 0.05, 0.2]),
    ):
        T = con.drag_tensor(G, D, np.sign(V))
        assert np.all(np.isfinite(T))
        for j in np.flatnonzero(V == 0.0):
            assert np.all(T[:, j, j] == 0.0)
        expected = np.linalg.solve(G, D * V * np.abs(V))
        np.testing.assert_allclose(
            np.einsum("ijk,j,k->i", T, V, V), expected, rtol=0, atol=2e-15 * np.abs(expected).max()
        )
