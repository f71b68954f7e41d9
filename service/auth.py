"""Optional API keys, and whose job is whose.

Keys are configured by ``AUVPLAN_API_KEYS`` (the keys themselves, comma-separated) or
``AUVPLAN_API_KEYS_FILE`` (one SHA-256 hex digest of a key a line: the file need not
hold a secret), or both.  A client sends its key as ``Authorization: Bearer KEY``.
The service keeps only digests: a request's key is hashed and compared with every
configured digest in constant time (:func:`hmac.compare_digest`, each one, no early
exit), and the digest of the matching key is the *owner* of the jobs that request
creates (:attr:`service.jobs.Job.owner`).

With keys configured, every path but the public ones (:data:`PUBLIC_PATHS`: health,
readiness, the documentation and its static files; ``/metrics`` unless
``metrics_need_key``) answers ``401`` with a problem document and a
``WWW-Authenticate: Bearer`` challenge when the key is missing or unknown.  Without
keys, nothing is checked and every job is everyone's (the service logs so at start).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import re
from dataclasses import dataclass
from pathlib import Path

from starlette.types import ASGIApp, Receive, Scope, Send

from service.errors import TooManyJobs
from service.jobs import QUEUED, RUNNING, Job, JobBackend
from service.settings import Settings

_HEX_DIGEST = re.compile(r"^[0-9a-f]{64}$")
# Paths anyone may read: probes, the API's description and its offline documentation.
PUBLIC_PATHS = frozenset({"/healthz", "/readyz", "/docs", "/redoc", "/openapi.json"})
PUBLIC_PREFIXES = ("/static/docs/",)
REALM = "auvplan"


def key_digest(key: str) -> str:
    """The SHA-256 hex digest of an API key (what the keys file holds, and a job's owner)."""
    return hashlib.sha256(key.encode()).hexdigest()


@dataclass(frozen=True)
class ApiKeys:
    """The configured keys, as digests (empty: no keys, nothing is checked)."""

    digests: tuple[str, ...] = ()
    metrics_need_key: bool = True

    @property
    def enabled(self) -> bool:
        return bool(self.digests)

    @classmethod
    def from_settings(cls, settings: Settings) -> ApiKeys:
        """The keys of ``settings.api_keys`` and ``settings.api_keys_file``; a file that
        cannot be read, or a line that is not a SHA-256 hex digest, is a ``ValueError``
        naming it (the service refuses to start rather than run open)."""
        digests: list[str] = []
        if settings.api_keys is not None:
            for key in settings.api_keys.get_secret_value().split(","):
                if key.strip():
                    digests.append(key_digest(key.strip()))
        if settings.api_keys_file is not None:
            digests.extend(read_digests(settings.api_keys_file))
        return cls(tuple(dict.fromkeys(digests)), settings.metrics_need_key)

    def owner(self, key: str) -> str | None:
        """The digest of ``key`` if it is one of the configured keys, else None.  Every
        digest is compared (constant time each), so the time taken does not say which
        or how much of one matched."""
        presented = key_digest(key).encode()
        found: str | None = None
        for digest in self.digests:
            if hmac.compare_digest(presented, digest.encode()):
                found = digest
        return found

    def is_public(self, path: str) -> bool:
        if path in PUBLIC_PATHS or path.startswith(PUBLIC_PREFIXES):
            return True
        return path == "/metrics" and not self.metrics_need_key


def read_digests(path: Path) -> list[str]:
    """The digests of a keys file: one SHA-256 hex digest a line; blank lines and lines
    starting with ``#`` are skipped."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ValueError(f"AUVPLAN_API_KEYS_FILE: cannot read {path}: {exc}") from exc
    digests = []
    for number, line in enumerate(text.splitlines(), start=1):
        entry = line.strip().lower()
        if not entry or entry.startswith("#"):
            continue
        if not _HEX_DIGEST.match(entry):
            raise ValueError(
                f"AUVPLAN_API_KEYS_FILE: {path} line {number} is not a SHA-256 hex digest "
                "(64 hexadecimal digits; `printf %s KEY | sha256sum` makes one)"
            )
        digests.append(entry)
    return digests


def bearer_token(scope: Scope) -> str | None:
    """The token of an ``Authorization: Bearer TOKEN`` header, or None."""
    for name, value in scope.get("headers") or ():
        if name == b"authorization":
            scheme, _, token = value.decode("latin-1").strip().partition(" ")
            if scheme.lower() == "bearer" and token.strip():
                return token.strip()
            return None
    return None


class ApiKeyMiddleware:
    """Refuse requests without a configured key (401); note the key's digest as the
    request's owner (``request.state.owner``).  Plain ASGI, before the body is read."""

    def __init__(self, app: ASGIApp, keys: ApiKeys) -> None:
        self.app = app
        self.keys = keys

    async def _refuse(self, scope: Scope, send: Send, given: bool) -> None:
        detail = (
            "the API key is not valid"
            if given
            else "this service needs an API key: send it as `Authorization: Bearer KEY`"
        )
        challenge = f'Bearer realm="{REALM}"' + (', error="invalid_token"' if given else "")
        body = json.dumps(
            {
                "type": "/problems/unauthorized",
                "title": "Unauthorized",
                "status": 401,
                "detail": detail,
                "instance": scope.get("path", ""),
                "field": "header.authorization",
                "request_id": scope.get("state", {}).get("request_id"),
            }
        ).encode()
        await send(
            {
                "type": "http.response.start",
                "status": 401,
                "headers": [
                    (b"content-type", b"application/problem+json"),
                    (b"content-length", str(len(body)).encode()),
                    (b"www-authenticate", challenge.encode()),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not self.keys.enabled:
            await self.app(scope, receive, send)
            return
        state = scope.setdefault("state", {})
        if self.keys.is_public(scope.get("path", "")):
            await self.app(scope, receive, send)
            return
        token = bearer_token(scope)
        owner = self.keys.owner(token) if token is not None else None
        if owner is None:
            await self._refuse(scope, send, token is not None)
            return
        state["owner"] = owner
        await self.app(scope, receive, send)


def visible(job: Job, owner: str | None) -> bool:
    """Whether a request of ``owner`` may see ``job``: always without keys (``owner``
    None), else only its own (a job created before keys were configured is no one's)."""
    return owner is None or (job.owner is not None and hmac.compare_digest(job.owner, owner))


def check_quota(jobs: JobBackend, settings: Settings, owner: str | None) -> None:
    """Refuse a new job (429, ``Retry-After``) while the service has
    ``max_queued_jobs`` queued or running, or ``owner`` has ``max_jobs_per_key``."""
    retry = {"Retry-After": str(settings.retry_after_s)}
    counts = jobs.counts()
    active = counts[QUEUED] + counts[RUNNING]
    if active >= settings.max_queued_jobs:
        raise TooManyJobs(
            f"{active} jobs are queued or running (limit {settings.max_queued_jobs}); retry later",
            headers=retry,
        )
    if owner is not None:
        mine = jobs.active(owner)
        if mine >= settings.max_jobs_per_key:
            raise TooManyJobs(
                f"this key has {mine} jobs queued or running (limit "
                f"{settings.max_jobs_per_key} per key); retry when one has ended",
                field="header.authorization",
                headers=retry,
            )
