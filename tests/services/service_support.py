"""Constants and row builders shared by the service tests (conftest holds the fixtures)."""

from __future__ import annotations

import numpy as np

from services.store.db import session_scope
from services.store.models import Rollout, Study
from services.store.replay import encode
from services.store.rollouts import RolloutResult, add_candidates, record

TOKEN = "test-token"


def add_finished_rollouts(url: str, study_id: int, n: int = 3) -> list[int]:
    """Store n done rollouts (costs, summary, replay) as a worker would, for read tests."""
    with session_scope(url, write=True) as session:
        study = session.get(Study, study_id)
        ids = add_candidates(session, study, [(i, [0.01 * i, -0.1, 0.5]) for i in range(n)])
        for i, rollout_id in enumerate(ids):
            rollout = session.get(Rollout, rollout_id)
            replay = encode({"t": np.linspace(0, 1, 50), "com": np.zeros((50, 3)), "frames": ["a"]})
            result = RolloutResult(
                failed=False,
                cost={
                    "tracking": {"com": 0.1, "hand": 0.2},
                    "goal": {"com": 0.3, "hand": 0.4},
                    "energy": 0.5,
                    "t_end": 2.0,
                    "j_c": 1.0 - 0.1 * i,
                },
                attained=i > 0,
                wall_s=0.7,
                summary={"attained": i > 0},
                replay=replay,
            )
            relative = {"total": 1.0 - 0.1 * i, "tracking": 1.0, "goal": 1.0, "energy": 1.0}
            record(session, rollout, result, relative)
        study.best_index = n - 1
    return ids
