"""Sweep rows and their summary: per solver and per case the seed's Fig. 4 statistics."""

from __future__ import annotations

import statistics
from collections import Counter
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from services.store.models import STUDY_ACTIVE, Study, Sweep
from services.store.studies import best_rollouts, original_rollouts, progress_of

CASES = ("reachable", "possibly_reachable", "unreachable")
COMPONENTS = ("total", "tracking", "goal", "energy")


def create_sweep(session: Session, **fields: Any) -> Sweep:
    sweep = Sweep(**fields)
    session.add(sweep)
    session.flush()
    return sweep


def study_table(session: Session, sweep_id: int) -> list[dict[str, Any]]:
    """One flat row per study of the sweep: what the export writes and the summary averages."""
    studies = list(
        session.scalars(select(Study).where(Study.sweep_id == sweep_id).order_by(Study.id))
    )
    ids = [s.id for s in studies]
    progress = progress_of(session, ids)
    best = best_rollouts(session, studies)
    original = original_rollouts(session, ids)
    rows = []
    for study in studies:
        b, o = best.get(study.id), original.get(study.id)
        target = study.params.get("target") or [None, None, None]
        rows.append(
            {
                "study_id": study.id,
                "solver": study.solver,
                "target_x": target[0],
                "target_y": target[1],
                "target_z": target[2],
                "state": study.state,
                "reason": study.reason,
                "case": study.case,
                "evaluations": progress[study.id].evaluations,
                "best_index": study.best_index,
                "best_theta": b.theta if b else None,
                **{f"rel_{c}": getattr(b, f"rel_{c}") if b else None for c in COMPONENTS},
                "original_attained": o.attained if o else None,
                "best_attained": b.attained if b else None,
            }
        )
    return rows


def _stats(values: list[float]) -> dict[str, float | None]:
    if not values:
        return {"mean": None, "std": None}
    return {
        "mean": statistics.fmean(values),
        "std": statistics.pstdev(values) if len(values) > 1 else 0.0,
    }


def summarize(rows: list[dict[str, Any]], solvers: list[str]) -> dict[str, Any]:
    """Progress of the sweep and, per solver and case, the counts, relative best costs and
    evaluations of the finished studies (mean and standard deviation)."""
    states = Counter(row["state"] for row in rows)
    by_solver: dict[str, Any] = {}
    for solver in solvers:
        cases = {}
        for case in CASES:
            group = [r for r in rows if r["solver"] == solver and r["case"] == case]
            cases[case] = {
                "count": len(group),
                **{
                    c: _stats([r[f"rel_{c}"] for r in group if r[f"rel_{c}"] is not None])
                    for c in COMPONENTS
                },
                "evaluations": _stats([r["evaluations"] for r in group]),
            }
        by_solver[solver] = cases
    active = sum(states[s] for s in STUDY_ACTIVE)
    return {
        "state": "running" if active else ("cancelled" if states["cancelled"] else "done"),
        "progress": {
            "studies": len(rows),
            "finished": len(rows) - active,
            **{s: states[s] for s in ("queued", "running", "done", "failed", "cancelled")},
            "evaluations": sum(r["evaluations"] for r in rows),
        },
        "solvers": by_solver,
    }
