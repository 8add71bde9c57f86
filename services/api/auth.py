"""Who a request speaks for, for every endpoint but /health and the API's own documentation.

`Authorization: Bearer <token>` names a principal: the admin (TCOPT_API_TOKEN, compared in
constant time) or a named token of the database (`services.store.tokens`: looked up by its
name, its secret checked by scrypt once, then by a cache that still reads the row on every
request, so revoking is immediate). A missing, malformed, unknown, revoked or wrong token is
401 with `WWW-Authenticate: Bearer`; a read-only token asking anything but GET (or HEAD) is
403. Both are decided in middleware, before anything is parsed, validated or written. The
routes read the principal (`PrincipalDep`) for what only they can decide: ownership.
"""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from starlette.concurrency import run_in_threadpool
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from services.store.db import new_session
from services.store.tokens import ADMIN_PRINCIPAL, Principal, VerifiedCache, verify_token

PUBLIC_PATHS = frozenset({"/health", "/docs", "/docs/oauth2-redirect", "/redoc", "/openapi.json"})
READ_METHODS = frozenset({"GET", "HEAD"})


def _reply(detail: str, code: int, headers: dict | None = None) -> JSONResponse:
    return JSONResponse({"detail": detail}, status_code=code, headers=headers)


class BearerAuth:
    def __init__(self, app: ASGIApp, token: str, db_url: str):
        self.app = app
        self.admin = token.encode()
        self.db_url = db_url
        self.cache = VerifiedCache()

    def _named(self, token: str) -> Principal | None:
        with new_session(self.db_url) as session:
            return verify_token(session, token, self.cache)

    async def principal(self, header: bytes) -> Principal | None:
        scheme, _, token = header.partition(b" ")
        if scheme != b"Bearer" or not token:
            return None
        if secrets.compare_digest(token, self.admin):
            return ADMIN_PRINCIPAL
        try:
            text = token.decode("ascii")
        except UnicodeDecodeError:
            return None
        return await run_in_threadpool(self._named, text)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["path"] not in PUBLIC_PATHS:
            header = dict(scope["headers"]).get(b"authorization", b"")
            principal = await self.principal(header)
            if principal is None:
                response = _reply("missing, unknown or revoked bearer token", 401,
                                  {"WWW-Authenticate": "Bearer"})  # fmt: skip
                await response(scope, receive, send)
                return
            if principal.read_only and scope["method"] not in READ_METHODS:
                await _reply(f"token {principal.name!r} is read-only", 403)(scope, receive, send)
                return
            scope.setdefault("state", {})["principal"] = principal
        await self.app(scope, receive, send)


def principal(request: Request) -> Principal:
    return request.state.principal


PrincipalDep = Annotated[Principal, Depends(principal)]


def require_owner(who: Principal, owner: str, what: str) -> None:
    """403 unless `who` may cancel or re-prioritise work that `owner` submitted."""
    if not who.may_change(owner):
        raise HTTPException(status.HTTP_403_FORBIDDEN,
                            f"{what} belongs to {owner!r}, not to {who.name!r}")  # fmt: skip


def document_security(schema: dict) -> dict:
    """Declare the bearer scheme in the OpenAPI schema (the check itself is the middleware)."""
    schema.setdefault("components", {})["securitySchemes"] = {
        "bearer": {"type": "http", "scheme": "bearer"}
    }
    for path, operations in schema.get("paths", {}).items():
        if path not in PUBLIC_PATHS:
            for operation in operations.values():
                operation["security"] = [{"bearer": []}]
    return schema
