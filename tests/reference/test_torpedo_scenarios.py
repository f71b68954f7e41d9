"""The three torpedo scenarios of the paper's Section 6 (REMUS, viscous fluid),
re-derived and checked by simulation.

Paper: (1) T1, T2, T3 -> only pure surge; (2) T1..T4 -> surge and roll (axial);
(3) T1, T5 -> T1, T5 and all their combinations.  First principles (pinned here,
listed in docs/paper-notes.md): (1) also every rotation in the pitch-yaw plane
(j2 = j3 for REMUS); (2) also every pure rotation; (3) only pure surge and two
rays of reverse turns, T5 itself is not decoupling in a viscous fluid (nor in an
ideal one)."""

from __future__ import annotations

import numpy as np

from models.actuators import torpedo_inputs
from models.decoupling import analyse_decoupling, check_candidate
from models.plant import Plant
from models.vehicle import remus100_paper
from tests.reference.kinematic import follow

SURGE = np.array([1.0, 0, 0, 0, 0, 0])


def spans(result, *axes: int) -> bool:  # type: ignore[no-untyped-def]
    """Some subspace family is exactly the span of these coordinate axes (0-based)."""
    target = np.eye(6)[:, list(axes)]
    return any(
        f.kind == "subspace"
        and f.dimension == len(axes)
        and np.allclose(f.basis @ f.basis.T, target @ target.T, atol=1e-9)
        for f in result.families
    )


def test_scenario_1_surge_pitch_yaw() -> None:
    v = remus100_paper()
    actuators = torpedo_inputs(v, "torpedo-surge-pitch-yaw")
    result = analyse_decoupling(Plant(v, actuators, "viscous"))
    assert spans(result, 0) and spans(result, 4, 5) and len(result.families) == 2
    assert result.kinematically_controllable and result.lie_algebra_dimension == 6
    # a yaw-and-pitch turn on the spot, which the paper misses, is followed exactly
    V = np.array([0, 0, 0, 0, 0.3, 0.5])
    dp, da, residual = follow(v, actuators, "viscous", V, duration_s=20.0)
    assert residual < 1e-12 and dp < 1e-6 and da < 1e-6


def test_scenario_2_surge_roll_pitch_yaw() -> None:
    v = remus100_paper()
    actuators = torpedo_inputs(v, "torpedo-surge-roll-pitch-yaw")
    result = analyse_decoupling(Plant(v, actuators, "viscous"))
    assert spans(result, 0, 3) and spans(result, 3, 4, 5) and len(result.families) == 2
    V = np.array([0, 0, 0, 0.4, -0.2, 0.3])
    dp, da, residual = follow(v, actuators, "viscous", V, duration_s=20.0)
    assert residual < 1e-12 and dp < 1e-6 and da < 1e-6


def test_scenario_3_surge_and_rudder_the_paper_turn_is_not_kinematic() -> None:
    v = remus100_paper()
    actuators = torpedo_inputs(v, "torpedo-surge-rudder")
    viscous = analyse_decoupling(Plant(v, actuators, "viscous"))
    kinds = sorted(f.kind for f in viscous.families)
    assert kinds == ["ray", "ray", "subspace"] and spans(viscous, 0)
    for ray in (f for f in viscous.families if f.kind == "ray"):
        assert ray.basis[0, 0] < 0  # the exact turns run in reverse
    assert viscous.lie_algebra_dimension == 3 and not viscous.kinematically_controllable
    # T5 itself: in span, not decoupling; following it misses the planned pose
    T5 = actuators.fields[:, 1] / np.linalg.norm(actuators.fields[:, 1])
    check = check_candidate(Plant(v, actuators, "viscous"), T5)
    assert check.in_span and not check.decoupling and check.residual > 1e-3
    V = 30.0 * T5 / np.linalg.norm(T5[3:]) * np.pi / 30.0  # a half turn of yaw
    dp, _, residual = follow(v, actuators, "viscous", V, duration_s=30.0)
    assert residual > 1e-2 and dp > 0.1
    # the reverse ray is exact: a simulated half turn lands on exp(V) to 1e-6
    ray = next(f for f in viscous.families if f.kind == "ray")
    V = ray.basis[:, 0] * np.pi / abs(ray.basis[5, 0])
    dp, da, residual = follow(v, actuators, "viscous", V, duration_s=60.0)
    assert residual < 1e-12 and dp < 1e-6 and da < 1e-6
    # ideal fluid: surge and the line of sway-yaw without surge
    ideal = analyse_decoupling(Plant(v, actuators, "ideal"))
    assert sorted(f.kind for f in ideal.families) == ["subspace", "subspace"]
    sway_yaw = next(f for f in ideal.families if abs(f.basis[0, 0]) < 1e-12)
    assert np.allclose(sway_yaw.basis[[0, 2, 3, 4], 0], 0, atol=1e-12)
