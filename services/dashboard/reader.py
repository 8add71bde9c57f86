"""Read-only access to the store: picker entries, studies, sweeps and replay data.

The dashboard never writes. SQLite is opened with `mode=ro`; on PostgreSQL every
transaction is read-only (`default_transaction_read_only`). Everything returned is a plain
snapshot (`views`), so no ORM object outlives its session.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

from sqlalchemy import Engine, create_engine, func, select
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session

from services.dashboard.views import Entry, RolloutRow, StudyView, SweepView
from services.store.models import STUDY_ACTIVE, Replay, Rollout, Study, Sweep
from services.store.replay import decode
from services.store.studies import progress_of
from services.store.sweeps import bo_preset, study_table, summarize

ENTRY_LIMIT = 200


def readonly_engine(url: str) -> Engine:
    """An engine that cannot write to the database at `url`."""
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        path = parsed.database or ""
        return create_engine(f"sqlite:///file:{path}?mode=ro&uri=true",
                             connect_args={"timeout": 30})  # fmt: skip
    return create_engine(
        url,
        pool_pre_ping=True,
        pool_size=3,
        connect_args={"options": "-c default_transaction_read_only=on"},
    )


def _tuple(values: list | None) -> tuple[float, ...] | None:
    return None if values is None else tuple(float(v) for v in values)


def _rollout_row(r: Rollout) -> RolloutRow:
    return RolloutRow(
        id=r.id,
        index=r.index,
        state=r.state,
        theta=tuple(float(v) for v in r.theta),
        j_c=r.j_c,
        relative={c: getattr(r, f"rel_{c}") for c in ("total", "tracking", "goal", "energy")},
        tracking=dict(r.tracking or {}),
        goal=dict(r.goal or {}),
        energy=r.energy,
        t_end=r.t_end,
        attained=r.attained,
        fell=r.fell,
        error=r.error,
    )


class Reader:
    """Queries of the dashboard, each in its own short read-only session."""

    def __init__(self, url: str):
        self.engine = readonly_engine(url)

    def close(self) -> None:
        self.engine.dispose()

    def entries(self, limit: int = ENTRY_LIMIT) -> list[Entry]:
        """Sweeps and the studies outside any sweep, newest first."""
        with Session(self.engine) as session:
            sweeps = list(session.scalars(select(Sweep).order_by(Sweep.id.desc()).limit(limit)))
            studies = list(session.scalars(
                select(Study).where(Study.sweep_id.is_(None))
                .order_by(Study.id.desc()).limit(limit)
            ))  # fmt: skip
            progress = progress_of(session, [s.id for s in studies])
            states = self._sweep_states(session, [s.id for s in sweeps])
        entries = [
            Entry("study", s.id, s.name, s.state, progress[s.id].evaluations, s.budget,
                  s.created_at)
            for s in studies
        ]  # fmt: skip
        for sweep in sweeps:
            counts = states.get(sweep.id, Counter())
            active = sum(counts[s] for s in STUDY_ACTIVE)
            total = sum(counts.values())
            state = "running" if active else ("cancelled" if counts["cancelled"] else "done")
            entries.append(Entry("sweep", sweep.id, sweep.name, state, total - active, total,
                                 sweep.created_at))  # fmt: skip
        entries.sort(key=lambda e: e.created_at, reverse=True)
        return entries[:limit]

    @staticmethod
    def _sweep_states(session: Session, sweep_ids: list[int]) -> dict[int, Counter]:
        rows = session.execute(
            select(Study.sweep_id, Study.state, func.count(Study.id))
            .where(Study.sweep_id.in_(sweep_ids))
            .group_by(Study.sweep_id, Study.state)
        )
        out: dict[int, Counter] = {}
        for sweep_id, state, count in rows:
            out.setdefault(sweep_id, Counter())[state] = count
        return out

    def study_entry(self, study_id: int) -> Entry | None:
        """The picker entry of one study (its state and progress), to notice changes."""
        with Session(self.engine) as session:
            s = session.get(Study, study_id)
            if s is None:
                return None
            progress = progress_of(session, [s.id])[s.id]
            return Entry("study", s.id, s.name, s.state, progress.evaluations, s.budget,
                         s.created_at)  # fmt: skip

    def sweep_studies(self, sweep_id: int) -> list[Entry]:
        """The studies of a sweep, newest first."""
        with Session(self.engine) as session:
            studies = list(session.scalars(
                select(Study).where(Study.sweep_id == sweep_id).order_by(Study.id.desc())
            ))  # fmt: skip
            progress = progress_of(session, [s.id for s in studies])
        return [Entry("study", s.id, s.name, s.state, progress[s.id].evaluations, s.budget,
                      s.created_at) for s in studies]  # fmt: skip

    def study(self, study_id: int) -> StudyView | None:
        with Session(self.engine) as session:
            s = session.get(Study, study_id)
            if s is None:
                return None
            rollouts = tuple(_rollout_row(r) for r in s.rollouts)
            return StudyView(
                id=s.id, name=s.name, scenario=s.scenario, solver=s.solver, state=s.state,
                reason=s.reason, params=dict(s.params or {}), lower=_tuple(s.lower),
                upper=_tuple(s.upper), theta0=_tuple(s.theta0), budget=s.budget,
                best_index=s.best_index, case=s.case, sweep_id=s.sweep_id, rollouts=rollouts,
                cost_convention=s.cost_convention, cost_weights=dict(s.cost_weights),
                bo_preset=bo_preset(s.solver, s.solver_options), owner=s.owner,
                priority=s.priority,
            )  # fmt: skip

    def sweep(self, sweep_id: int) -> SweepView | None:
        with Session(self.engine) as session:
            sweep = session.get(Sweep, sweep_id)
            if sweep is None:
                return None
            rows = study_table(session, sweep_id)
            solvers = tuple(sweep.solvers)
            return SweepView(sweep.id, sweep.name, sweep.scenario, solvers, tuple(rows),
                             summarize(rows, list(solvers)), sweep.cost_convention,
                             dict(sweep.cost_weights), sweep.owner, sweep.priority)  # fmt: skip

    def replay(self, rollout_id: int) -> dict[str, Any] | None:
        """The decoded replay of a rollout; None while it has none (pending or failed early)."""
        with Session(self.engine) as session:
            data = session.scalar(select(Replay.data).where(Replay.rollout_id == rollout_id))
        return None if data is None else decode(data)

    def any_replayed_rollout(self, sweep_id: int) -> int | None:
        """A rollout of the sweep with a replay (its first frame poses the sweep's robot)."""
        with Session(self.engine) as session:
            return session.scalar(
                select(Replay.rollout_id)
                .join(Rollout, Rollout.id == Replay.rollout_id)
                .join(Study, Study.id == Rollout.study_id)
                .where(Study.sweep_id == sweep_id)
                .limit(1)
            )
