"""API keys of the service: created once, stored hashed, roles read < write < admin.

A key is ``tw_`` followed by 32 random bytes (URL-safe base64, :mod:`secrets`); the
store keeps only its SHA-256 hash. A fast hash is enough here: the key carries 256 bits
of randomness, so there is nothing to guess from a hash (slow password hashes protect
low-entropy passwords, and would cost milliseconds on every request).
"""

from __future__ import annotations

import hashlib
import re
import secrets

import sqlalchemy as sa

from .store import Store, api_keys, now

#: Roles in increasing order of rights (each includes the ones before).
ROLES: tuple[str, ...] = ("read", "write", "admin")
_NAME = re.compile(r"^[A-Za-z0-9_.@-]{1,128}$")


def hash_key(key: str) -> str:
    """SHA-256 hex digest of `key`.

    Examples
    --------
    >>> len(hash_key("tw_abc"))
    64
    """
    return hashlib.sha256(key.encode()).hexdigest()


def role_allows(role: str, needed: str) -> bool:
    """True if `role` includes `needed` (admin > write > read).

    Examples
    --------
    >>> role_allows("admin", "write"), role_allows("read", "write")
    (True, False)
    """
    return ROLES.index(role) >= ROLES.index(needed)


def create_key(store: Store, role: str, name: str | None = None) -> tuple[str, str]:
    """Create a key; returns (name, key). The key is not stored and cannot be shown again.

    Raises
    ------
    ValueError
        An unknown role, a bad or existing name.

    Examples
    --------
    >>> import tempfile
    >>> from api.store import database_url
    >>> store = Store.open(database_url(tempfile.mkdtemp()))
    >>> name, key = create_key(store, "write", "ingest-1")
    >>> lookup_key(store, key), lookup_key(store, key + "x")
    ('write', None)
    """
    if role not in ROLES:
        msg = f"role must be one of {list(ROLES)}, got {role!r}"
        raise ValueError(msg)
    if name is None:
        name = f"{role}-{secrets.token_hex(4)}"
    if not _NAME.match(name):
        msg = f"name must be 1 to 128 of A-Z a-z 0-9 _ . @ -, got {name!r}"
        raise ValueError(msg)
    key = "tw_" + secrets.token_urlsafe(32)
    with store.write() as conn:
        exists = conn.execute(sa.select(api_keys.c.name).where(api_keys.c.name == name)).first()
        if exists is not None:
            msg = f"name: a key named {name!r} exists already (revoke it or choose another)"
            raise ValueError(msg)
        conn.execute(api_keys.insert().values(name=name, role=role, hash=hash_key(key),
                                              created=now(), revoked=None))
    return name, key


def lookup_key(store: Store, key: str) -> str | None:
    """The role of a valid (not revoked) key, else None."""
    with store.read() as conn:
        row = conn.execute(sa.select(api_keys.c.role).where(
            api_keys.c.hash == hash_key(key), api_keys.c.revoked.is_(None))).first()
    return None if row is None else str(row[0])


def list_keys(store: Store) -> list[dict[str, object]]:
    """Every key's name, role, created and revoked time (never the key)."""
    with store.read() as conn:
        rows = conn.execute(sa.select(api_keys.c.name, api_keys.c.role, api_keys.c.created,
                                      api_keys.c.revoked).order_by(api_keys.c.created)).all()
    return [{"name": r.name, "role": r.role, "created": r.created, "revoked": r.revoked}
            for r in rows]


def revoke_key(store: Store, name: str) -> None:
    """Revoke the key `name` (it stops working at once).

    Raises
    ------
    KeyError
        No key of that name, or already revoked.
    """
    with store.write() as conn:
        res = conn.execute(api_keys.update().where(
            api_keys.c.name == name, api_keys.c.revoked.is_(None)).values(revoked=now()))
        if res.rowcount == 0:
            msg = f"name: no active key named {name!r}"
            raise KeyError(msg)


__all__ = ["ROLES", "create_key", "hash_key", "list_keys", "lookup_key", "revoke_key",
           "role_allows"]
