"""``service.responses``: NaN and infinities become ``null`` (strict JSON has neither);
``service.cache``: least-recently-used eviction."""

from __future__ import annotations

import json
import math

import pytest

from service.cache import ResultCache, request_key
from service.responses import SafeJSONResponse, finite


def strict_loads(body: bytes) -> object:
    """JSON as a strict parser reads it: ``NaN`` or ``Infinity`` is an error."""

    def refuse(constant: str) -> float:
        raise ValueError(f"not JSON: {constant}")

    return json.loads(body, parse_constant=refuse)


def test_nan_and_infinities_become_null_at_any_depth() -> None:
    content = {
        "a": math.nan,
        "b": [1.5, math.inf, {"c": -math.inf, "d": (2.0, math.nan)}],
        "e": "NaN",
        "f": 3,
        "g": None,
    }
    body = SafeJSONResponse(content).body
    assert strict_loads(body) == {
        "a": None,
        "b": [1.5, None, {"c": None, "d": [2.0, None]}],
        "e": "NaN",  # a string stays a string
        "f": 3,
        "g": None,
    }


def test_finite_content_is_rendered_as_it_is() -> None:
    # orjson writes each float in its shortest round-trip form ("1e300" where the
    # standard library writes "1e+300"): the same numbers, read back exactly
    content = {"x": [0.1, -2.5e-300, 1e300, 1 / 3, 5e-324], "unicode": "é", "n": 0}
    body = SafeJSONResponse(content).body
    assert strict_loads(body) == content
    assert "é".encode() in body and b" " not in body  # UTF-8, compact
    assert finite(content) == content


def test_what_orjson_cannot_encode_goes_through_the_standard_library() -> None:
    import numpy as np

    # integer keys and an integer past 64 bits: orjson refuses both
    content = {1: [math.nan, 2.0], "big": 2**70, "array": [0.5]}
    assert strict_loads(SafeJSONResponse(content).body) == {
        "1": [None, 2.0],
        "big": 2**70,
        "array": [0.5],
    }
    # numpy arrays (and their NaN) are encoded directly
    assert strict_loads(SafeJSONResponse({"a": np.array([1.0, np.nan])}).body) == {"a": [1.0, None]}


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_a_bare_non_finite_number_is_null(value: float) -> None:
    assert strict_loads(SafeJSONResponse(value).body) is None


def test_eviction_drops_the_least_recently_used() -> None:
    cache = ResultCache(2)
    a, b, c = ({"plan": name} for name in "abc")
    cache.put("a", a)
    cache.put("b", b)
    assert cache.get("a") is a  # a is now the most recent
    cache.put("c", c)  # evicts b
    assert cache.get("b") is None
    assert cache.get("a") is a and cache.get("c") is c
    cache.put("a", {"plan": "a2"})  # replacing refreshes a: c goes next
    cache.put("d", {"plan": "d"})
    assert cache.get("c") is None
    assert cache.get("a") == {"plan": "a2"} and cache.get("d") == {"plan": "d"}
    assert (cache.hits, cache.misses) == (5, 2)


def test_size_zero_caches_nothing() -> None:
    cache = ResultCache(0)
    cache.put("a", {"plan": "a"})
    assert cache.get("a") is None
    assert (cache.hits, cache.misses) == (0, 0)


def test_keys_are_canonical() -> None:
    assert request_key({"b": 1, "a": [1, 2]}, 50) == request_key({"a": [1, 2], "b": 1}, 50)
    assert request_key({"a": 1}, 50) != request_key({"a": 1}, 51)
