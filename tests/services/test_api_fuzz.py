"""Schema fuzzing: no request the OpenAPI schema allows (or nearly allows) gives a 500.

Schemathesis generates valid and invalid requests for every operation (bounded examples),
with the token, against the app on PostgreSQL, whose types are stricter than SQLite's.
"""

from __future__ import annotations

import pytest
import schemathesis
from fastapi.testclient import TestClient
from hypothesis import HealthCheck, given, settings
from schemathesis import GenerationMode
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import response_schema_conformance
from service_support import TOKEN, add_finished_rollouts

from services.api.app import create_app
from services.settings import Settings
from services.store.migrate import upgrade
from services.store.scratch import scratch_database

EXAMPLES = 15


@pytest.fixture(scope="module")
def api_schema(tmp_path_factory):
    with scratch_database("fuzz") as url:
        upgrade(url)
        data = tmp_path_factory.mktemp("fuzz")
        app = create_app(Settings(data_dir=data, database_url=url, api_token=TOKEN))
        # Some rows with ids 1, 2, ... so that reads find something to return.
        with TestClient(app, headers={"Authorization": f"Bearer {TOKEN}"}) as client:
            targets = [[0.3, -0.2, 0.5], [0.2, -0.1, 0.6]]
            assert client.post("/sweeps", json={"targets": targets}).status_code == 201
        add_finished_rollouts(url, 1)
        yield schemathesis.openapi.from_asgi("/openapi.json", app)


@pytest.mark.parametrize("mode", [GenerationMode.POSITIVE, GenerationMode.NEGATIVE])
def test_no_server_error(api_schema, mode):
    operations = [result.ok() for result in api_schema.get_all_operations()]
    assert len(operations) >= 11
    if mode == GenerationMode.NEGATIVE:  # only inputs can be made invalid
        operations = [op for op in operations if op.path_parameters or op.query or op.body]
    for operation in operations:

        @given(case=operation.as_strategy(generation_mode=mode))
        @settings(
            max_examples=EXAMPLES,
            deadline=None,
            suppress_health_check=list(HealthCheck),
            derandomize=True,
            database=None,
        )
        def check(case):
            case.call_and_validate(
                headers={"Authorization": f"Bearer {TOKEN}"},
                checks=[not_a_server_error, response_schema_conformance],
            )

        check()
