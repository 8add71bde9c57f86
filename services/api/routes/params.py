"""Path and query parameters shared by the routers (bounded so no value reaches the database
out of its integer range)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Path, Query

from services.api.schemas import MAX_ID, MAX_PAGE

Id = Annotated[int, Path(ge=1, le=MAX_ID)]
Limit = Annotated[int, Query(ge=1, le=MAX_PAGE)]
Offset = Annotated[int, Query(ge=0, le=MAX_ID)]
