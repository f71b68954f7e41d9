"""Proposition 7 (ideal fluid, coordinate inputs) re-derived for all 63 subsets.

For each subset the paper's stated families (``paper_claims.py``) are compared with
the library's, whose exactness and completeness ``tests/models/test_decoupling.py``
checks independently.  Two kinds of disagreement are pinned:

- *false claims*: a span the paper calls decoupling that is not (a random member
  leaves a residual above 1e-3);
- *omissions*: decoupling fields outside every family the paper lists.

Kinetically unique metric: diag(50, 40, 70, 3, 5, 2).  The omitted planes of the
{i, j, i+3, j+3} cases exist exactly when (m_i - m_j)(j_j - j_i) > 0, which holds
for this metric for all three pairs and fails for REMUS (m1 < m2, j1 < j2)."""

from __future__ import annotations

import numpy as np
import pytest

from models import actuators as act
from models.decoupling import analyse_decoupling, check_candidate
from models.plant import Plant
from models.vehicle import Vehicle, diagonal_vehicle
from tests.reference.paper_claims import all_subsets, paper_families

UNIQUE = diagonal_vehicle("unique", 30.0, [50, 40, 70, 3, 5, 2], [10, 20, 30, 1, 2, 3])

FALSE_CLAIMS = {
    # one translation and the two rotations about the other axes: Case 3(3) says every
    # combination decouples; the translation-rotation products leave span Y
    (1, 5, 6): [{1, 5, 6}],
    (2, 4, 6): [{2, 4, 6}],
    (3, 4, 5): [{3, 4, 5}],
    # Case 5(1)(b) read literally (three translations): (m_a - m_b) V_a V_b must vanish
    (1, 2, 3, 4, 5): [{1, 2, 3}],
    (1, 2, 3, 4, 6): [{1, 2, 3}],
    (1, 2, 3, 5, 6): [{1, 2, 3}],
}
OMISSIONS = {
    (1, 2, 4, 5),
    (1, 3, 4, 6),
    (2, 3, 5, 6),  # two mixed planes each
    # five inputs: a quadric cone, larger than the union of the listed subspaces
    (1, 2, 3, 4, 5),
    (1, 2, 3, 4, 6),
    (1, 2, 3, 5, 6),
    (1, 2, 4, 5, 6),
    (1, 3, 4, 5, 6),
    (2, 3, 4, 5, 6),
}


def disagreements(
    vehicle: Vehicle, subset: tuple[int, ...], claims: list[frozenset[int]]
) -> tuple[list[set[int]], bool]:
    rng = np.random.default_rng(len(subset))
    actuators = act.coordinate_inputs(vehicle, subset)
    Ginv = np.linalg.inv(vehicle.metric)
    false = []
    for claim in claims:
        idx = [i - 1 for i in sorted(claim)]
        members = [Ginv[:, idx] @ rng.standard_normal(len(idx)) for _ in range(5)]
        checks = [check_candidate(Plant(vehicle, actuators, "ideal"), V) for V in members]
        if not all(c.decoupling for c in checks):
            assert max(c.residual for c in checks) > 1e-3  # clearly false, not rounding
            false.append(set(claim))
    result = analyse_decoupling(Plant(vehicle, actuators, "ideal"))
    omitted = any(
        not any(np.all(np.abs(np.delete(V, [i - 1 for i in c])) < 1e-9) for c in claims)
        for f in result.families
        for V in f.members
    )
    return false, omitted


@pytest.mark.parametrize("subset", all_subsets(), ids=lambda s: "".join(map(str, s)))
def test_kinetically_unique(subset: tuple[int, ...]) -> None:
    false, omitted = disagreements(UNIQUE, subset, paper_families(subset))
    assert false == FALSE_CLAIMS.get(subset, [])
    assert omitted == (subset in OMISSIONS)


def test_omitted_planes_of_two_translations_two_rotations() -> None:
    # {1, 2, 4, 5}: V = a (X1 + t X4) + b (X2 + (m2/m1) t X5), t^2 = (m1 - m2) m1 / ((j2 - j1) m2)
    m1, m2, _, j1, j2, _ = np.diag(UNIQUE.metric)
    actuators = act.coordinate_inputs(UNIQUE, [1, 2, 4, 5])
    e = np.eye(6)
    for t in np.array([1.0, -1.0]) * np.sqrt((m1 - m2) * m1 / ((j2 - j1) * m2)):
        for a, b in ((1.0, 0.3), (-0.2, 1.1)):
            V = a * (e[0] + t * e[3]) + b * (e[1] + m2 / m1 * t * e[4])
            assert check_candidate(Plant(UNIQUE, actuators, "ideal"), V).decoupling


@pytest.mark.parametrize(
    ("metric", "subset", "claimed"),
    [
        # Case 3(1): m2 = m3 adds the axial plane {2, 3}; m1 = m2 = m3 makes all decouple
        ([50, 40, 40, 3, 5, 2], (1, 2, 3), [{1}, {2, 3}]),
        ([40, 40, 40, 3, 5, 2], (1, 2, 3), [{1, 2, 3}]),
        # Case 4(1), k = 6: m3 = m1 adds {1, 3, 6}; m1 = m2 = m3 makes all decouple
        ([50, 40, 50, 3, 5, 2], (1, 2, 3, 6), [{3, 6}, {1, 2, 6}, {1, 3, 6}]),
        ([40, 40, 40, 3, 5, 2], (1, 2, 3, 6), [{1, 2, 3, 6}]),
    ],
)
def test_symmetric_metrics_named_by_the_paper(
    metric: list[float], subset: tuple[int, ...], claimed: list[set[int]]
) -> None:
    vehicle = diagonal_vehicle("sym", 30.0, metric, [1] * 6)
    false, omitted = disagreements(vehicle, subset, [frozenset(c) for c in claimed])
    assert false == [] and not omitted
