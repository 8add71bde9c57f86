"""The documents' schemas: GET /schemas/scenario, the JSON Schema of a scenario spec."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from core.scenarios.spec import spec_schema
from services.api.responses import PROTECTED

router = APIRouter(prefix="/schemas", tags=["schemas"], responses=PROTECTED)


@router.get("/scenario", response_model=dict[str, Any], responses={200: {
    "description": "The JSON Schema (draft 2020-12) of the `spec` of a spec study or sweep."}})
def scenario_schema() -> dict[str, Any]:
    """The scenario spec's JSON Schema, as `tcopt spec schema` prints it and
    docs/scenario-spec.schema.json holds it. The API checks more than it states: the cross
    references (frame names, ...), and keys that break a key pattern (pydantic writes those
    as patternProperties; /openapi.json states them exactly)."""
    return spec_schema()
