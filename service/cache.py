"""A small LRU cache of deterministic solve results (plans are seeded: the same
request always gives the same plan), keyed by the canonical JSON of the request."""

from __future__ import annotations

import json
import threading
from collections import OrderedDict
from typing import Any


def request_key(*parts: Any) -> str:
    return json.dumps(parts, sort_keys=True, separators=(",", ":"))


class ResultCache:
    """``size`` most recently used results; ``size = 0`` caches nothing.  Values are
    shared between requests and must not be mutated."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._items: OrderedDict[str, dict[str, Any]] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: str) -> dict[str, Any] | None:
        if self.size == 0:
            return None
        with self._lock:
            value = self._items.get(key)
            if value is None:
                self.misses += 1
                return None
            self._items.move_to_end(key)
            self.hits += 1
            return value

    def put(self, key: str, value: dict[str, Any]) -> None:
        if self.size == 0:
            return
        with self._lock:
            self._items[key] = value
            self._items.move_to_end(key)
            while len(self._items) > self.size:
                self._items.popitem(last=False)
