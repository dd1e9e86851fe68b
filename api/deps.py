"""FastAPI dependencies of the service: the app's resources and the API-key check.

``Authorization: Bearer KEY``: no or an unknown (or revoked) key gives 401, a key whose
role is below the endpoint's gives 403 (roles read < write < admin).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from .keys import hash_key, lookup_key, role_allows
from .store import Store
from .stream import StreamService

_bearer = HTTPBearer(auto_error=False, description="API key: Authorization: Bearer KEY")


@dataclass
class Resources:
    """What the routes share: the store, the stream service, the data folder, and the
    keys checked in the last `key_ttl` seconds (hash -> (role, expiry); a key revoked
    by another process stops working within key_ttl, one revoked through this
    process's API at once)."""

    store: Store
    service: StreamService
    data_dir: Path
    jobs: object | None = None
    key_ttl: float = 0.0
    key_cache: dict[str, tuple[str | None, float]] = field(default_factory=dict)

    def role_of(self, key: str) -> str | None:
        """The role of `key` (None: unknown or revoked), cached for key_ttl seconds."""
        if self.key_ttl <= 0:
            return lookup_key(self.store, key)
        h = hash_key(key)
        now = time.monotonic()
        hit = self.key_cache.get(h)
        if hit is not None and hit[1] > now:
            return hit[0]
        role = lookup_key(self.store, key)
        if len(self.key_cache) > 10_000:
            self.key_cache.clear()
        self.key_cache[h] = (role, now + self.key_ttl)
        return role


def resources(request: Request) -> Resources:
    """The app's :class:`Resources`."""
    return request.app.state.resources


def require(role: str) -> Callable[..., str]:
    """Dependency: a valid key with at least `role`; returns the key's role."""

    async def check(creds: HTTPAuthorizationCredentials | None = Depends(_bearer),  # noqa: B008
                    res: Resources = Depends(resources)) -> str:  # noqa: B008
        # In the event loop: one indexed lookup (~0.1 ms), no wait for a worker thread
        # that ingestion may be holding.
        if creds is None or not creds.credentials:
            raise HTTPException(401, "an API key is required: Authorization: Bearer KEY",
                                headers={"WWW-Authenticate": "Bearer"})
        got = res.role_of(creds.credentials)
        if got is None:
            raise HTTPException(401, "invalid or revoked API key",
                                headers={"WWW-Authenticate": "Bearer"})
        if not role_allows(got, role):
            raise HTTPException(403, f"this endpoint needs the {role} role; the key has {got}")
        return got

    check.__name__ = f"require_{role}"
    return check


__all__ = ["Resources", "require", "resources"]
