"""The REST client behind `tcopt submit/sweep/status/export/priority`: errors become
CLIError lines."""

from __future__ import annotations

import os
from typing import Any

import httpx

from services.cli import CLIError
from services.settings import get_settings


def default_url() -> str:
    settings = get_settings()
    return os.environ.get("TCOPT_API_URL", f"http://{settings.api_host}:{settings.api_port}")


UNION_TAGS = ("reaching", "standing", "spec")
"""A submission's kinds: pydantic puts the kind before the field in a 422's loc."""


def _where(loc: list) -> str:
    """A 422's loc as a path in the body: `target`, `spec.tasks.2.frame` (no kind)."""
    path = [str(p) for p in loc[1:]]
    if loc[:1] == ["body"] and len(path) >= 2 and path[0] in UNION_TAGS:
        path = path[1:]
    return ".".join(path) or "body"


def _message(error: dict) -> str:
    msg = str(error.get("msg", ""))
    return msg.removeprefix("Value error, ")


def _problem(response: httpx.Response) -> str:
    try:
        detail = response.json().get("detail")
    except (ValueError, AttributeError):
        return response.text[:200]
    if isinstance(detail, list):  # a 422: name each field
        return "; ".join(f"{_where(e.get('loc', []))}: {_message(e)}" for e in detail
                         if isinstance(e, dict))
    return str(detail)


class Api:
    """A few JSON calls with the bearer token of the environment or the data folder."""

    def __init__(self, url: str | None = None, token: str | None = None, timeout: float = 30):
        self.url = (url or default_url()).rstrip("/")
        token = token or get_settings().read_token()
        if not token:
            raise CLIError(
                f"no API token: set TCOPT_API_TOKEN or run `tcopt up` (it writes "
                f"{get_settings().token_file})"
            )
        self.client = httpx.Client(
            base_url=self.url, headers={"Authorization": f"Bearer {token}"}, timeout=timeout
        )

    def request(self, method: str, path: str, **kwargs) -> httpx.Response:
        try:
            response = self.client.request(method, path, **kwargs)
        except httpx.TransportError as exc:
            raise CLIError(
                f"cannot reach the API at {self.url} ({exc}); is `tcopt up` running?"
            ) from None
        if response.status_code == 401:
            raise CLIError("the API rejected the token (TCOPT_API_TOKEN or the token file)")
        if response.status_code >= 400:
            raise CLIError(f"{method} {path}: {response.status_code} {_problem(response)}")
        return response

    def get(self, path: str, **params) -> Any:
        return self.request("GET", path, params=params).json()

    def post(self, path: str, body: dict | None = None) -> Any:
        return self.request("POST", path, json=body).json()

    def patch(self, path: str, body: dict) -> Any:
        return self.request("PATCH", path, json=body).json()
