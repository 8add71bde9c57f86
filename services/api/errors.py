"""422 bodies that always name the offending field and are always valid JSON; 405s that list
the allowed methods.

Pydantic reports a bad discriminator (`"scenario": "walking"`) at the body's root; here its
`loc` gets the discriminator field appended, so every 422 points at a field. The echoed
input may hold NaN or infinity (Python's JSON parser accepts them): they are sent as strings,
since strict JSON has no such numbers and encoding them would fail with a 500.
"""

from __future__ import annotations

import math
from typing import Any

from fastapi import Request
from fastapi.encoders import jsonable_encoder
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException
from starlette.routing import compile_path

_TAG_ERRORS = {"union_tag_invalid", "union_tag_not_found"}


def _name_field(error: dict) -> dict:
    if error.get("type") in _TAG_ERRORS:
        field = str(error.get("ctx", {}).get("discriminator", "")).strip("'")
        if field:
            return {**error, "loc": [*error["loc"], field]}
    return error


def _finite(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


async def validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
    errors = [_name_field(dict(e)) for e in exc.errors()]
    return JSONResponse({"detail": _finite(jsonable_encoder(errors))}, status_code=422)


def allowed_methods(request: Request) -> list[str]:
    """The methods /openapi.json documents for the request's path."""
    for template, operations in request.app.openapi()["paths"].items():
        if compile_path(template)[0].match(request.url.path):
            return sorted(method.upper() for method in operations)
    return []


async def http_error(request: Request, exc: HTTPException) -> Response:
    """FastAPI's HTTPException answer, with a 405's Allow naming every method of the path.

    Starlette answers a 405 from the first route whose path matched, so `OPTIONS /studies`
    said `Allow: POST` although GET /studies exists too.
    """
    if exc.status_code == 405:
        allowed = allowed_methods(request)
        if allowed:
            exc.headers = {**(exc.headers or {}), "Allow": ", ".join(allowed)}
    return await http_exception_handler(request, exc)
