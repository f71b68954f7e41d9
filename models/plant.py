"""The plant: a vehicle, its working actuators, the fluid and the current, as one object.

Planning, the OCP refinement and tracking all need the same four things to
evaluate the forced dynamics; they take one :class:`Plant` instead of carrying
``(vehicle, actuators, fluid, current_ned)`` down every call.

``fluid`` is ``"viscous"`` (the vehicle's quadratic drag acts) or ``"ideal"``
(the same vehicle with its drag set to zero: the fluid is part of the model a
kinematic plan is exact for).  ``current_ned`` is a constant, uniform current
(m/s, NED); it only adds to the position rate (see :mod:`models.dynamics`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from models.actuators import ActuatorSet
from models.dynamics import DynamicsModel
from models.vehicle import ModelError, Vehicle

Array = NDArray[np.float64]
Fluid = Literal["ideal", "viscous"]
FLUIDS: tuple[Fluid, ...] = ("ideal", "viscous")


def _current(value: ArrayLike) -> Array:
    try:
        c = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ModelError("current_ned", "must be 3 finite numbers (m/s, NED)") from exc
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ModelError("current_ned", "must be 3 finite numbers (m/s, NED)")
    c.setflags(write=False)
    return c


@dataclass(frozen=True, eq=False)
class Plant:
    """What the forced dynamics need: vehicle, actuators, fluid and current.

    Frozen and picklable (a worker process receives it whole).  :attr:`dynamics` is
    the one dynamics model (its ``casadi.Function``) that the simulator, the OCP and
    tracking share; in the ideal fluid it is the vehicle without drag.
    """

    vehicle: Vehicle
    actuators: ActuatorSet
    fluid: Fluid = "viscous"
    current_ned: Array = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if self.fluid not in FLUIDS:
            raise ModelError("fluid", f"must be one of {', '.join(FLUIDS)}")
        object.__setattr__(self, "current_ned", _current(self.current_ned))

    @property
    def viscous(self) -> bool:
        return self.fluid == "viscous"

    @property
    def has_current(self) -> bool:
        return bool(np.any(self.current_ned != 0.0))

    @cached_property
    def model_vehicle(self) -> Vehicle:
        """The vehicle whose dynamics act: without drag (and lift) in the ideal fluid."""
        if self.fluid == "ideal":
            if self.vehicle.has_lift:
                return self.vehicle.without_viscous_forces()
            return dataclasses.replace(self.vehicle, drag=np.zeros(6))
        return self.vehicle

    @cached_property
    def dynamics(self) -> DynamicsModel:
        return DynamicsModel(self.model_vehicle, self.actuators)

    def with_current(self, current_ned: ArrayLike) -> Plant:
        return dataclasses.replace(self, current_ned=np.asarray(current_ned, dtype=float))

    def with_vehicle(self, vehicle: Vehicle) -> Plant:
        """The same actuators, fluid and current on another vehicle (a model error)."""
        return dataclasses.replace(self, vehicle=vehicle)

    def with_actuators(self, actuators: ActuatorSet) -> Plant:
        return dataclasses.replace(self, actuators=actuators)

    def __getstate__(self) -> dict[str, object]:
        # cached properties hold casadi objects; rebuild them after unpickling
        state = dict(self.__dict__)
        for name in ("model_vehicle", "dynamics"):
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
