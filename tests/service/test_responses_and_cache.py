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
    content = {"x": [0.1, -2.5e-300, 1e300], "unicode": "é", "n": 0}
    body = SafeJSONResponse(content).body
    assert body == json.dumps(content, ensure_ascii=False, separators=(",", ":")).encode()
    assert finite(content) == content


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
