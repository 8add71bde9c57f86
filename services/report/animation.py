"""A stored rollout as an animated GIF or MP4 (`tcopt render`)."""

from __future__ import annotations

from pathlib import Path

from services.report.data import load_replay, load_rollout
from services.report.snapshots import markers, renderer


def render_rollout(url: str, rollout_id: int, path: Path, fps: float, size: int) -> int:
    """Write the animation; returns its frame count. Shadows are off (3x faster in software
    GL). The scene is rebuilt from the study's stored params (a spec study: its spec)."""
    from core.render import animation_indices, write_animation

    study, rollout = load_rollout(url, rollout_id)
    replay = load_replay(url, rollout_id)
    points = markers(study, rollout)
    index = animation_indices(replay["t"], fps)
    with renderer(study, width=size, height=size, shadows=False) as drawer:
        frames = drawer.frames(replay["q"][index], points)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_animation(path, frames, fps)
    return len(frames)
