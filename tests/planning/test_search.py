"""The batched search for concatenations of motions, on families whose solutions are
known in closed form (the planner's tests cover the decoupling families of real
vehicles)."""

from __future__ import annotations

import numpy as np
import pytest

from models.decoupling import DecouplingFamily
from models.se3 import se3_exp, se3_inverse, se3_log
from planning.search import SEARCH_TOLERANCE, SequenceBatch, compose, solve_sequences

E = np.eye(6)


def family(kind: str, *columns: int, equations=(), signs=()) -> DecouplingFamily:
    basis = E[:, list(columns)]
    return DecouplingFamily(kind, basis, tuple(equations), tuple(signs), basis.T.copy())  # type: ignore[arg-type]


def test_surge_then_yaw_recovers_the_extents() -> None:
    """``exp(a X1) exp(b X6)`` (surge then yaw) is solved by ``a = 7.5`` and ``b = -1.2``
    up to whole turns: every exact solution the search returns is one of them, to
    the search tolerance, and the shortest is among them."""
    surge, yaw = family("subspace", 0), family("subspace", 5)
    target = se3_exp(np.array([7.5, 0, 0, 0, 0, 0])) @ se3_exp(np.array([0, 0, 0, 0, 0, -1.2]))
    found = solve_sequences(
        [surge, yaw], [[0, 1]], se3_inverse(target), np.random.default_rng(0), 4, (7.5, 1.2), 2
    )
    exact = [c for c in found if c.exact]
    assert exact
    turns = []
    for c in exact:
        np.testing.assert_allclose(c.xis[0], [7.5, 0, 0, 0, 0, 0], atol=1e-9)
        np.testing.assert_allclose(c.xis[1, :5], 0.0, atol=1e-12)
        turns.append((c.xis[1, 5] + 1.2) / (2 * np.pi))
        assert np.linalg.norm(se3_log(se3_inverse(target) @ compose(c.xis))) <= 1e-9
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    assert 0 in np.round(turns)
    assert len(set(np.round(turns))) == len(turns)  # distinct: duplicates are merged


def test_a_ray_that_would_need_reversing_is_not_exact() -> None:
    """Surge only forward (a ray): a goal behind is not reached, and the closest point
    the search reports is the start (extent 0 at the bound)."""
    forward = family("ray", 0)
    target = se3_exp(np.array([-3.0, 0, 0, 0, 0, 0]))
    found = solve_sequences(
        [forward], [[0]], se3_inverse(target), np.random.default_rng(1), 3, (3.0, 0.5), 1
    )
    assert not any(c.exact for c in found)
    assert found[0].xis[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert found[0].error == pytest.approx(3.0, rel=1e-9)


def test_cone_and_sign_conditions_hold_at_an_exact_solution() -> None:
    """A cone ``{y1^2 - y2^2 = 0, y1 >= 0}`` in the (surge, sway) plane: the straight move
    along (1, 1) is its member, (1, -1) needs y2 < 0 ... which the cone allows, but
    the sign condition on sway (>= 0) does not."""
    Q = np.diag([1.0, -1.0])
    cone = family("cone", 0, 1, equations=[Q], signs=[(0, 1), (1, 1)])
    good = se3_exp(np.array([2.0, 2.0, 0, 0, 0, 0]))
    bad = se3_exp(np.array([2.0, -2.0, 0, 0, 0, 0]))
    rng = np.random.default_rng(2)
    hit = solve_sequences([cone], [[0]], se3_inverse(good), rng, 4, (3.0, 0.5), 2)
    assert any(c.exact for c in hit)
    xi = next(c for c in hit if c.exact).xis[0]
    np.testing.assert_allclose(xi, [2.0, 2.0, 0, 0, 0, 0], atol=1e-9)
    miss = solve_sequences([cone], [[0]], se3_inverse(bad), rng, 4, (3.0, 0.5), 2)
    assert not any(c.exact for c in miss)


def test_padded_batch_of_unequal_sequences_has_the_residuals_of_each() -> None:
    """Sequences of different lengths and sizes share one padded batch: each problem's
    pose residual equals that of its own composition (padding adds nothing)."""
    fams = [family("subspace", 0, 1), family("subspace", 5), family("ray", 3)]
    target = se3_exp(np.array([1.0, 2.0, 0.0, 0.3, 0.0, 0.4]))
    seqs = [[0], [1, 0, 2], [2, 1]]
    batch = SequenceBatch(fams, seqs, se3_inverse(target))
    rng = np.random.default_rng(3)
    z = rng.standard_normal((3, 1, batch.size))
    r = batch.residuals(z, np.arange(3))
    xis = batch.xis(z, np.arange(3))
    for p, seq in enumerate(seqs):
        g = se3_inverse(target) @ compose(xis[p, 0, : len(seq)])
        np.testing.assert_allclose(r[p, 0, :3], g[:3, 3], atol=1e-12)
        np.testing.assert_allclose(
            np.linalg.norm(r[p, 0, 3:6]), np.linalg.norm(se3_log(g)[3:]), atol=1e-12
        )
    assert SEARCH_TOLERANCE <= 1e-6  # well inside the planner's goal tolerance
