"""The closed loop's compiled right-hand side gives casadi's virtual machine's numbers,
so that which one flies is a matter of speed only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tracking.closed_loop as closed_loop
import tracking.compiled_rhs as compiled_rhs
from models.actuators import torpedo_inputs
from models.dynamics import DynamicsModel
from models.plant import Plant
from models.se3 import euler_zyx_to_rotation, se3_from_parts
from models.vehicle import remus100_paper
from planning.planner import Limits, PlanOptions, plan_motion
from tests.ci import in_ci
from tracking.closed_loop import Flight, compile_right_hand_side, simulate_flights
from tracking.errors import state_from_error
from tracking.lqr import design_tracking
from tracking.verification import perturbed_vehicle

NO_COMPILER = (
    "no C compiler on this machine ($CC, else cc; AUVPLAN_COMPILE_RHS=0 also turns it off; "
    ".ci/run installs Debian's gcc)"
)


@pytest.fixture
def c_compiler() -> str:
    """The C compiler the compiled right-hand side uses.  Without one the test skips,
    except under CI (``CI=true``), where .ci/run installs gcc: there it fails, so that CI
    cannot go green with the compiled path untested."""
    cc = compiled_rhs.compiler()
    if cc is None:
        if in_ci():
            pytest.fail(f"{NO_COMPILER}; CI=true, so the compiled right-hand side may not skip")
        pytest.skip(NO_COMPILER)
    return cc


def _fresh(monkeypatch: pytest.MonkeyPatch) -> None:
    # no integrator or compiled function left over from another test
    monkeypatch.setattr(closed_loop, "_RUNS", type(closed_loop._RUNS)())
    monkeypatch.setattr(compiled_rhs, "_sources", {})
    monkeypatch.setattr(compiled_rhs, "_uses", {})
    monkeypatch.setattr(compiled_rhs, "_built", {})
    monkeypatch.setattr(compiled_rhs, "_failed", set())
    with compiled_rhs._settled:  # a compilation another test started in the background
        compiled_rhs._settled.wait_for(lambda: not compiled_rhs._pending, timeout=180)


@pytest.mark.usefixtures("c_compiler")
def test_compiled_flights_are_the_virtual_machine_flights_bit_for_bit(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20, 10]))
    start = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])
    goal = se3_from_parts(euler_zyx_to_rotation(0.0, 0.0, np.pi), [20.0, 10.0, 10.0])
    controller = plan_motion(plant, start, goal, Limits(2.0, 0.5)).tracking
    assert controller is not None
    x0 = controller.reference.states[0]
    offset = np.zeros(12)
    offset[1], offset[5] = 0.5, 0.1
    wrong = DynamicsModel(perturbed_vehicle(vehicle, 1.2, 0.9), plant.actuators)
    flights = [
        Flight(plant.dynamics, x0, np.zeros(3)),
        Flight(wrong, x0, np.zeros(3)),
        Flight(plant.dynamics, state_from_error(x0, offset), np.array([0.1, 0.05, 0.0])),
    ]
    models = tuple(f.model for f in flights)

    monkeypatch.setenv("AUVPLAN_COMPILE_RHS", "0")
    _fresh(monkeypatch)
    assert not compile_right_hand_side(models)  # compilation off: nothing built
    on_the_vm = simulate_flights(controller, flights, rtol=1e-8, atol=1e-8)

    monkeypatch.setenv("AUVPLAN_COMPILE_RHS", "1")
    monkeypatch.setenv("AUVPLAN_RHS_CACHE_DIR", str(tmp_path))
    _fresh(monkeypatch)
    assert compile_right_hand_side(models)
    libraries = list(tmp_path.glob("closed_loop_rhs_*.so"))
    assert len(libraries) == 1
    compiled = simulate_flights(controller, flights, rtol=1e-8, atol=1e-8)
    assert all(run.success for run in compiled)
    for a, b in zip(on_the_vm, compiled, strict=True):
        np.testing.assert_array_equal(a.states, b.states)

    # another process (here: a cleared memory) finds the library on disk, compiles nothing
    _fresh(monkeypatch)
    built = libraries[0].stat().st_mtime_ns
    assert compile_right_hand_side(models)
    assert libraries[0].stat().st_mtime_ns == built
    assert list(tmp_path.glob("closed_loop_rhs_*.so")) == libraries


def test_without_a_compiler_the_flights_fly_on_the_virtual_machine(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("CC", "no-such-compiler-here")
    monkeypatch.setenv("AUVPLAN_RHS_CACHE_DIR", str(tmp_path))
    _fresh(monkeypatch)
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"))
    assert not compile_right_hand_side((plant.dynamics,))
    start = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])
    plan = plan_motion(plant, start, se3_from_parts(np.eye(3), [15.0, 0.0, 10.0]), Limits(2, 0.5))
    assert plan.planned, plan.reason
    assert not list(tmp_path.iterdir())


@pytest.mark.usefixtures("c_compiler")
def test_a_library_that_does_not_load_is_flown_on_the_virtual_machine(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    # a cache shared with a machine of another kind: the file is there, but not a
    # library this process can load
    monkeypatch.setenv("AUVPLAN_RHS_CACHE_DIR", str(tmp_path))
    _fresh(monkeypatch)
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"))
    models = (plant.dynamics,)
    graph = closed_loop._closed_loop_dae(models)
    key = tuple(closed_loop._content_key(mo.vehicle, mo.actuators) for mo in models)
    _, digest = compiled_rhs._generate(graph)
    (tmp_path / f"closed_loop_rhs_{digest}.so").write_bytes(b"not a shared object")
    assert compiled_rhs.compiled_dae(key, graph, wait=True) is None
    start = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])
    plan = plan_motion(plant, start, se3_from_parts(np.eye(3), [15.0, 0.0, 10.0]), Limits(2, 0.5))
    assert plan.planned, plan.reason


@pytest.mark.usefixtures("c_compiler")
def test_a_set_of_plants_flown_once_or_twice_is_not_compiled(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    # a compilation costs about a second of CPU: a one-off actuator set must not pay it
    monkeypatch.setenv("AUVPLAN_RHS_CACHE_DIR", str(tmp_path))
    _fresh(monkeypatch)
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder"))
    models = (plant.dynamics,)
    graph = closed_loop._closed_loop_dae(models)
    key = tuple(closed_loop._content_key(mo.vehicle, mo.actuators) for mo in models)
    for _ in range(compiled_rhs.COMPILE_AFTER - 1):
        assert compiled_rhs.compiled_dae(key, graph) is None
    assert not compiled_rhs._pending and not list(tmp_path.iterdir())
    compiled_rhs.compiled_dae(key, graph)  # the third: compiled in the background
    with compiled_rhs._settled:
        compiled_rhs._settled.wait_for(lambda: not compiled_rhs._pending, timeout=180)
    assert len(list(tmp_path.glob("closed_loop_rhs_*.so"))) == 1
    assert compiled_rhs.compiled_dae(key, graph) is not None


@pytest.mark.usefixtures("c_compiler")
def test_a_flight_repeated_moves_to_the_compiled_function_once_it_is_built(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    # the integrator of a reference is cached on its sample times: one built on the VM
    # before the compilation must not stay on the VM (the same request, flown again)
    monkeypatch.setenv("AUVPLAN_RHS_CACHE_DIR", str(tmp_path))
    _fresh(monkeypatch)
    vehicle = remus100_paper()
    plant = Plant(vehicle, torpedo_inputs(vehicle, "torpedo-surge-rudder", max_controls=[20, 10]))
    start = se3_from_parts(np.eye(3), [0.0, 0.0, 10.0])
    goal = se3_from_parts(np.eye(3), [15.0, 0.0, 10.0])
    plan = plan_motion(
        plant, start, goal, Limits(2.0, 0.5), PlanOptions(verify=False)
    )  # not flown yet
    controller = design_tracking(plant, plan.samples)
    flight = [Flight(plant.dynamics, controller.reference.states[0], np.zeros(3))]
    runs = [simulate_flights(controller, flight)[0] for _ in range(compiled_rhs.COMPILE_AFTER)]
    assert [r.compiled for r in closed_loop._RUNS.values()] == [False]
    with compiled_rhs._settled:
        compiled_rhs._settled.wait_for(lambda: not compiled_rhs._pending, timeout=180)
    again = simulate_flights(controller, flight)[0]
    assert [r.compiled for r in closed_loop._RUNS.values()] == [True]
    np.testing.assert_array_equal(again.states, runs[0].states)
