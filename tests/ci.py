"""Whether the tests run under CI (``CI=true``, as CI services and ``.ci/run`` set).

There a part the project's own files install (chromium, redis-server) must be present:
its tests fail instead of skipping, so that CI cannot go green with a check left out.
"""

from __future__ import annotations

import os


def in_ci() -> bool:
    """``CI`` is ``true``, ``1`` or ``yes`` (any case)."""
    return os.environ.get("CI", "").strip().lower() in ("true", "1", "yes")
