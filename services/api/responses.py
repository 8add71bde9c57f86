"""Every answer but the success, declared for /openapi.json: the one place to extend.

A route lists the status codes its code (and FastAPI's parsing of it) can answer besides its
success with
`responses=declare(...)`; each code has one body model and description here, the same that
errors.py, auth.py and HTTPException bodies produce. The routers of protected paths carry
`PROTECTED` (the 401 of the bearer-token middleware). tests/services/test_openapi.py holds
every route to it: a raised status that is not declared fails the test, and so does a route
that needs a token, writes, takes input or a body, or names a resource and does not declare 401,
403, 422, 400 or 404.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, Field


class ErrorOut(BaseModel):
    """The body of every 401, 403, 404 and 409 (FastAPI's HTTPException and the token check)."""

    detail: str = Field(description="What was wrong, in one sentence.")


class ValidationIssue(BaseModel):
    """One rule a request broke (pydantic's error, as errors.validation_error sends it)."""

    type: str = Field(description='Kind of error: "missing", "greater_than_equal", '
                      '"value_error" (a cross-field rule), "json_invalid", ...')
    loc: list[str | int] = Field(description='Where: "body", "query" or "path", then the '
                                 "field's path (a bad scenario names the scenario field).")
    msg: str
    input: Any = Field(default=None, description="The offending value (non-finite numbers as "
                       "strings).")
    ctx: dict[str, Any] | None = Field(default=None, description="The rule's parameters.")


class ValidationErrorOut(BaseModel):
    """The body of every 422: each broken rule names its field."""

    detail: list[ValidationIssue]


WWW_AUTHENTICATE = {
    "WWW-Authenticate": {
        "description": "The scheme to retry with: always `Bearer`.",
        "schema": {"type": "string", "enum": ["Bearer"]},
    }
}

_RESPONSES: dict[int, dict[str, Any]] = {
    400: {
        "model": ErrorOut,
        "description": "The body could not be read as text (not UTF-8); malformed JSON is a "
        "422 (json_invalid).",
    },
    401: {
        "model": ErrorOut,
        "description": "No bearer token, or not a known one (checked before anything else: "
        "nothing is parsed or written).",
        "headers": WWW_AUTHENTICATE,
    },
    403: {
        "model": ErrorOut,
        "description": "The token is known but lacks the right (a read-only token; work owned "
        "by another token).",
    },
    404: {"model": ErrorOut, "description": "No resource with this id."},
    409: {"model": ErrorOut, "description": "The resource is not in a state that allows this."},
    422: {
        "model": ValidationErrorOut,
        "description": "The request breaks a rule of the schema, or a cross-field rule stated "
        "in the field descriptions; each error names its field.",
    },
}

DECLARABLE = frozenset(_RESPONSES)


def declare(*codes: int) -> dict[int | str, dict[str, Any]]:
    """The `responses=` of a route or router answering these error codes."""
    unknown = set(codes) - DECLARABLE
    if unknown:
        raise ValueError(f"no declared body for status {sorted(unknown)}: add it to _RESPONSES")
    return {code: dict(_RESPONSES[code]) for code in codes}


PROTECTED = declare(401)
"""For the routers whose every path needs the bearer token (auth.PUBLIC_PATHS are the others)."""
