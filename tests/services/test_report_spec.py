"""`tcopt report --spec` and `tcopt render` of spec studies, from a small real store: the API
creates the studies (the left-hand reach spec, CMA-ES and BO, 4 evaluations each) and one
in-process Executor runs them to the end, as tests/services/test_spec_api.py's worker test."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest
import yaml
from fastapi.testclient import TestClient
from service_support import TOKEN

from core.scenarios.export import builtin_spec
from services.api.app import create_app
from services.cli import main
from services.report import snapshots
from services.report.markdown import num
from services.settings import Settings
from services.store.db import session_scope
from services.store.migrate import upgrade
from services.store.models import Rollout, Study
from services.store.studies import create_study
from services.worker.config import make_celery
from services.worker.dispatch import Dispatcher
from services.worker.execute import Executor

pytestmark = pytest.mark.slow
SPEC = yaml.safe_load((Path(__file__).parents[2] / "core/data/specs/left_reach.yaml").read_text())
NAMES = [f"{p}[{k}]" for p in ("com_middle", "com_goal") for k in range(3)]
BUDGET = 4
SEED = 1
"""CMA-ES improves on the original within the budget at this seed (BO's best is the original):
the report shows both kinds of best."""


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """(database URL, the two spec study ids, an unrun study of another spec, a reaching
    study)."""
    folder = tmp_path_factory.mktemp("spec_report")
    url = f"sqlite:///{folder / 'tcopt.db'}"
    upgrade(url)
    settings = Settings(data_dir=folder / "data", database_url=url, api_token=TOKEN)
    with TestClient(create_app(settings), headers={"Authorization": f"Bearer {TOKEN}"}) as api:
        def post(spec, solver, budget):
            response = api.post("/studies", json={"scenario": "spec", "solver": solver,
                                                  "spec": spec, "budget": budget, "seed": SEED})
            assert response.status_code == 201, response.text
            return response.json()["id"]

        ids = [post(SPEC, solver, BUDGET) for solver in ("cmaes", "bo")]
        other = post(builtin_spec("reaching"), "cmaes", BUDGET)
    executor = Executor(settings, Dispatcher(make_celery(settings)))
    for study_id in ids:
        executor.advance_or_run(study_id)
        for _ in range(10):  # rollouts this worker did not go on with (none expected)
            with session_scope(url) as session:
                left = [r.id for r in session.query(Rollout).filter_by(
                    study_id=study_id, state="queued")]  # fmt: skip
            if not left:
                break
            for rollout_id in left:
                executor.run(rollout_id)
    with session_scope(url, write=True) as session:
        reaching = create_study(session, name="reach", scenario="reaching",
                                params={"target": [0.25, -0.22, 0.6]}, solver="bo",
                                solver_options={}, seed=0, budget=2).id  # fmt: skip
    return url, ids, other, reaching


def _row(markdown: str, *cells: str) -> str:
    start = "| " + " | ".join(cells) + " |"
    rows = [line for line in markdown.splitlines() if line.startswith(start)]
    assert rows, f"no row {start!r}"
    return rows[0]


def _section(markdown: str, heading: str) -> str:
    start = markdown.index(heading)
    end = markdown.find("\n## ", start + len(heading))
    return markdown[start:] if end < 0 else markdown[start:end]


def _png(path: Path) -> np.ndarray:
    assert path.stat().st_size > 5000, path.name
    image = iio.imread(path)
    assert image.ndim == 3 and min(image.shape[:2]) > 200, (path.name, image.shape)
    assert image.std() > 10, path.name
    return image


def test_spec_report_holds_the_stored_numbers(store, tmp_path, monkeypatch):
    monkeypatch.setattr(snapshots, "SNAPSHOTS", 2)
    monkeypatch.setattr(snapshots, "SIZE", 64)
    url, ids, _, _ = store
    out = tmp_path / "spec"
    assert main(["report", "--spec", *map(str, ids), "--out", str(out), "--db", url]) == 0
    text = (out / "README.md").read_text()
    assert text.startswith(f"# Spec studies {ids[0]}, {ids[1]}: {SPEC['name']}")
    for name in NAMES:  # the free coordinates with their boxes
        assert f"| `{name}` |" in text
    assert "| `com_goal[2]` | 0.51 | 0.38 | 0.52 |" in text
    assert "Cost tasks: `com`, `l_hand`; the spec's original cost convention" in text
    assert "Finish: `l_hand` within 3 cm of `target`" in text
    assert "`target` = (0.36, 0.09, 0.5)" in text
    improved = []
    with session_scope(url) as session:
        for study_id in ids:
            study = session.get(Study, study_id)
            done = [r for r in study.rollouts if r.state == "done"]
            original = next(r for r in study.rollouts if r.index == 0)
            best = next(r for r in study.rollouts if r.index == study.best_index)
            assert study.state == "done" and len(done) == BUDGET
            improved.append(best.index != 0)
            row = _row(text, str(study_id))
            assert f"| {BUDGET} / {BUDGET} | {best.index} | {num(best.rel_total, 3)} |" in row
            section = _section(text, f"## Study {study_id}:")
            assert _row(section, "evaluation") == f"| evaluation | 0 | {best.index} |"
            assert _row(section, "relative j_c") == f"| relative j_c | 1.000 | " \
                                                    f"{num(best.rel_total, 3)} |"
            assert _row(section, "relative goal").endswith(f"| {num(best.rel_goal, 3)} |")
            assert _row(section, "j_c") == f"| j_c | {num(original.j_c, 3)} | " \
                                           f"{num(best.j_c, 3)} |"
            error = 100 * best.summary["finish_error_final"]
            assert _row(section, "finish error, final (cm)").endswith(f"| {error:.2f} |")
            attained = "yes" if best.attained else "no"
            assert _row(section, "attained (finish rule)").endswith(f"| {attained} |")
            for task, value in best.summary["task_errors_final"].items():
                assert _row(section, f"`{task}` error, final (cm)").endswith(
                    f"| {100 * value:.2f} |")
            for k, name in enumerate(NAMES):
                assert _row(section, f"`{name}`").endswith(
                    f"| {original.theta[k]:.4f} | {best.theta[k]:.4f} |")
    assert any(improved), "no study improved on its original: choose another SEED"
    for name in ("spec_costs.png", "spec_theta.png", "spec_traces.png"):
        assert f"]({name})" in text
        _png(out / name)
    assert "spec_snapshots.png" in text and (out / "spec_snapshots.png").stat().st_size > 1000
    exported = json.loads((out / "studies.json").read_text())
    assert [s["id"] for s in exported] == ids


def test_spec_report_errors_are_one_line(store, tmp_path, capsys):
    url, ids, other, reaching = store

    def error(*args) -> str:
        assert main(["report", *args, "--out", str(tmp_path), "--db", url]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "Traceback" not in err, err
        return err

    assert "no study 999 in the database" in error("--spec", str(ids[0]), "999")
    assert f"study {reaching} is a reaching study, not a spec study" in error(
        "--spec", str(reaching))
    assert "ran different specs" in error("--spec", str(ids[0]), str(other))
    assert "give one of" in error("--spec", str(ids[0]), "--standing", str(ids[1]))
    assert not (tmp_path / "README.md").exists()


def test_render_rebuilds_a_spec_studys_scene(store, tmp_path, capsys):
    url, ids, _, _ = store
    with session_scope(url) as session:
        study = session.get(Study, ids[0])
        rollout_id = next(r.id for r in study.rollouts if r.index == study.best_index)
    path = tmp_path / "spec.gif"
    assert main(["render", str(rollout_id), "--out", str(path), "--fps", "2", "--size", "64",
                 "--db", url]) == 0  # fmt: skip
    frames = iio.imread(path, index=None)
    assert frames.shape[0] >= 3 and frames.shape[1:3] == (64, 64)
    assert np.ptp(frames.astype(int)) > 50
    assert "wrote" in capsys.readouterr().out
