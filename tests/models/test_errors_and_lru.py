"""The one field-error type (models.errors) and the one LRU helper (models.lru)."""

from __future__ import annotations

import random
import threading

import pytest

from models.errors import ModelError, rooted
from models.lru import LRU


@pytest.mark.parametrize(
    ("root", "field", "expected"),
    [
        ("vehicle", "metric", "vehicle.metric"),
        ("vehicle", "vehicle.metric", "vehicle.metric"),  # already under the root
        ("actuators", "actuators[2].name", "actuators[2].name"),
        ("actuators", "actuators", "actuators"),
        ("refine", "", "refine"),  # the input as a whole: the root itself
        ("", "goal", "goal"),  # no root: unchanged
        ("area", "area_m2", "area.area_m2"),  # a prefix of the name is not the root
        ("query", "waypoint_spacing_m", "query.waypoint_spacing_m"),
    ],
)
def test_rooted_names_the_field_under_its_root(root: str, field: str, expected: str) -> None:
    assert rooted(root, field) == expected


def test_under_keeps_the_reason_and_the_type() -> None:
    error = ModelError("current_ned", "must be 3 finite numbers (m/s, NED)")
    moved = error.under("refine")
    assert isinstance(moved, ModelError)
    assert (moved.field, moved.reason) == ("refine.current_ned", error.reason)
    assert str(moved) == "refine.current_ned: must be 3 finite numbers (m/s, NED)"
    assert (error.field, error.reason) == ("current_ned", error.reason)  # not changed


def test_every_rooms_field_error_is_the_one_type() -> None:
    from ocp.problem import ProblemError
    from planning.maneuvers.library import LibraryError
    from service.errors import DomainFailure
    from service.usecases.convert import DomainError

    for alias in (ProblemError, LibraryError, DomainError, DomainFailure):
        assert alias is ModelError
    with pytest.raises(ModelError) as caught:  # one except clause catches any of them
        raise LibraryError("cruise_rpm", "must be a positive finite number")
    assert caught.value.field == "cruise_rpm"


def test_a_message_without_a_field_is_the_reason() -> None:
    assert str(ModelError("", "the goal is unreachable")) == "the goal is unreachable"


class _Reference:
    """An independent LRU: a list, most recent last, scanned in full."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.items: list[tuple[int, int]] = []

    def get(self, key: int) -> int | None:
        for i, (k, v) in enumerate(self.items):
            if k == key:
                self.items.append(self.items.pop(i))
                return v
        return None

    def put(self, key: int, value: int) -> None:
        if self.size <= 0:
            return
        self.items = [(k, v) for k, v in self.items if k != key] + [(key, value)]
        self.items = self.items[-self.size :]


@pytest.mark.parametrize("size", [0, 1, 3, 8])
def test_lru_agrees_with_a_reference_on_random_traffic(size: int) -> None:
    rng = random.Random(size)
    cache: LRU[int, int] = LRU(size)
    reference = _Reference(size)
    gets = found = 0
    for step in range(2000):
        key = rng.randrange(12)
        if rng.random() < 0.5:
            expected = reference.get(key)
            assert cache.get(key) == expected, step
            gets += 1
            found += expected is not None
        else:
            cache.put(key, step)
            reference.put(key, step)
        assert len(cache) == len(reference.items) <= size
    assert (cache.hits, cache.misses) == (found, gets - found)


def test_get_or_build_builds_once_per_key_while_kept() -> None:
    built: list[str] = []
    cache: LRU[str, str] = LRU(2)

    def make(key: str) -> str:
        built.append(key)
        return key.upper()

    assert [cache.get_or_build(k, lambda k=k: make(k)) for k in "aab"] == ["A", "A", "B"]
    assert built == ["a", "b"]
    cache.get_or_build("c", lambda: make("c"))  # evicts "a", the least recently used
    assert "a" not in cache and "b" in cache and "c" in cache
    cache.get_or_build("a", lambda: make("a"))
    assert built == ["a", "b", "c", "a"]
    assert (cache.hits, cache.misses) == (1, 4)


def test_lru_holds_under_concurrent_use() -> None:
    cache: LRU[int, int] = LRU(16)
    errors: list[BaseException] = []

    def work(seed: int) -> None:
        rng = random.Random(seed)
        try:
            for _ in range(5000):
                key = rng.randrange(64)
                value = cache.get(key)
                assert value is None or value == key * key
                cache.put(key, key * key)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(seed,)) for seed in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert len(cache) == 16
