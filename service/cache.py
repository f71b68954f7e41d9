"""The plan cache: deterministic solve results (plans are seeded: the same request
always gives the same plan), keyed by the canonical JSON of the request."""

from __future__ import annotations

import json
from typing import Any

from models.lru import LRU


def request_key(*parts: Any) -> str:
    return json.dumps(parts, sort_keys=True, separators=(",", ":"))


class ResultCache(LRU[str, dict[str, Any]]):
    """``size`` most recently used results (:class:`models.lru.LRU`); ``size = 0``
    caches nothing.  Values are shared between requests and must not be mutated."""

    def get(self, key: str) -> dict[str, Any] | None:
        if self.size == 0:
            return None  # nothing kept: not a miss either
        return super().get(key)
