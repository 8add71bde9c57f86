"""Dependencies of the routes: database sessions and the task dispatcher of this app."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.orm import Session

from services.store.db import new_session
from services.worker.dispatch import Dispatcher


def _session(request: Request, write: bool) -> Iterator[Session]:
    with new_session(request.app.state.settings.db_url, write=write) as session:
        yield session


def read_session(request: Request) -> Iterator[Session]:
    yield from _session(request, write=False)


def write_session(request: Request) -> Iterator[Session]:
    """A session for a route that writes; the route commits before it dispatches."""
    yield from _session(request, write=True)


def dispatcher(request: Request) -> Dispatcher:
    return request.app.state.dispatcher


ReadSession = Annotated[Session, Depends(read_session)]
WriteSession = Annotated[Session, Depends(write_session)]
DispatcherDep = Annotated[Dispatcher, Depends(dispatcher)]
