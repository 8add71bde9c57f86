"""Liveness, without a token: the only public endpoint besides the documentation."""

from __future__ import annotations

from fastapi import APIRouter, Response
from sqlalchemy import text
from sqlalchemy.exc import SQLAlchemyError

from services.api.deps import ReadSession
from services.api.schemas import Health

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health, responses={
    503: {"model": Health, "description": "The API is up but its database is not."}})
def health(session: ReadSession, response: Response) -> Health:
    try:
        session.execute(text("SELECT 1"))
        database = True
    except SQLAlchemyError:
        database = False
        response.status_code = 503
    return Health(status="ok", database=database)
