"""The names of the refinement's transcription, gathered from the modules that hold
them (kept so that ``ocp.collocation`` stays importable as before the split):

- :mod:`ocp.options`: :class:`RefineOptions`, the solver's settings;
- :mod:`ocp.scheme`: :class:`CollocationScheme`, the collocation coefficients;
- :mod:`ocp.structure`: fingerprints and :func:`structure_key`;
- :mod:`ocp.nlp`: :class:`CollocationNLP`, the transcription (its module docstring says
  how) and its solve;
- :mod:`ocp.goal_reduction`: FATROP's goal reduction;
- :mod:`ocp.cache`: the per-process NLP cache;
- :mod:`ocp.guess`: initial guesses;
- :mod:`ocp.sampling`, :mod:`ocp.verification`: a result's trajectories and checks;
- :mod:`ocp.driver`: the entry points :func:`refine` and :func:`refine_from_both`;
- :mod:`ocp.fatrop_guard`: :func:`set_fatrop_guard`, the library hook the service's
  solver processes bound FATROP with.
"""

from ocp.cache import CACHE_SIZE, cached_nlp, clear_cache
from ocp.driver import refine, refine_from_both
from ocp.fatrop_guard import FatropGuard, set_fatrop_guard
from ocp.goal_reduction import DEPENDENT_TOLERANCE
from ocp.guess import InitialGuess, initial_guess, straight_line_states
from ocp.nlp import GOAL_ROW_NAMES, GOAL_ROWS, CollocationNLP, RawSolution
from ocp.options import MUMPS_SCALINGS, RefineOptions, Scheme, SolverName
from ocp.sampling import dense_trajectory, grid_trajectory
from ocp.scheme import CollocationScheme
from ocp.structure import actuators_fingerprint, structure_key, vehicle_fingerprint

__all__ = [
    "CACHE_SIZE",
    "DEPENDENT_TOLERANCE",
    "GOAL_ROWS",
    "GOAL_ROW_NAMES",
    "MUMPS_SCALINGS",
    "CollocationNLP",
    "CollocationScheme",
    "FatropGuard",
    "InitialGuess",
    "RawSolution",
    "RefineOptions",
    "Scheme",
    "SolverName",
    "actuators_fingerprint",
    "cached_nlp",
    "clear_cache",
    "dense_trajectory",
    "grid_trajectory",
    "initial_guess",
    "refine",
    "refine_from_both",
    "set_fatrop_guard",
    "straight_line_states",
    "structure_key",
    "vehicle_fingerprint",
]
