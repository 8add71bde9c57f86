"""Running one rollout: claim its lease, simulate under a heartbeat, store the result and
advance the study in one transaction, then hand the next rollouts to the broker.

The worker that completes a batch also runs the first rollout of the next one itself (its
scenario is warm in this process and no broker round trip is needed); the others are queued.
A rollout whose lease the reaper takes back while it runs is abandoned at the next heartbeat:
its new attempt gives the result, and the process is free for other work.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.costs import CostBreakdown, CostConvention, relative_costs
from core.scenarios.base import RolloutAborted
from services.settings import Settings
from services.store.db import session_scope
from services.store.models import STUDY_ACTIVE, Study
from services.store.replay import encode
from services.store.rollouts import RolloutResult, claim, record
from services.store.studies import lock_study, lock_study_with_original
from services.worker.advance import advance, fail, scenario_box
from services.worker.dispatch import Dispatcher
from services.worker.heartbeat import Heartbeat
from services.worker.scenarios import get_scenario

log = logging.getLogger(__name__)


def worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


@dataclass(frozen=True)
class Job:
    """What a claimed rollout needs, read in the claim's transaction."""

    rollout_id: int
    study_id: int
    index: int
    scenario: str
    params: dict
    theta: list[float]
    scoring: dict
    """The study's cost convention and weights (keyword arguments of the scenario)."""


def simulate(job: Job, should_stop: Callable[[], bool] | None = None) -> RolloutResult | None:
    """Run the scenario; any exception becomes a failed result carrying its message. None
    when `should_stop` aborted it: there is no result, the rollout's new attempt gives one."""
    started = time.perf_counter()
    try:
        scenario = get_scenario(job.scenario, job.params | job.scoring)
        rollout = scenario.run(np.array(job.theta), should_stop)
    except RolloutAborted:
        return None
    except Exception as exc:  # a broken rollout is data for the study, not a worker crash
        log.exception("rollout %s raised", job.rollout_id)
        return RolloutResult(
            failed=True,
            error=f"{type(exc).__name__}: {exc}",
            wall_s=time.perf_counter() - started,
        )
    summary = rollout.summary
    cost = rollout.cost
    return RolloutResult(
        failed=rollout.failed or cost is None,
        error=rollout.error or (None if cost is not None else "no sample recorded"),
        cost=None if cost is None else {**cost.to_dict(), "j_c": cost.total},
        attained=summary.get("attained"),
        stood=summary.get("stood"),
        fell=summary.get("fell"),
        wall_s=summary.get("wall_s", time.perf_counter() - started),
        summary=summary,
        replay=encode(rollout.replay()),
    )


def scoring(study: Study) -> dict:
    """How the study scores its rollouts, as scenario keyword arguments."""
    return {"cost_convention": study.cost_convention, "cost_weights": study.cost_weights}


def relative(cost: dict | None, reference: dict | None, study: Study) -> dict | None:
    """Costs relative to the original rollout's (eq. 13), per component, both under the
    study's convention."""
    if cost is None or reference is None:
        return None
    convention = CostConvention(study.cost_convention, study.cost_weights)

    def breakdown(c: dict) -> CostBreakdown:
        return CostBreakdown(c["tracking"], c["goal"], c["energy"], c["t_end"], convention)

    return relative_costs(breakdown(cost), breakdown(reference))


Simulate = Callable[[Job, Callable[[], bool] | None], RolloutResult | None]
"""How a claimed rollout becomes a result: :func:`simulate`, or a stand-in (bench/coordination.py
runs the real claim, heartbeat, store and advance path around a sleep)."""


class Executor:
    """Runs rollouts for one worker process."""

    def __init__(self, settings: Settings, dispatcher: Dispatcher, simulate: Simulate = simulate):
        self.settings = settings
        self.dispatcher = dispatcher
        self.simulate = simulate
        self.owner = worker_id()

    @property
    def url(self) -> str:
        return self.settings.db_url

    def _claim(self, session, rollout_id: int) -> Job | None:
        rollout = claim(session, rollout_id, self.owner)
        if rollout is None:
            return None
        study = session.get(Study, rollout.study_id)
        return Job(rollout.id, study.id, rollout.index, study.scenario, study.params,
                   rollout.theta, scoring(study))

    def run(self, rollout_id: int) -> None:
        """Run a queued rollout, then go on with the next one this worker claimed, if any."""
        with session_scope(self.url, write=True) as session:
            job = self._claim(session, rollout_id)
        while job is not None:
            with Heartbeat(self.url, job.rollout_id, self.owner,
                           self.settings.heartbeat_s) as beat:  # fmt: skip
                result = self.simulate(job, beat.lost.is_set)
            if result is None:  # the reaper took the lease back: another attempt runs it
                log.warning("abandoned rollout %s: its lease was taken back", job.rollout_id)
                return
            job = self._store(job, result)

    def _store(self, job: Job, result: RolloutResult) -> Job | None:
        """Write the result, advance the study, claim one new rollout, queue the others."""
        with session_scope(self.url, write=True) as session:
            study, original = lock_study_with_original(session, job.study_id)
            # the original is the reference of the relative costs
            reference = result.cost if job.index == 0 else original
            stored = record(session, job.rollout_id, result,
                            relative(result.cost, reference, study))  # fmt: skip
            if not stored:
                return None  # another attempt stored its result first
            new_ids = advance(session, study, self.settings.max_failures)
            mine = self._claim(session, new_ids[0]) if new_ids else None
        self.dispatcher.rollouts(new_ids[1:] if mine else new_ids)
        return mine

    def start(self, study_id: int) -> None:
        """Start a study (first rollout: the original waypoint) or advance a stalled one."""
        box, problem = None, None
        with session_scope(self.url) as session:
            study = session.get(Study, study_id)
            if study is None:
                return
            if study.theta0 is None and study.state in STUDY_ACTIVE:
                try:
                    box = scenario_box(study)
                except Exception as exc:  # bad parameters: the study fails with the reason
                    problem = f"failed: invalid scenario ({type(exc).__name__}: {exc})"
        with session_scope(self.url, write=True) as session:
            study = lock_study(session, study_id)
            if problem is not None:
                if study.state in STUDY_ACTIVE and study.theta0 is None:
                    fail(study, problem)
                return
            new_ids = advance(session, study, self.settings.max_failures, box)
        self.dispatcher.rollouts(new_ids)
