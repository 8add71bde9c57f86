"""Snapshot strips of stored rollouts (seed Fig. 5 and 10), rendered offscreen by MuJoCo."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from services.report.data import load_replay
from services.report.plots import strip_figure
from services.store.models import Rollout, Study

SNAPSHOTS = 6
SIZE = 320


def strip(url: str, study: Study, motions: list[tuple[str, Rollout]], path: Path,
          title: str) -> Path:
    """One row of snapshots per (label, rollout) of `study`'s scene; the reaching target is
    drawn as a green sphere."""
    from core.render import renderer_for, snapshot_indices  # MuJoCo GL: only when drawing

    target = study.params.get("target")
    markers = () if target is None else (np.asarray(target, dtype=float),)
    rows = []
    with renderer_for(study.scenario, study.params, width=SIZE, height=SIZE) as renderer:
        for label, rollout in motions:
            replay = load_replay(url, rollout.id)
            index = snapshot_indices(replay["t"], SNAPSHOTS)
            rows.append({"label": label, "times": replay["t"][index],
                         "frames": renderer.frames(replay["q"][index], markers)})  # fmt: skip
    return strip_figure(path, rows, title)
