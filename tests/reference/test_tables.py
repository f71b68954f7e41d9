"""Paper Tables 1 and 2, re-derived symbolically (sympy, diagonal metric m_i, j_i, D_i).

Table 1 is reproduced entry for entry as ``nabla_{X_i} X_j`` in the standard basis
(its caption says ``nabla_{I_i^-1} I_j^-1``, which differs by ``1/(G_ii G_jj)``).
Table 2 prints ``-D_i/G_ii X_i``; first principles give ``+D_i/G_ii X_i`` (the
controls must supply the drag), which a simulation confirms."""

from __future__ import annotations

import numpy as np
import sympy as sp

from models.actuators import coordinate_inputs
from models.connection import (
    christoffel_table,
    input_covariant_table,
    symbolic_christoffel_table,
    symbolic_drag_table,
    symbolic_metric,
)
from models.dynamics import DynamicsModel, rest_state, simulate
from models.vehicle import remus100_paper

m1, m2, m3, j1, j2, j3 = sp.symbols("m1 m2 m3 j1 j2 j3", positive=True)

# Paper Table 1, transcribed: (i, j) -> (component k, coefficient of X_k)
PAPER_TABLE_1: dict[tuple[int, int], tuple[int, sp.Expr] | None] = {
    (1, 1): None,
    (1, 2): (6, -(m1 - m2) / (2 * j3)),
    (1, 3): (5, -(m3 - m1) / (2 * j2)),
    (1, 4): None,
    (1, 5): (3, (m3 - m1) / (2 * m3)),
    (1, 6): (2, (m1 - m2) / (2 * m2)),
    (2, 1): (6, -(m1 - m2) / (2 * j3)),
    (2, 2): None,
    (2, 3): (4, (m3 - m2) / (2 * j1)),
    (2, 4): (3, -(m3 - m2) / (2 * m3)),
    (2, 5): None,
    (2, 6): (1, (m1 - m2) / (2 * m1)),
    (3, 1): (5, -(m3 - m1) / (2 * j2)),
    (3, 2): (4, (m3 - m2) / (2 * j1)),
    (3, 3): None,
    (3, 4): (2, -(m3 - m2) / (2 * m2)),
    (3, 5): (1, (m3 - m1) / (2 * m1)),
    (3, 6): None,
    (4, 1): None,
    (4, 2): (3, (m3 + m2) / (2 * m3)),
    (4, 3): (2, -(m3 + m2) / (2 * m2)),
    (4, 4): None,
    (4, 5): (6, (j3 + j2 - j1) / (2 * j3)),
    (4, 6): (5, -(j3 + j2 - j1) / (2 * j2)),
    (5, 1): (3, -(m3 + m1) / (2 * m3)),
    (5, 2): None,
    (5, 3): (1, (m3 + m1) / (2 * m1)),
    (5, 4): (6, -(j3 - j2 + j1) / (2 * j3)),
    (5, 5): None,
    (5, 6): (4, (j3 - j2 + j1) / (2 * j1)),
    (6, 1): (2, (m2 + m1) / (2 * m2)),
    (6, 2): (1, -(m2 + m1) / (2 * m1)),
    (6, 3): None,
    (6, 4): (5, -(j3 - j2 - j1) / (2 * j2)),
    (6, 5): (4, (j3 - j2 - j1) / (2 * j1)),
    (6, 6): None,
}


def test_table_1_all_36_entries_symbolically() -> None:
    ours = symbolic_christoffel_table()
    assert len(PAPER_TABLE_1) == 36
    for key, entry in PAPER_TABLE_1.items():
        expected = sp.zeros(6, 1)
        if entry is not None:
            expected[entry[0] - 1] = entry[1]
        assert sp.simplify(ours[key] - expected) == sp.zeros(6, 1), key


def test_table_1_caption_basis_differs_by_the_metric() -> None:
    # nabla_{I_i^-1} I_j^-1 = nabla_{X_i} X_j / (G_ii G_jj), since I_i^-1 = X_i / G_ii
    v = remus100_paper()
    g = np.diag(v.metric)
    inputs = input_covariant_table(v.metric, np.linalg.inv(v.metric))
    expected = christoffel_table(v.metric) / np.outer(g, g)[:, :, None]
    assert np.allclose(inputs, expected, rtol=1e-12, atol=1e-15)


def test_table_2_sign_from_first_principles() -> None:
    D = sp.symbols("D1:7", nonnegative=True)
    G, _ = symbolic_metric()
    for i, entry in symbolic_drag_table().items():
        expected = sp.zeros(6, 1)
        expected[i - 1] = D[i - 1] / G[i - 1, i - 1]  # paper: -D_i / G_ii
        assert sp.simplify(entry - expected) == sp.zeros(6, 1)


def test_table_2_sign_confirmed_by_simulation() -> None:
    # Steady surge at 1.5 m/s: nabla~_V V = +D1 u^2 / m1 X_1 means a thrust of +D1 u^2.
    v = remus100_paper()
    model = DynamicsModel(v, coordinate_inputs(v, [1]))
    x0 = rest_state([0, 0, 0], [1, 0, 0, 0])
    x0[7] = 1.5
    t = np.linspace(0, 60, 4)
    first_principles = simulate(model, x0, lambda _t: np.array([3.9 * 1.5**2]), t)
    paper_sign = simulate(model, x0, lambda _t: np.array([-3.9 * 1.5**2]), t)
    assert np.allclose(first_principles.states[:, 7], 1.5, atol=1e-9)
    assert np.allclose(first_principles.states[-1, 0], 90.0, atol=1e-7)
    assert paper_sign.states[-1, 7] < 0.5  # the paper's sign brakes the vehicle
