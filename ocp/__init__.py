"""Direct-collocation refinement of motions on the full forced dynamics.

``ocp.problem`` is the spec, ``ocp.collocation`` the transcription (``casadi.Opti``)
with its structure cache and the entry point :func:`refine`, ``ocp.solution`` the
result.  ``refine(problem, options, warm_start=None)`` takes and returns picklable
objects, so it can run in a worker process.
"""

from ocp.collocation import RefineOptions, clear_cache, refine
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
