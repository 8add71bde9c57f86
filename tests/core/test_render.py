"""Offscreen rendering of real configurations (MUJOCO_GL=osmesa, Debian's libosmesa6)."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from core.render import (
    ReplayRenderer,
    animation_indices,
    renderer_for,
    snapshot_indices,
    write_animation,
)
from core.scenarios import make_scenario

TARGET = [0.25, -0.22, 0.60]


@pytest.fixture(scope="module")
def reaching():
    scenario = make_scenario("reaching", target=TARGET)
    with renderer_for("reaching", {"target": TARGET}, width=160, height=120) as renderer:
        yield scenario, renderer


def test_frame_shows_the_robot(reaching):
    scenario, renderer = reaching
    frame = renderer.frame(scenario.setup.q0)
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 20  # robot, floor and sky: far from a blank picture
    empty = ReplayRenderer(renderer.sim, width=160, height=120)
    lowered = scenario.setup.q0.copy()
    lowered[2] -= 5.0  # the robot below the floor: only floor and sky remain
    try:
        assert np.abs(frame.astype(int) - empty.frame(lowered).astype(int)).mean() > 5
    finally:
        empty.close()


def test_marker_and_pose_change_the_picture(reaching):
    scenario, renderer = reaching
    q = scenario.setup.q0
    plain = renderer.frame(q)
    marked = renderer.frame(q, markers=(np.array(TARGET),))
    assert (plain != marked).any(axis=2).sum() > 5  # the green target sphere
    bent = q.copy()
    bent[7:] += 0.3
    assert (plain != renderer.frame(bent)).any(axis=2).sum() > 200


def test_sample_choices():
    t = np.arange(0, 2.01, 0.04)
    assert snapshot_indices(t, 6).tolist() == [0, 10, 20, 30, 40, 50]
    fast = animation_indices(t, 25)
    assert fast[0] == 0 and fast[-1] == len(t) - 1 and len(fast) == len(t)
    assert len(animation_indices(t, 12.5)) == 26
    assert snapshot_indices(np.zeros(0), 3).size == 0


def test_gif_holds_every_frame(tmp_path, reaching):
    scenario, renderer = reaching
    q = scenario.setup.q0
    frames = [renderer.frame(np.r_[q[:7], q[7:] + 0.2 * k]) for k in range(3)]
    path = tmp_path / "a.gif"
    write_animation(path, frames, fps=10)
    assert iio.imread(path, index=None).shape[0] == 3
    with pytest.raises(ValueError, match="gif or .mp4"):
        write_animation(tmp_path / "a.png", frames, fps=10)


def test_mp4_holds_every_frame(tmp_path, reaching):
    scenario, renderer = reaching
    q = scenario.setup.q0
    frames = [renderer.frame(np.r_[q[:7], q[7:] + 0.1 * k]) for k in range(4)]
    path = tmp_path / "a.mp4"
    write_animation(path, frames, fps=10)
    decoded = iio.imread(path, index=None, plugin="pyav")
    assert decoded.shape[:3] == (4, 120, 160)
    # lossy, but the same pictures: the robot's pose changes between frames as it did
    assert np.abs(decoded[0].astype(int) - frames[0].astype(int)).mean() < 8
    assert np.abs(decoded[3].astype(int) - decoded[0].astype(int)).mean() > 1
