"""What a report reads, from the database alone: sweeps, studies, their rollouts and replays."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np
from sqlalchemy import func, select

from services.store.db import session_scope
from services.store.models import Replay, Rollout, Study, Sweep
from services.store.replay import decode
from services.store.sweeps import study_table, summarize


@dataclass(frozen=True)
class Timing:
    """Wall-clock span of a set of studies (creation to last finish) and their rollouts."""

    started: datetime | None
    finished: datetime | None
    rollouts: int
    rollout_wall_s: float

    @property
    def wall_s(self) -> float | None:
        if self.started is None or self.finished is None:
            return None
        return (self.finished - self.started).total_seconds()


@dataclass(frozen=True)
class SweepData:
    id: int
    name: str
    solvers: list[str]
    targets: dict[str, Any]
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    timing: Timing
    box: tuple[list[float] | None, list[float] | None]
    """Bounds (lower, upper) of theta, the CoM goal: those of the sweep's first study."""
    cost_convention: str
    cost_weights: dict[str, float]

    @property
    def bo_preset(self) -> str | None:
        return next((r["bo_preset"] for r in self.rows if r["bo_preset"]), None)

    @property
    def label(self) -> str:
        """`sweep 3: original costs, BO original`."""
        preset = f", BO {self.bo_preset}" if self.bo_preset else ""
        return f"sweep {self.id}: {self.cost_convention} costs{preset}"


@dataclass(frozen=True)
class StudyData:
    """A study with its original (index 0) and best rollouts."""

    study: Study
    original: Rollout | None
    best: Rollout | None
    evaluations: int
    timing: Timing


def _timing(session, study_ids: list[int], started: datetime | None) -> Timing:
    count, wall, first, last = session.execute(
        select(func.count(Rollout.id), func.sum(Rollout.wall_s), func.min(Rollout.started_at),
               func.max(Rollout.finished_at))
        .where(Rollout.study_id.in_(study_ids), Rollout.state.in_(("done", "failed")))
    ).one()  # fmt: skip
    return Timing(started or first, last, int(count or 0), float(wall or 0.0))


def load_sweep(url: str, sweep_id: int) -> SweepData:
    with session_scope(url) as session:
        sweep = session.get(Sweep, sweep_id)
        if sweep is None:
            raise LookupError(f"no sweep {sweep_id} in the database")
        rows = study_table(session, sweep_id)
        timing = _timing(session, [r["study_id"] for r in rows], sweep.created_at)
        studies = session.scalars(select(Study).where(Study.sweep_id == sweep_id))
        first = next((s for s in studies if s.lower), None)
        box = (first.lower, first.upper) if first else (None, None)
        return SweepData(sweep.id, sweep.name, list(sweep.solvers), dict(sweep.targets), rows,
                         summarize(rows, list(sweep.solvers)), timing, box,
                         sweep.cost_convention, dict(sweep.cost_weights))  # fmt: skip


def load_studies(url: str, study_ids: list[int]) -> list[StudyData]:
    out = []
    with session_scope(url) as session:
        for study_id in study_ids:
            study = session.get(Study, study_id)
            if study is None:
                raise LookupError(f"no study {study_id} in the database")
            rollouts = list(study.rollouts)
            by_index = {r.index: r for r in rollouts}
            evaluations = sum(r.state in ("done", "failed") for r in rollouts)
            out.append(StudyData(study, by_index.get(0), by_index.get(study.best_index),
                                 evaluations, _timing(session, [study.id], study.created_at)))
    return out


def energy_shares(url: str, sweep_id: int) -> list[tuple[str, str | None, float]]:
    """(solver, case, share) per study: the weighted energy term's share of its original
    rollout's j_c (energy enters as w_e j_e / t_end under both conventions)."""
    with session_scope(url) as session:
        rows = session.execute(
            select(Study.solver, Study.case, Study.cost_weights, Rollout.energy, Rollout.t_end,
                   Rollout.j_c)
            .join(Study, Study.id == Rollout.study_id)
            .where(Study.sweep_id == sweep_id, Rollout.index == 0, Rollout.j_c.is_not(None))
        ).all()
    return [(solver, case, weights.get("energy", 0.0) * e / t / j)
            for solver, case, weights, e, t, j in rows if e is not None and t and j]


def best_fell(url: str, sweep_id: int) -> set[int]:
    """The studies of the sweep whose best rollout fell."""
    with session_scope(url) as session:
        return set(session.scalars(
            select(Study.id)
            .join(Rollout, (Rollout.study_id == Study.id) & (Rollout.index == Study.best_index))
            .where(Study.sweep_id == sweep_id, Rollout.fell.is_(True))
        ))  # fmt: skip


def lowest_body_heights(url: str, study_ids: list[int]) -> list[float]:
    """The lowest robot body height of every stored rollout of the studies that has one."""
    with session_scope(url) as session:
        summaries = session.scalars(select(Rollout.summary).where(
            Rollout.study_id.in_(study_ids), Rollout.summary.is_not(None))).all()
    return [s[LOWEST] for s in summaries if s.get(LOWEST) is not None]


LOWEST = "lowest_body_z"
"""The rollout summary's field of the lowest robot body height (m)."""


ROLLOUT_COLUMNS = ("index", "generation", "theta", "state", "attempts", "j_c", "rel_total",
                   "rel_tracking", "rel_goal", "rel_energy", "tracking", "goal", "energy",
                   "t_end", "stood", "fell", "attained", "wall_s", "error", "summary")
STUDY_COLUMNS = ("id", "name", "scenario", "params", "solver", "seed", "budget", "state",
                 "reason", "best_index", "lower", "upper", "theta0", "created_at", "finished_at")


def export_studies(url: str, study_ids: list[int]) -> list[dict[str, Any]]:
    """The studies' rows with all their rollouts' rows (no replay data), JSON-able."""
    out = []
    with session_scope(url) as session:
        for study_id in study_ids:
            study = session.get(Study, study_id)
            row = {c: getattr(study, c) for c in STUDY_COLUMNS}
            row["rollouts"] = [{c: getattr(r, c) for c in ROLLOUT_COLUMNS}
                               for r in study.rollouts]  # fmt: skip
            out.append(row)
    return out


def load_rollout(url: str, rollout_id: int) -> tuple[Study, Rollout]:
    with session_scope(url) as session:
        rollout = session.get(Rollout, rollout_id)
        if rollout is None:
            raise LookupError(f"no rollout {rollout_id} in the database")
        return session.get(Study, rollout.study_id), rollout


def load_replay(url: str, rollout_id: int) -> dict[str, Any]:
    """A rollout's replay with its numeric series as numpy arrays."""
    with session_scope(url) as session:
        replay = session.get(Replay, rollout_id)
        if replay is None:
            raise LookupError(f"rollout {rollout_id} has no stored replay")
        data = decode(replay.data)
    return {k: np.asarray(v, dtype=float) if isinstance(v, list) and k != "joint_names" else v
            for k, v in data.items()}


def study_rollout_pair(url: str, study_id: int) -> tuple[Study, Rollout, Rollout]:
    """A study with its original (index 0) and best rollouts."""
    (data,) = load_studies(url, [study_id])
    if data.original is None or data.best is None:
        raise LookupError(f"study {study_id} has no original or best rollout")
    return data.study, data.original, data.best
