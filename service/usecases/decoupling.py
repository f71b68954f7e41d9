"""The decoupling use-case (``POST /v1/decoupling``, ``auvplan decoupling``).

:func:`run` converts the request to the library's plant, analyses it
(:func:`models.decoupling.analyse_decoupling`) and converts the answer back.
"""

from __future__ import annotations

import numpy as np

from models.decoupling import analyse_decoupling, check_candidate
from models.vehicle import ModelError
from service.schemas.decoupling import (
    CandidateOut,
    DecouplingRequest,
    DecouplingResponse,
    FamilyOut,
)
from service.usecases.convert import DomainError, constant_fields, rows, to_plant


def run(request: DecouplingRequest) -> DecouplingResponse:
    """Serve a decoupling request: the families of decoupling fields of the plant's
    actuator set, the candidates' checks and kinematic controllability."""
    plant = to_plant(request)
    actuators = constant_fields(plant.actuators, plant.vehicle)
    result = analyse_decoupling(plant)
    families = [
        FamilyOut(
            kind=f.kind,
            dimension=f.dimension,
            basis=rows(f.basis.T),
            equations=[rows(q) for q in f.equations],
            sign_conditions=[(int(i), int(s)) for i, s in f.sign_conditions],
            members=rows(f.members),
            description=f.description,
        )
        for f in result.families
    ]
    candidates = []
    for k, candidate in enumerate(request.candidates):
        try:
            check = check_candidate(plant, np.asarray(candidate))
        except ModelError as exc:
            raise DomainError(f"candidates[{k}]", exc.reason) from exc
        candidates.append(
            CandidateOut(
                field=list(candidate),
                in_span=check.in_span,
                span_residual=check.span_residual,
                decoupling=check.decoupling,
                residual=check.residual,
            )
        )
    return DecouplingResponse(
        fluid=request.fluid,
        input_names=list(actuators.names),
        input_fields=rows(actuators.fields.T),
        fully_actuated=result.fully_actuated,
        families=families,
        candidates=candidates,
        kinematically_controllable=result.kinematically_controllable,
        lie_algebra_dimension=result.lie_algebra_dimension,
        missing_directions=rows(result.missing_directions.T)
        if result.missing_directions.size
        else [],
        missing_direction_names=list(result.missing_direction_names),
        elapsed_s=result.elapsed_s,
    )
