"""Named API tokens: create, list, revoke, verify.

A token reads `tcopt_<name>.<secret>`: the name says which row to check, so a verification
is one lookup by name and one scrypt of the secret (never a scan over every stored hash).
The secret is 32 random bytes (`secrets.token_urlsafe`); only a scrypt hash of it is stored
(`scrypt$<n>$<r>$<p>$<salt>$<hash>`, base64 salt and hash), and hashes are compared with
`hmac.compare_digest`. The admin token (TCOPT_API_TOKEN) is not in this table.

scrypt at n = 2**14, r = 8, p = 1 (16 MiB; the interactive-login setting of the scrypt paper
and of RFC 7914's examples) costs 0.1-0.2 s of CPU here, too much for every request, so
`VerifiedCache` remembers which presented secrets matched which stored hash: a request then
costs one indexed query (which still sees a revocation at once) and a SHA-256.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import re
import secrets
from collections import OrderedDict
from dataclasses import dataclass
from datetime import datetime
from threading import Lock

from sqlalchemy import select
from sqlalchemy.orm import Session

from services.store.models import ADMIN, Token
from services.store.types import utcnow

PREFIX = "tcopt_"
NAME_RULE = re.compile(r"[a-z0-9][a-z0-9_-]{0,63}")
"""Lower-case letters, digits, `-` and `_`, at most 64 (the owner column's width); never a
`.`, which ends the name in a token."""
SCRYPT_N, SCRYPT_R, SCRYPT_P = 2**14, 8, 1
SCRYPT_MAXMEM = 64 * 1024 * 1024
SECRET_BYTES = 32


class TokenError(ValueError):
    """A token cannot be created or revoked as asked (bad or taken name, unknown token)."""


@dataclass(frozen=True)
class Principal:
    """Who a request speaks for: the admin, or a named token (read-only or not)."""

    name: str
    read_only: bool = False
    admin: bool = False

    def may_change(self, owner: str) -> bool:
        """Cancel or re-prioritise work of `owner`: the admin any, a token its own."""
        return self.admin or (not self.read_only and owner == self.name)


ADMIN_PRINCIPAL = Principal(ADMIN, admin=True)


@dataclass(frozen=True)
class TokenInfo:
    """What `tcopt token list` shows of a token: never its secret or hash."""

    name: str
    read_only: bool
    created_at: datetime
    revoked_at: datetime | None


def _b64(raw: bytes) -> str:
    return base64.urlsafe_b64encode(raw).decode().rstrip("=")


def _unb64(text: str) -> bytes:
    return base64.urlsafe_b64decode(text + "=" * (-len(text) % 4))


def hash_secret(secret: str, *, n: int = SCRYPT_N, r: int = SCRYPT_R, p: int = SCRYPT_P) -> str:
    """`scrypt$n$r$p$salt$hash` of the secret with a fresh 16-byte salt."""
    salt = secrets.token_bytes(16)
    digest = hashlib.scrypt(secret.encode(), salt=salt, n=n, r=r, p=p, maxmem=SCRYPT_MAXMEM,
                            dklen=32)  # fmt: skip
    return f"scrypt${n}${r}${p}${_b64(salt)}${_b64(digest)}"


def check_secret(secret: str, stored: str) -> bool:
    """Whether `secret` hashes to `stored` (its own parameters and salt); constant-time."""
    try:
        kind, n, r, p, salt, digest = stored.split("$")
        if kind != "scrypt":
            return False
        expected = _unb64(digest)
        got = hashlib.scrypt(secret.encode(), salt=_unb64(salt), n=int(n), r=int(r), p=int(p),
                             maxmem=SCRYPT_MAXMEM, dklen=len(expected))  # fmt: skip
    except (ValueError, TypeError):
        return False
    return hmac.compare_digest(got, expected)


def split_token(token: str) -> tuple[str, str] | None:
    """(name, secret) of a `tcopt_<name>.<secret>` token, or None if it is not one."""
    if not token.startswith(PREFIX):
        return None
    name, dot, secret = token[len(PREFIX):].partition(".")
    if not dot or not secret or not NAME_RULE.fullmatch(name):
        return None
    return name, secret


def check_name(name: str) -> str:
    if not NAME_RULE.fullmatch(name):
        raise TokenError(f"bad token name {name!r}: 1-64 of a-z, 0-9, '-', '_', starting with "
                         "a letter or digit")  # fmt: skip
    if name == ADMIN:
        raise TokenError(f"{ADMIN!r} is the admin's name (TCOPT_API_TOKEN), not a token's")
    return name


def create_token(session: Session, name: str, *, read_only: bool = False) -> str:
    """Add a token and return it in full; only its hash is stored, so this is the one chance
    to show it. A name is never reused, not even a revoked one's: the work it owns stays its.
    """
    check_name(name)
    existing = session.scalar(select(Token).where(Token.name == name))
    if existing is not None:
        state = "revoked" if existing.revoked_at is not None else "in use"
        raise TokenError(f"a token named {name!r} exists ({state}); names are never reused")
    secret = secrets.token_urlsafe(SECRET_BYTES)
    session.add(Token(name=name, secret_hash=hash_secret(secret), read_only=read_only))
    session.flush()
    return f"{PREFIX}{name}.{secret}"


def list_tokens(session: Session) -> list[TokenInfo]:
    rows = session.scalars(select(Token).order_by(Token.created_at, Token.id))
    return [TokenInfo(t.name, t.read_only, t.created_at, t.revoked_at) for t in rows]


def revoke_token(session: Session, name: str) -> TokenInfo:
    """Revoke a token at once (the API checks the row on every request); idempotent."""
    token = session.scalar(select(Token).where(Token.name == name).with_for_update())
    if token is None:
        raise TokenError(f"no token named {name!r}")
    if token.revoked_at is None:
        token.revoked_at = utcnow()
        session.flush()
    return TokenInfo(token.name, token.read_only, token.created_at, token.revoked_at)


class VerifiedCache:
    """Presented secrets already found to match a stored hash (by SHA-256, newest kept).

    An entry is only used while the row still holds the same hash and is not revoked, which
    the caller reads from the database on every request, so a cached token is never more
    valid than its row.
    """

    def __init__(self, size: int = 1024):
        self.size = size
        self._entries: OrderedDict[bytes, str] = OrderedDict()
        self._lock = Lock()

    @staticmethod
    def _key(token: str) -> bytes:
        return hashlib.sha256(token.encode()).digest()

    def matches(self, token: str, stored: str) -> bool:
        key = self._key(token)
        with self._lock:
            cached = self._entries.get(key)
            if cached is None:
                return False
            self._entries.move_to_end(key)
        return hmac.compare_digest(cached, stored)

    def remember(self, token: str, stored: str) -> None:
        with self._lock:
            self._entries[self._key(token)] = stored
            self._entries.move_to_end(self._key(token))
            while len(self._entries) > self.size:
                self._entries.popitem(last=False)


def verify_token(session: Session, token: str, cache: VerifiedCache | None = None
                 ) -> Principal | None:  # fmt: skip
    """The principal of a named token, or None if it is malformed, unknown, revoked or wrong."""
    parts = split_token(token)
    if parts is None:
        return None
    name, secret = parts
    row = session.execute(
        select(Token.secret_hash, Token.read_only, Token.revoked_at).where(Token.name == name)
    ).first()
    if row is None or row.revoked_at is not None:
        return None
    if cache is not None and cache.matches(token, row.secret_hash):
        return Principal(name, read_only=row.read_only)
    if not check_secret(secret, row.secret_hash):
        return None
    if cache is not None:
        cache.remember(token, row.secret_hash)
    return Principal(name, read_only=row.read_only)
