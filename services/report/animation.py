"""A stored rollout as an animated GIF or MP4 (`tcopt render`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from services.report.data import load_replay, load_rollout


def render_rollout(url: str, rollout_id: int, path: Path, fps: float, size: int) -> int:
    """Write the animation; returns its frame count. Shadows are off (3x faster in software
    GL)."""
    from core.render import animation_indices, renderer_for, write_animation

    study, _ = load_rollout(url, rollout_id)
    replay = load_replay(url, rollout_id)
    target = study.params.get("target")
    markers = () if target is None else (np.asarray(target, dtype=float),)
    index = animation_indices(replay["t"], fps)
    with renderer_for(study.scenario, study.params, width=size, height=size,
                      shadows=False) as renderer:  # fmt: skip
        frames = renderer.frames(replay["q"][index], markers)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_animation(path, frames, fps)
    return len(frames)
