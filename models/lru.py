"""One least-recently-used cache for the library's and the service's memoised builds.

The caches keep what takes milliseconds to seconds to build and is asked for again
with equal (not identical) objects: casadi functions and integrators keyed on the
numbers they bake in, decoupling analyses, maneuver libraries, collocation NLPs, plan
responses.  Their keys are bytes or tuples made from those numbers (the objects
themselves do not hash by value), so :func:`functools.lru_cache` does not fit; this is
the small helper in its place.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")


class LRU(Generic[K, V]):
    """At most ``size`` entries, the least recently used evicted first (``size = 0``
    keeps nothing).  Safe across threads: every read and write holds its own lock.
    A build is the caller's (:meth:`get_or_build` runs it outside that lock); a caller
    whose builds must not run at once holds its own lock around them (casadi's
    ``CASADI_BUILD_LOCK``).  ``hits`` and ``misses`` count the look-ups."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._items: OrderedDict[K, V] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def __len__(self) -> int:
        return len(self._items)

    def __contains__(self, key: object) -> bool:
        return key in self._items

    def get(self, key: K) -> V | None:
        """The value of ``key`` (now the most recently used), or None."""
        with self._lock:
            value = self._items.get(key)
            if value is None:
                self.misses += 1
                return None
            self._items.move_to_end(key)
            self.hits += 1
            return value

    def put(self, key: K, value: V) -> None:
        """Keep ``value`` under ``key`` as the most recently used; evict beyond ``size``."""
        if self.size <= 0:
            return
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.size:
                self._items.popitem(last=False)

    def get_or_build(self, key: K, build: Callable[[], V]) -> V:
        """The value of ``key``, built by ``build()`` and kept when there is none."""
        value = self.get(key)
        if value is None:
            value = build()
            self.put(key, value)
        return value

    def clear(self) -> None:
        with self._lock:
            self._items.clear()
