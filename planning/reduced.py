"""The reduced model of a physical plant: what the kinematic planner can plan on when
the physical vehicle has no kinematic plan, to start the OCP from.

Physical fins give no force without forward flow (their fields scale with ``u |u|``
and vanish at rest), so a fin-steered vehicle has no rest-to-rest kinematic motion
that turns (``docs/paper-notes.md``, section 12), and the decoupling analysis and the
planner do not hold the lift tensor of a physical vehicle.  The paper's own reduction
of the REMUS 100 does have such plans: fins as constant fields that add a surge force
to their moment (the paper's ``T2 = surge + pitch``, ``T3 = surge + yaw``, Section 6)
on a neutral vehicle without lift.  :func:`reduced_plant` maps a physical plant onto
it, input by input:

- a propeller: ``T1``, surge thrust;
- the stern-plane pair: ``T2``, surge and pitch;
- the rudder pair: ``T3``, surge and yaw;
- a thruster: its own wrench (a thruster acts at rest);
- a jammed fin: left out (on the physical vehicle it is a constant disturbance, which
  the reduced model has no flow to make).

The vehicle is ``remus100-paper-inertia`` (the paper's metric with the rigid-body
inertias, neutral, ``C_G = C_B``) for the ``remus100`` vehicle, and for another
vehicle the same vehicle without its lift and cross drag.  A positively buoyant
vehicle has no rest in the reduced model either (``T1..T3`` have no heave), which is
why the REMUS 100 is replaced and not merely stripped of its lift.

The reduced plan is a guess for the OCP, not a plan: its states are the starting
trajectory and its controls (newtons of a model that does not exist) are replaced by
the physical actuators' nominal commands (``ocp.guess.nominal_commands``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from models.actuators import Thruster, from_wrenches, thruster_wrench, torpedo_wrenches
from models.physical_actuators import FinPair, PhysicalActuatorSet, Propeller
from models.plant import Plant
from models.vehicle import remus100_paper_inertia

# the paper's input standing in for each kind of physical actuator (Section 6)
_PAPER_INPUT = {"propeller": "T1", "stern": "T2", "rudder": "T3"}


@dataclass(frozen=True)
class ReducedPlant:
    """The reduced plant and, for the notes of a result, what it is: ``description``
    names the vehicle and the input standing in for each physical actuator."""

    plant: Plant
    description: str


def reduced_plant(plant: Plant) -> ReducedPlant | None:
    """The paper-style reduced model of a plant with physical actuators or a lifting
    vehicle (see the module's docstring); ``None`` when the plant is already one the
    planner holds, or when no actuator is left to plan with."""
    actuators = plant.actuators
    if not (actuators.is_physical or plant.vehicle.has_lift):
        return None
    if plant.vehicle.name == "remus100":
        vehicle = remus100_paper_inertia()
    elif not plant.vehicle.has_lift:
        vehicle = plant.vehicle
    else:
        vehicle = dataclasses.replace(
            plant.vehicle,
            name=f"{plant.vehicle.name} without lift",
            lift=np.zeros((6, 6, 6)),
            drag_coupling=np.zeros((6, 6)),
        )
    paper = torpedo_wrenches()
    columns, names, roles = [], [], []
    parts = actuators.parts if isinstance(actuators, PhysicalActuatorSet) else ()
    if not isinstance(actuators, PhysicalActuatorSet):
        # a lifting vehicle with constant-field actuators: the same inputs
        columns = list((plant.vehicle.metric @ actuators.fields).T)
        names = list(actuators.names)
        roles = [f"{n} as itself" for n in names]
    for part in parts:
        if isinstance(part, Propeller):
            key = "propeller"
        elif isinstance(part, FinPair):
            if part.is_jammed:
                roles.append(f"{part.name} (jammed) left out")
                continue
            key = part.plane
        elif isinstance(part, Thruster):
            columns.append(thruster_wrench(part.position_m, part.direction))
            names.append(part.name)
            roles.append(f"{part.name} as itself")
            continue
        else:  # pragma: no cover - PhysicalActuator is a closed union
            continue
        columns.append(paper[_PAPER_INPUT[key]])
        names.append(part.name)
        roles.append(f"{part.name} as {_PAPER_INPUT[key]}")
    if not columns:
        return None
    reduced = from_wrenches(vehicle, np.column_stack(columns), names, units=["N"] * len(names))
    return ReducedPlant(
        Plant(vehicle, reduced, plant.fluid, plant.current_ned),
        f"{vehicle.name} with {', '.join(roles)}",
    )


__all__ = ["ReducedPlant", "reduced_plant"]
