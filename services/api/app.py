"""The FastAPI application: routers, token check, OpenAPI at /docs."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from starlette.exceptions import HTTPException

from core.scenarios.spec import exact_key_patterns
from services.api.auth import BearerAuth, document_security
from services.api.errors import http_error, validation_error
from services.api.routes import health, rollouts, schemas, studies, sweeps
from services.settings import Settings, get_settings
from services.worker.config import make_celery
from services.worker.dispatch import Dispatcher

DESCRIPTION = """Task compatibility optimization as a service: submit studies and sweeps,
workers run their rollouts, results land in the database.

Every endpoint but `/health` needs `Authorization: Bearer <token>`: the admin's
(TCOPT_API_TOKEN; `tcopt up` writes one to the data folder) or a named token (`tcopt token
create NAME [--read-only]`). 401: no, unknown or revoked token; 403: a read-only token asking
anything but GET, or cancelling or re-prioritising (PATCH) another owner's work (the admin may
change any). Studies and sweeps record their owner and a priority (-100..100, higher first).
Caps: budget <= 200 evaluations, <= 200 targets per sweep,
BO batch <= 16, coordinates within +-5 m, pages of <= 500 items.

A task set of one's own is a scenario spec (`"scenario": "spec", "spec": {...}`; its JSON
Schema: `GET /schemas/scenario`), checked whole before anything is stored; each error's `loc`
continues with the path inside the spec. Spec caps: 16 tasks, 12 free coordinates (theta),
20 waypoints per trajectory.

This document is the whole contract: every status an operation can answer is listed with its
body; rules between fields (lower < upper, batch size only for BO) are in the descriptions."""


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()
    token = settings.read_token()
    if not token:
        raise RuntimeError(
            f"no API token: set TCOPT_API_TOKEN or write one to {settings.token_file}"
        )
    app = FastAPI(title="tcopt", version="0.1.0", description=DESCRIPTION)
    app.state.settings = settings
    app.state.dispatcher = Dispatcher(make_celery(settings))
    for module in (health, studies, rollouts, sweeps, schemas):
        app.include_router(module.router)
    app.add_middleware(BearerAuth, token=token, db_url=settings.db_url)
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(HTTPException, http_error)

    def openapi() -> dict:
        if app.openapi_schema is None:
            app.openapi_schema = document_security(exact_key_patterns(FastAPI.openapi(app)))
        return app.openapi_schema

    app.openapi = openapi
    return app
