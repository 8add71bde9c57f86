"""Checks shared by the end-to-end tests."""

from __future__ import annotations

import numpy as np
from conftest import wait_for

from core.solvers import make_solver
from core.study import TCOStudy
from services.store.db import session_scope
from services.store.models import Rollout, Study

FINAL = ("done", "failed", "cancelled")


def wait_finished(api, study_id: int, timeout_s: float) -> dict:
    def finished():
        study = api.get(f"/studies/{study_id}").json()
        return study if study["state"] in FINAL else None

    return wait_for(finished, timeout_s, f"study {study_id} to finish", every=0.5)


def stored(url: str, study_id: int) -> tuple[Study, list[Rollout]]:
    with session_scope(url) as session:
        study = session.get(Study, study_id)
        return study, list(study.rollouts)


def assert_exact_evaluations(url: str, study_id: int) -> list[Rollout]:
    """Every evaluation stored once, none missing, and Algorithm 1 rebuilt from the rows
    ends exactly where the service says the study ended."""
    study, rollouts = stored(url, study_id)
    assert study.state == "done", study.reason
    assert [r.index for r in rollouts] == list(range(len(rollouts)))
    assert all(r.state in ("done", "failed") for r in rollouts), [r.state for r in rollouts]
    for r in rollouts:  # a failure is the simulation's (a raise carries its type), never ours
        assert r.state == "done" or r.error, r.index
        print(f"study {study_id} rollout {r.index} failed: {r.error}") if r.error else None
    solver = make_solver(study.solver, np.array(study.lower), np.array(study.upper),
                         np.array(study.theta0), study.seed, **study.solver_options)  # fmt: skip
    history = [(r.index, np.array(r.theta), 0.0, r.j_c if r.state == "done" else None)
               for r in rollouts]  # fmt: skip
    tco = TCOStudy.rebuild(solver, np.array(study.theta0), history, budget=study.budget)
    assert tco.done and tco.n_evaluations == len(rollouts)
    assert tco.reason == study.reason and tco.best_index == study.best_index
    return rollouts
