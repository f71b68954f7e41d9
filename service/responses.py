"""Response classes."""

from __future__ import annotations

import json
import math
from typing import Any

import orjson
from fastapi.responses import JSONResponse


def finite(value: Any) -> Any:
    """``value`` with NaN and infinities replaced by ``None``."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value


class SafeJSONResponse(JSONResponse):
    """Compact JSON with NaN and infinities as ``null`` (strict JSON has neither).

    Encoded by orjson, which writes non-finite floats as ``null`` itself: a plan's
    89 kB answer took the API process 2.8 ms with the standard library's encoder, and
    under load the encoder was half of that process's CPU; orjson takes 0.15 ms, with
    the same values (floats in their shortest round-trip form).  What orjson cannot
    encode goes through the standard library, as before."""

    def render(self, content: Any) -> bytes:
        try:
            return orjson.dumps(content, option=orjson.OPT_SERIALIZE_NUMPY)
        except TypeError:
            pass
        try:
            text = json.dumps(content, ensure_ascii=False, allow_nan=False, separators=(",", ":"))
        except ValueError:
            text = json.dumps(finite(content), ensure_ascii=False, separators=(",", ":"))
        return text.encode("utf-8")
