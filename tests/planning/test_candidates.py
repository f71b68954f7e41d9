"""The planner's re-validation of a search candidate (``planning.planner._members_verified``):
a candidate is kept only if each of its displacements is a member of the family the
search assigned it to and, checked again on its own, a decoupling field.  A candidate
that fails either is dropped (the search never simulates it)."""

from __future__ import annotations

import numpy as np
import pytest

from models import actuators as act
from models.decoupling import DecouplingFamily, analyse_decoupling, check_candidate
from models.plant import Plant
from models.vehicle import remus100_paper
from planning.planner import _members_verified
from planning.search import Candidate

VEHICLE = remus100_paper()
ACTUATORS = act.torpedo_inputs(VEHICLE, "torpedo-surge-rudder")  # paper T1, T5


@pytest.fixture(scope="module")
def families() -> tuple[DecouplingFamily, ...]:
    found = analyse_decoupling(Plant(VEHICLE, ACTUATORS, "viscous")).families
    # surge (a subspace) and the two turning rays of the paper's survey vehicle
    assert sorted(f.kind for f in found) == ["ray", "ray", "subspace"]
    return tuple(found)


def index_of(families: tuple[DecouplingFamily, ...], kind: str) -> int:
    return next(k for k, f in enumerate(families) if f.kind == kind)


def verified(families: tuple[DecouplingFamily, ...], xis: np.ndarray, idx: tuple[int, ...]) -> bool:
    candidate = Candidate(np.atleast_2d(xis), idx, 0.0, True)
    return _members_verified(Plant(VEHICLE, ACTUATORS, "viscous"), list(families), candidate)


def test_members_of_their_families_are_kept(families: tuple[DecouplingFamily, ...]) -> None:
    surge, ray = index_of(families, "subspace"), index_of(families, "ray")
    xis = np.array([3.0 * families[surge].basis[:, 0], 2.0 * families[ray].basis[:, 0]])
    assert verified(families, xis, (surge, ray))
    # a zero displacement is no motion: nothing to check
    assert verified(families, np.vstack([xis, np.zeros(6)]), (surge, ray, ray))


def test_a_displacement_outside_its_family_is_dropped(
    families: tuple[DecouplingFamily, ...],
) -> None:
    ray = index_of(families, "ray")
    turn = families[ray].basis[:, 0]
    assert not verified(families, -turn, (ray,))  # the ray's negative half
    # a surge displacement assigned to a turning ray: decoupling, but not that family
    surge = families[index_of(families, "subspace")].basis[:, 0]
    assert check_candidate(Plant(VEHICLE, ACTUATORS, "viscous"), surge).decoupling
    assert not verified(families, surge, (ray,))


def test_a_family_member_that_is_not_decoupling_is_dropped(
    families: tuple[DecouplingFamily, ...],
) -> None:
    """A family that claims too much (here: the whole span of T1 and T5, a subspace) holds
    the rudder field T5 alone, which the second check finds not decoupling."""
    basis, _ = np.linalg.qr(ACTUATORS.fields)
    too_wide = DecouplingFamily("subspace", basis, (), (), np.zeros((0, 6)))
    rudder = ACTUATORS.fields[:, 1]
    assert too_wide.contains(rudder)
    check = check_candidate(Plant(VEHICLE, ACTUATORS, "viscous"), rudder)
    assert check.in_span and not check.decoupling
    wide = (*families, too_wide)
    assert not verified(wide, rudder, (len(wide) - 1,))
    # while a true member of the same wide family passes both checks
    assert verified(wide, families[index_of(families, "subspace")].basis[:, 0], (len(wide) - 1,))
