"""End to end: studies and sweeps submitted over REST, run by real worker processes."""

from __future__ import annotations

import csv
import io
import time

import pytest
from e2e_support import assert_exact_evaluations, stored, wait_finished, wait_for

TARGET = [0.36, -0.23, 0.5]


def test_reaching_study_on_the_embedded_default(embedded):
    embedded.start_worker()
    with embedded.api() as api:
        created = api.post("/studies", json={"scenario": "reaching", "solver": "bo",
                                             "target": TARGET, "budget": 4, "seed": 1})
        assert created.status_code == 201, created.text
        study = wait_finished(api, created.json()["id"], 180)
        rollouts = assert_exact_evaluations(embedded.database_url, study["id"])
        assert 2 <= study["progress"]["evaluations"] == len(rollouts) <= 4
        assert study["case"] in ("reachable", "possibly_reachable", "unreachable")
        assert study["best"]["relative"]["total"] <= 1.0

        listed = api.get(f"/studies/{study['id']}/rollouts").json()["items"]
        for row, item in zip(rollouts, listed, strict=True):
            assert item["j_c"] == pytest.approx(row.j_c) and item["j_c"] > 0
            assert set(item["tracking"]) == {"com", "r_hand"}
            assert item["summary"]["target"] == TARGET
            assert item["attempts"] == 1 and item["wall_s"] > 0
        assert listed[0]["rel_total"] == 1.0
        replay = api.get(f"/rollouts/{listed[0]['id']}/trajectory").json()["data"]
        assert len(replay["t"]) == len(replay["com"]) > 10 and "joint_names" in replay


def test_three_target_sweep_on_postgresql_and_redis(scaleout):
    for _ in range(2):
        scaleout.start_worker()
    targets = [[0.36, -0.23, 0.5], [0.25, -0.3, 0.6], [0.45, -0.2, 0.45]]
    with scaleout.api() as api:
        sweep = api.post("/sweeps", json={"targets": targets, "solvers": ["bo", "cmaes"],
                                          "budget": 3}).json()  # fmt: skip
        done = wait_for(lambda: (s := api.get(f"/sweeps/{sweep['id']}").json())["state"]
                        == "done" and s, 300, "the sweep to finish", every=1)  # fmt: skip
        assert done["progress"]["studies"] == 6 and done["progress"]["done"] == 6
        for solver in ("bo", "cmaes"):
            cases = done["solver_stats"][solver]
            assert sum(c["count"] for c in cases.values()) == 3
            for cell in cases.values():
                if cell["count"]:
                    assert cell["total"]["mean"] <= 1.0 and cell["evaluations"]["mean"] >= 2
        for study_id in done["study_ids"]:
            assert_exact_evaluations(scaleout.database_url, study_id)
        rows = list(csv.DictReader(io.StringIO(api.get(f"/sweeps/{sweep['id']}/export").text)))
        assert len(rows) == 6 and {r["solver"] for r in rows} == {"bo", "cmaes"}
        assert all(float(r["rel_total"]) <= 1.0 for r in rows)


def test_cancel_and_failing_scenario(embedded):
    embedded.start_worker()
    with embedded.api() as api:
        broken = api.post("/studies", json={"scenario": "reaching", "solver": "bo",
                                            "target": TARGET, "options": {"v_max": 0.0}}).json()
        study = api.post("/studies", json={"scenario": "reaching", "solver": "cmaes",
                                           "target": TARGET}).json()  # fmt: skip
        failed = wait_finished(api, broken["id"], 120)
        assert failed["state"] == "failed" and "v_max" in failed["reason"]
        _, rollouts = stored(embedded.database_url, broken["id"])
        assert rollouts[0].state == "failed" and "v_max" in rollouts[0].error

        wait_for(lambda: api.get(f"/studies/{study['id']}").json()["progress"]["queued"] > 0,
                 120, "the first generation to be queued")  # fmt: skip
        cancelled = api.post(f"/studies/{study['id']}/cancel").json()
        assert cancelled["state"] == "cancelled"
        wait_for(lambda: api.get(f"/studies/{study['id']}").json()["progress"]["running"] == 0,
                 60, "the running rollout to end")  # fmt: skip
        _, before = stored(embedded.database_url, study["id"])
        time.sleep(2)
        _, after = stored(embedded.database_url, study["id"])
        assert [(r.index, r.state) for r in after] == [(r.index, r.state) for r in before]
        states = {r.state for r in before}
        assert states <= {"done", "cancelled"} and "cancelled" in states
        assert max(r.generation for r in before) == 1  # nothing asked after the cancel
        assert api.get(f"/studies/{study['id']}").json()["state"] == "cancelled"
