"""Offscreen MuJoCo pictures of a recorded rollout: frames, snapshot strips, GIF or MP4.

A replay stores the Pinocchio configuration `q` every 40 ms; each frame sets it into a
`Simulator` of the scenario's robot (`sim.reset(q)`, no physics) and draws it with
`mujoco.Renderer`. Without a display, MuJoCo needs an offscreen GL: `MUJOCO_GL=osmesa` is
the default here (Debian's libosmesa6), set before mujoco is first imported.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402

import imageio.v3 as iio  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from core.sim.simulator import Simulator  # noqa: E402


@dataclass(frozen=True)
class View:
    """A free camera: the point looked at, distance (m), azimuth and elevation (deg)."""

    lookat: tuple[float, float, float] = (0.12, -0.12, 0.45)
    distance: float = 1.8
    azimuth: float = 145.0
    elevation: float = -12.0


VIEWS = {
    "reaching": View(),
    "standing": View(lookat=(0.0, -0.07, 0.35), distance=1.7, azimuth=90.0, elevation=-8.0),
}
"""Reaching from the front right (the reaching hand); standing from the right side (x to the
right of the picture, the direction the robot rises towards)."""


class ReplayRenderer:
    """Draws configurations of one simulator's robot; use as a context manager.

    Software GL is slow: a 400 x 400 frame takes ~0.3 s without shadows, ~1 s with them.
    """

    def __init__(self, sim: Simulator, view: View | None = None, width: int = 400,
                 height: int = 400, shadows: bool = True):
        view = view or View()
        self.sim = sim
        self.shadows = shadows
        self.renderer = mujoco.Renderer(sim.model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.lookat[:] = view.lookat
        self.camera.distance = view.distance
        self.camera.azimuth = view.azimuth
        self.camera.elevation = view.elevation

    def frame(self, q: np.ndarray, markers: tuple[np.ndarray, ...] = ()) -> np.ndarray:
        """One RGB picture (height, width, 3) of configuration q, markers as green spheres."""
        self.sim.reset(np.asarray(q, dtype=float))
        self.renderer.update_scene(self.sim.data, self.camera)
        self.renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        for point in markers:
            _add_sphere(self.renderer.scene, np.asarray(point, dtype=float))
        return self.renderer.render().copy()

    def frames(self, qs, markers: tuple[np.ndarray, ...] = ()) -> list[np.ndarray]:
        return [self.frame(q, markers) for q in qs]

    def close(self) -> None:
        self.renderer.close()

    def __enter__(self) -> ReplayRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def renderer_for(scenario: str, params: dict, **size) -> ReplayRenderer:
    """A renderer of the scene a study ran in (`make_scenario(scenario, **params)`)."""
    from core.scenarios import make_scenario

    sim = make_scenario(scenario, **params).setup.sim
    return ReplayRenderer(sim, VIEWS.get(scenario), **size)


def _add_sphere(scene: mujoco.MjvScene, point: np.ndarray, radius: float = 0.02) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(scene.geoms[scene.ngeom], mujoco.mjtGeom.mjGEOM_SPHERE,
                        np.full(3, radius), point, np.eye(3).ravel(),
                        np.array([0.1, 0.8, 0.2, 0.9], dtype=np.float32))
    scene.ngeom += 1


def snapshot_indices(t: np.ndarray, count: int) -> np.ndarray:
    """Indices of `count` samples evenly spread in time, first and last included."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    return _nearest(t, np.linspace(t[0], t[-1], max(1, count)))


def animation_indices(t: np.ndarray, fps: float) -> np.ndarray:
    """Indices of the samples nearest to a clock ticking at `fps`, last sample included."""
    t = np.asarray(t, dtype=float)
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    return _nearest(t, np.r_[np.arange(t[0], t[-1], 1.0 / fps), t[-1]])


def _nearest(t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Sorted unique indices of the samples of t nearest to each of `times`."""
    return np.unique(np.abs(t[:, None] - times[None, :]).argmin(axis=0))


def write_animation(path: Path, frames: list[np.ndarray], fps: float) -> None:
    """An animated GIF (Pillow) or MP4 (H.264 through PyAV) of the frames."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        iio.imwrite(path, np.stack(frames), duration=1000.0 / fps, loop=0)
    elif suffix == ".mp4":
        iio.imwrite(path, np.stack(frames), plugin="pyav", codec="libx264", fps=fps)
    else:
        raise ValueError(f"animation must be .gif or .mp4, got {path.name}")
