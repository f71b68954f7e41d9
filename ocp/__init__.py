"""Direct-collocation refinement of motions on the full forced dynamics.

``ocp.problem`` is the spec, ``ocp.nlp`` the transcription (``casadi.Opti``) with
its structure cache (``ocp.cache``), ``ocp.driver`` the entry point :func:`refine`,
``ocp.solution`` the result (``ocp.collocation`` lists the modules).
``refine(problem, options, warm_start=None)`` takes and returns picklable objects, so
it can run in a worker process.
"""

from ocp.cache import clear_cache
from ocp.driver import refine
from ocp.options import RefineOptions
from ocp.problem import Horizon, Objective, PathLimits, ProblemError, RefinementProblem
from ocp.solution import RefinementResult

__all__ = [
    "Horizon",
    "Objective",
    "PathLimits",
    "ProblemError",
    "RefineOptions",
    "RefinementProblem",
    "RefinementResult",
    "clear_cache",
    "refine",
]
