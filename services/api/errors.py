"""422 bodies that always name the offending field and are always valid JSON.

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
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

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
