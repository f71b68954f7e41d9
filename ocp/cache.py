"""The per-process cache of built NLPs, one per structure (:mod:`ocp.structure`),
least recently used dropped beyond ``CACHE_SIZE``."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Hashable

from ocp.nlp import CollocationNLP
from ocp.options import RefineOptions
from ocp.problem import RefinementProblem
from ocp.structure import NLPStructure, structure_key

CACHE_SIZE = 16
_cache: OrderedDict[tuple[Hashable, ...], CollocationNLP] = OrderedDict()
_cache_lock = threading.Lock()


def clear_cache() -> None:
    with _cache_lock:
        _cache.clear()


def cached_nlp(problem: RefinementProblem, options: RefineOptions) -> tuple[CollocationNLP, bool]:
    """The built NLP for this structure, and whether it came from the cache."""
    key = structure_key(problem, options)
    with _cache_lock:
        nlp = _cache.get(key)
        if nlp is not None:
            _cache.move_to_end(key)
            return nlp, True
    nlp = CollocationNLP(problem.dynamics, NLPStructure.of(problem, options))
    with _cache_lock:
        _cache[key] = nlp
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    return nlp, False


__all__ = ["CACHE_SIZE", "cached_nlp", "clear_cache"]
