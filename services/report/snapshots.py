"""Snapshot strips of stored rollouts (seed Fig. 5 and 10), rendered offscreen by MuJoCo, and
the scene a stored rollout is drawn in (its markers and camera), for strips and animations."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from services.report.data import load_replay
from services.report.plots import strip_figure
from services.store.models import Rollout, Study

SNAPSHOTS = 6
SIZE = 320


def markers(study: Study, rollout: Rollout | None) -> tuple[np.ndarray, ...]:
    """The points drawn as green spheres: a reaching study's target, else the rollout's
    finish point (a spec study's, from its summary: it may move with theta)."""
    target = study.params.get("target")
    if target is None and rollout is not None:
        target = (rollout.summary or {}).get("finish_point")
    return () if target is None else (np.asarray(target, dtype=float),)


def renderer(study: Study, **size):
    """A renderer of the study's scene, rebuilt from its stored params. A spec study is seen
    as the sit-to-stand is if seated, else as reaching is (from the front right: either
    hand's reach shows)."""
    from core.render import VIEWS, ReplayRenderer, renderer_for

    if study.scenario != "spec":
        return renderer_for(study.scenario, study.params, **size)
    from core.scenarios import make_scenario

    seated = (study.params["spec"].get("robot") or {}).get("setup") == "seated"
    view = VIEWS["standing" if seated else "reaching"]
    return ReplayRenderer(make_scenario("spec", **study.params).setup.sim, view, **size)


def strip(url: str, study: Study, motions: list[tuple[str, Rollout]], path: Path,
          title: str) -> Path:
    """One row of snapshots per (label, rollout) of `study`'s scene; the reaching target (a
    spec's finish point) is drawn as a green sphere."""
    from core.render import snapshot_indices  # MuJoCo GL: only when drawing

    rows = []
    with renderer(study, width=SIZE, height=SIZE) as drawer:
        for label, rollout in motions:
            replay = load_replay(url, rollout.id)
            index = snapshot_indices(replay["t"], SNAPSHOTS)
            rows.append({"label": label, "times": replay["t"][index],
                         "frames": drawer.frames(replay["q"][index],
                                                 markers(study, rollout))})  # fmt: skip
    return strip_figure(path, rows, title)
