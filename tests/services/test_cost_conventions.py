"""Cost conventions and the BO preset through the API, the store and a real worker rollout."""

from __future__ import annotations

import pytest
from sqlalchemy import select

from core.solvers import DEFAULT_BO_PRESET
from services.store import sweeps
from services.store.db import session_scope
from services.store.migrate import upgrade
from services.store.models import Rollout, Study
from services.worker.config import make_celery
from services.worker.dispatch import Dispatcher
from services.worker.execute import Executor, simulate

REACH = {"scenario": "reaching", "solver": "bo", "target": [0.36, -0.23, 0.5]}


def _locs(response) -> list[str]:
    assert response.status_code == 422, response.text
    return [str(error["loc"]) for error in response.json()["detail"]]


@pytest.mark.parametrize(("extra", "field"), [
    ({"cost_convention": "median"}, "cost_convention"),
    ({"cost_weights": {"speed": 1.0}}, "speed"),
    ({"cost_weights": {"goal": -1.0}}, "goal"),
    ({"cost_weights": {}}, "cost_weights"),
    ({"cost_weights": {"goal": 0.0}}, "cost_weights"),
    ({"bo_preset": "gpyopt"}, "bo_preset"),
    ({"solver": "cmaes", "bo_preset": "original"}, "bo_preset"),
    ({"bo_preset": "original", "batch_size": 2}, "bo_preset"),
])
def test_bad_scoring_is_422_naming_the_field(lite_api, extra, field):
    locs = _locs(lite_api.post("/studies", json={**REACH, **extra}))
    assert any(field in loc for loc in locs), locs
    sweep = {"targets": "original", **{k: v for k, v in extra.items() if k != "solver"}}
    if extra.get("solver") == "cmaes":
        sweep["solvers"] = ["cmaes"]
    assert any(field in loc for loc in _locs(lite_api.post("/sweeps", json=sweep)))
    with session_scope(lite_api.app_settings.db_url) as session:
        assert session.query(Study).count() == 0


def test_scoring_is_stored_with_studies_and_sweeps_and_exported(api):
    default = api.post("/studies", json=REACH).json()
    assert default["cost_convention"] == "original"
    assert default["cost_weights"] == {"tracking": 1.0, "goal": 1.0, "energy": 1.0}
    assert "preset" not in default["solver_options"]
    chosen = api.post("/studies", json={**REACH, "cost_convention": "paper", "bo_preset":
                                        "original", "cost_weights": {"goal": 2.0}}).json()
    assert (chosen["cost_convention"], chosen["cost_weights"]) == ("paper", {"goal": 2.0})
    assert chosen["solver_options"] == {"preset": "original"}

    body = {"targets": [[0.3, -0.2, 0.5]], "cost_convention": "paper", "bo_preset": "original",
            "cost_weights": {"tracking": 1.0, "goal": 0.5}}
    sweep = api.post("/sweeps", json=body).json()
    assert (sweep["cost_convention"], sweep["cost_weights"]) == ("paper", body["cost_weights"])
    studies = api.get("/studies", params={"sweep_id": sweep["id"]}).json()["items"]
    assert sorted((s["solver"], s["solver_options"].get("preset"), s["cost_convention"])
                  for s in studies) == [("bo", "original", "paper"), ("cmaes", None, "paper")]
    rows = api.get(f"/sweeps/{sweep['id']}/export", params={"format": "json"}).json()
    assert sorted((r["solver"], r["bo_preset"], r["cost_convention"]) for r in rows) == [
        ("bo", "original", "paper"), ("cmaes", None, "paper")]
    header = api.get(f"/sweeps/{sweep['id']}/export").text.splitlines()[0].split(",")
    assert {"cost_convention", "bo_preset"} <= set(header)


def test_a_bo_study_without_a_preset_ran_the_default():
    assert sweeps.DEFAULT_BO_PRESET == DEFAULT_BO_PRESET
    assert sweeps.bo_preset("bo", {}) == DEFAULT_BO_PRESET
    assert sweeps.bo_preset("cmaes", {}) is None


@pytest.mark.slow
def test_the_worker_scores_rollouts_under_the_studys_convention(api, tmp_path):
    """Two studies of one target, one per convention, two real rollouts each (the original
    waypoint and the first BO candidate): the stored j_c follow each convention's formula
    from the stored components, and the relative costs use the same convention."""
    executor = Executor(api.app_settings, Dispatcher(make_celery(api.app_settings)))
    upgrade(executor.url)
    ids = {c: api.post("/studies", json={**REACH, "budget": 2, "cost_convention": c}).json()["id"]
           for c in ("original", "paper")}
    stored = {}
    for convention, study_id in ids.items():
        executor.start(study_id)
        while True:
            with session_scope(executor.url) as session:
                queued = session.scalars(select(Rollout.id).where(
                    Rollout.study_id == study_id, Rollout.state == "queued")).all()
            if not queued:
                break
            for rollout_id in queued:
                with session_scope(executor.url, write=True) as session:
                    job = executor._claim(session, rollout_id)
                while job is not None:
                    job = executor._store(job, simulate(job))
        with session_scope(executor.url) as session:
            stored[convention] = session.scalars(select(Rollout).where(
                Rollout.study_id == study_id).order_by(Rollout.index)).all()
    for convention, rollouts in stored.items():
        assert [r.state for r in rollouts] == ["done", "done"]
        for r in rollouts:
            tracking, goal = sum(r.tracking.values()), sum(r.goal.values())
            averaged = (tracking + r.energy) / r.t_end
            expected = averaged + goal if convention == "original" else averaged + goal / r.t_end
            assert r.j_c == pytest.approx(expected, rel=1e-12)
        original, other = rollouts
        assert other.rel_total == pytest.approx(other.j_c / original.j_c, rel=1e-12)
        goal_of = (lambda r: sum(r.goal.values())) if convention == "original" else (
            lambda r: sum(r.goal.values()) / r.t_end)
        assert other.rel_goal == pytest.approx(goal_of(other) / goal_of(original), rel=1e-12)
    # The same original rollout under both conventions: the same components, other totals.
    a, b = stored["original"][0], stored["paper"][0]
    assert a.energy == pytest.approx(b.energy, rel=1e-9) and a.t_end == b.t_end
    assert a.j_c > b.j_c
