"""The per-process cache of built NLPs, one per structure (:mod:`ocp.structure`),
least recently used dropped beyond ``CACHE_SIZE``."""

from __future__ import annotations

from collections.abc import Hashable

from models.lru import LRU
from ocp.nlp import CollocationNLP
from ocp.options import RefineOptions
from ocp.problem import RefinementProblem
from ocp.structure import NLPStructure, structure_key

CACHE_SIZE = 16
_cache: LRU[tuple[Hashable, ...], CollocationNLP] = LRU(CACHE_SIZE)


def clear_cache() -> None:
    _cache.clear()


def cached_nlp(problem: RefinementProblem, options: RefineOptions) -> tuple[CollocationNLP, bool]:
    """The built NLP for this structure, and whether it came from the cache."""
    key = structure_key(problem, options)
    nlp = _cache.get(key)
    if nlp is not None:
        return nlp, True
    nlp = CollocationNLP(problem.dynamics, NLPStructure.of(problem, options))
    _cache.put(key, nlp)
    return nlp, False


__all__ = ["CACHE_SIZE", "cached_nlp", "clear_cache"]
