"""The decoupling families: exact (every member passes the definition) and complete
(an independent numerical search finds no decoupling field outside them).

The search minimises ``|A nabla~_V V|`` over unit ``V`` in span Y from random
starts with scipy's least squares, calling only ``models.connection``; a converged
zero (relative residual below 1e-12) must lie in a reported family (to 1e-6).
Members must pass ``check_candidate`` at the library's 1e-9 relative tolerance."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.optimize import least_squares

from models import actuators as act
from models.connection import connection_with_drag
from models.decoupling import DecouplingResult, analyse_decoupling, check_candidate
from models.plant import Plant
from models.vehicle import Vehicle, diagonal_vehicle, remus100_paper
from tests.oracles import random_spd

UNIQUE = diagonal_vehicle("unique", 30.0, [50, 40, 70, 3, 5, 2], [10, 20, 30, 1, 2, 3])
SEARCH_STARTS = 20


def decoupling_zeros(
    vehicle: Vehicle,
    Y: np.ndarray,
    fluid: str,
    rng: np.random.Generator,
    starts: int = SEARCH_STARTS,
) -> list[np.ndarray]:
    """Unit decoupling fields found by an independent search from random starts."""
    q, _ = np.linalg.qr(Y, mode="complete")
    span, comp = q[:, : Y.shape[1]], q[:, Y.shape[1] :]
    drag = None if fluid == "ideal" else vehicle.drag
    scale = np.linalg.norm(vehicle.metric, 2) * np.linalg.norm(vehicle.metric_inverse, 2)

    def residual(y: np.ndarray) -> np.ndarray:
        V = span @ y
        return np.concatenate(
            [comp.T @ connection_with_drag(vehicle.metric, drag, V) / scale, [y @ y - 1.0]]
        )

    zeros = []
    for _ in range(starts):
        y0 = rng.standard_normal(span.shape[1])
        sol = least_squares(
            residual, y0 / np.linalg.norm(y0), xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=400
        )
        if np.linalg.norm(sol.fun) < 1e-12:
            zeros.append(span @ sol.x / np.linalg.norm(sol.x))
    return zeros


def assert_exact(
    vehicle: Vehicle,
    actuators: act.ActuatorSet,
    fluid: str,
    result: DecouplingResult,
    rng: np.random.Generator,
) -> None:
    # a case with no family would check nothing here: every caller's set has one
    # (measured: 1 to 61 families); sets with none are test_no_field_where_none_is_reported's
    assert result.families, "no decoupling family to check"
    for family in result.families:
        assert family.members.shape[0] >= 1, family.description
        for V in family.members:
            check = check_candidate(Plant(vehicle, actuators, fluid), V)  # type: ignore[arg-type]
            assert check.decoupling, (family.description, check.residual)
            assert family.contains(V)
        if family.kind == "subspace":
            for _ in range(5):  # every combination, with either sign
                V = family.basis @ rng.standard_normal(family.dimension)
                assert check_candidate(Plant(vehicle, actuators, fluid), V).decoupling  # type: ignore[arg-type]
        if family.kind == "ray" and fluid == "viscous":
            assert not check_candidate(
                Plant(vehicle, actuators, fluid), -family.basis[:, 0]
            ).decoupling  # type: ignore[arg-type]


def assert_complete(
    vehicle: Vehicle,
    actuators: act.ActuatorSet,
    fluid: str,
    result: DecouplingResult,
    rng: np.random.Generator,
) -> int:
    zeros = decoupling_zeros(vehicle, actuators.fields, fluid, rng)
    # a search that finds nothing checks nothing (measured: all 20 starts converge to a
    # zero on every set given here)
    assert zeros, "the independent search found no decoupling field to check"
    for V in zeros:
        assert any(f.contains(V, tol=1e-6) for f in result.families), (
            V,
            [f.description for f in result.families],
        )
    return len(zeros)


SUBSETS = [s for k in range(1, 7) for s in itertools.combinations(range(1, 7), k)]


@pytest.mark.parametrize("subset", SUBSETS, ids=lambda s: "".join(map(str, s)))
def test_coordinate_subsets_exact_and_complete(subset: tuple[int, ...]) -> None:
    rng = np.random.default_rng(sum(10**k * i for k, i in enumerate(subset)))
    actuators = act.coordinate_inputs(UNIQUE, subset)
    for fluid in ("ideal", "viscous"):
        result = analyse_decoupling(Plant(UNIQUE, actuators, fluid))
        assert_exact(UNIQUE, actuators, fluid, result, rng)
        assert_complete(UNIQUE, actuators, fluid, result, rng)


@pytest.mark.parametrize("preset", sorted(act.TORPEDO_PRESETS))
@pytest.mark.parametrize("fluid", ["ideal", "viscous"])
def test_torpedo_sets_exact_and_complete(preset: str, fluid: str) -> None:
    rng = np.random.default_rng(1)
    v = remus100_paper()
    actuators = act.torpedo_inputs(v, preset)
    result = analyse_decoupling(Plant(v, actuators, fluid))  # type: ignore[arg-type]
    assert_exact(v, actuators, fluid, result, rng)
    found = assert_complete(v, actuators, fluid, result, rng)
    assert found > 0  # the search does find the decoupling fields (it is not vacuous)


def random_thrusters(seed: int) -> tuple[Vehicle, act.ActuatorSet, np.random.Generator]:
    """A full metric and 2 to 5 random thrusters (the count drawn from the seed)."""
    rng = np.random.default_rng(100 + seed)
    G = random_spd(rng, condition=20.0)
    v = Vehicle("full", 20.0, G, rng.uniform(0.5, 5.0, 6), 196.2, 196.2)
    count = int(rng.integers(2, 6))
    thrusters = [
        act.Thruster(f"t{k}", tuple(rng.uniform(-1, 1, 3)), tuple(rng.standard_normal(3)))
        for k in range(count)
    ]
    return v, act.from_thrusters(v, thrusters), rng


# Seeds whose sets have 4 or 5 thrusters: 6 - m quadratic equations in m unknowns leave
# a cone of decoupling fields (measured: 1 cone ideal, 24 to 61 viscous).  With 2 or 3
# (seeds 1, 4, 7) there is generically none: that case is checked apart, so that no
# parametrised case passes with nothing to check.
@pytest.mark.parametrize("seed", [0, 2, 3, 5, 6, 8])
def test_random_thrusters_on_a_full_metric(seed: int) -> None:
    v, actuators, rng = random_thrusters(seed)
    assert actuators.size >= 4
    for fluid in ("ideal", "viscous"):
        result = analyse_decoupling(Plant(v, actuators, fluid))
        assert_exact(v, actuators, fluid, result, rng)
        assert assert_complete(v, actuators, fluid, result, rng) > 0


@pytest.mark.parametrize("seed", [1, 4, 7])
def test_no_field_where_none_is_reported(seed: int) -> None:
    # 2 or 3 random thrusters: no family reported, and the independent search, from 20
    # starts, stays well away from a zero: its least residual (the part of nabla~_V V
    # outside span Y and |y|^2 - 1, scaled) measured 5.9e-4 to 1.6e-2, where a zero is
    # below 1e-12
    v, actuators, rng = random_thrusters(seed)
    assert actuators.size <= 3
    q, _ = np.linalg.qr(actuators.fields, mode="complete")
    span, comp = q[:, : actuators.size], q[:, actuators.size :]
    scale = np.linalg.norm(v.metric, 2) * np.linalg.norm(v.metric_inverse, 2)
    for fluid in ("ideal", "viscous"):
        assert not analyse_decoupling(Plant(v, actuators, fluid)).families
        drag = None if fluid == "ideal" else v.drag

        def residual(y: np.ndarray, drag: np.ndarray | None = drag) -> np.ndarray:
            V = span @ y
            outside = comp.T @ connection_with_drag(v.metric, drag, V) / scale
            return np.concatenate([outside, [y @ y - 1.0]])

        best = np.inf
        for _ in range(SEARCH_STARTS):
            y0 = rng.standard_normal(actuators.size)
            sol = least_squares(
                residual, y0 / np.linalg.norm(y0), xtol=1e-15, ftol=1e-15, gtol=1e-15,
                max_nfev=400,
            )  # fmt: skip
            best = min(best, float(np.linalg.norm(sol.fun)))
        assert best > 1e-4, (seed, fluid, best)


def test_sectors_on_extreme_thrusters_exact_and_complete() -> None:
    # schemathesis's case (remus100-paper, three thrusters of 1e6 N up to 1 km off the
    # origin): sectors whose faces hold a component at zero raised a KeyError
    rng = np.random.default_rng(7)
    v = remus100_paper()
    thrusters = [
        act.Thruster("a", (798.6144902426465, 0.0, 0.0), (1e6, -958208.457416311, 0.0)),
        act.Thruster(
            "b", (-2.00001, -961.2859012961343, 0.0), (710363.1964043092, 0.0, -110076.4042642013)
        ),
        act.Thruster(
            "c", (680.931757912123, 480.02198605845047, -1e-246), (0.0, -979909.8350068136, 0.0)
        ),
    ]
    actuators = act.from_thrusters(v, thrusters)
    result = analyse_decoupling(Plant(v, actuators, "viscous"))
    assert any(f.kind == "ray" and f.sign_conditions for f in result.families)
    assert_exact(v, actuators, "viscous", result, rng)
    assert_complete(v, actuators, "viscous", result, rng)


def test_six_inputs_everything_decouples() -> None:
    v = remus100_paper()
    result = analyse_decoupling(Plant(v, act.coordinate_inputs(v, range(1, 7)), "viscous"))
    assert result.fully_actuated and result.kinematically_controllable
    assert [f.kind for f in result.families] == ["subspace"] and result.families[0].dimension == 6


def test_quadric_cone_of_five_inputs_is_reported_with_its_equation() -> None:
    # I_1..I_5: the only condition is the yaw component of nabla_V V,
    # (m2 - m1) V1 V2 + (j2 - j1) V4 V5 = 0 (paper eq. 9), in velocity components V_i
    actuators = act.coordinate_inputs(UNIQUE, [1, 2, 3, 4, 5])
    result = analyse_decoupling(Plant(UNIQUE, actuators, "ideal"))
    (cone,) = result.families
    assert cone.kind == "cone" and cone.dimension == 5 and len(cone.equations) == 1
    m1, m2, _, j1, j2, _ = np.diag(UNIQUE.metric)
    rng = np.random.default_rng(0)
    for _ in range(20):  # points of the analytic cone are members, others are not
        V = rng.standard_normal(6)
        V[5] = 0.0
        V[4] = -(m2 - m1) * V[0] * V[1] / ((j2 - j1) * V[3])
        assert cone.contains(V, tol=1e-9)
        V[4] *= 1.5
        assert not cone.contains(V, tol=1e-6)


def test_candidate_check_reports_span_and_residual() -> None:
    v = remus100_paper()
    actuators = act.torpedo_inputs(v, "torpedo-surge-rudder")
    surge = check_candidate(Plant(v, actuators, "viscous"), [1, 0, 0, 0, 0, 0])
    assert surge.in_span and surge.decoupling and surge.residual == 0.0
    t5 = check_candidate(Plant(v, actuators, "viscous"), actuators.fields[:, 1])
    assert t5.in_span and not t5.decoupling and t5.residual > 1e-3
    off = check_candidate(Plant(v, actuators, "viscous"), [0, 0, 1, 0, 0, 0])
    assert not off.in_span and np.isclose(off.span_residual, 1.0)


def test_cached_call_returns_the_same_result() -> None:
    v = remus100_paper()
    a1 = act.torpedo_inputs(v, "torpedo-surge-rudder")
    a2 = act.torpedo_inputs(remus100_paper(), "torpedo-surge-rudder")
    assert analyse_decoupling(Plant(v, a1, "viscous")) is analyse_decoupling(
        Plant(v, a2, "viscous")
    )
