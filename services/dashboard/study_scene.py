"""What a study adds to the scene: the reach target coloured by case, the theta box, every
evaluated theta coloured by its cost, the selected one, and the bench of sit-to-stand."""

from __future__ import annotations

from functools import cache

import numpy as np
import viser

from core.scenarios.reaching import ATTAIN_RADIUS
from core.sim.scene import Bench
from services.dashboard.colors import case_color, cost_colors
from services.dashboard.series import relative_cost
from services.dashboard.views import StudyView

ROOT = "/study"
GHOST_TARGET = "/original/target"


@cache
def bench_pose() -> tuple[float, float]:
    """(x, top) of the sit-to-stand bench (core settles the seat first: ~2.5 s, once)."""
    from core.scenarios.standing import seated_start

    _, x, top, _ = seated_start()
    return float(x), float(top)


def theta_points(study: StudyView) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) thetas of the finished evaluations and their (N, 3) cost colours."""
    rows = [r for r in study.rollouts if r.finished]
    points = np.array([r.theta for r in rows], dtype=np.float32).reshape(-1, 3)
    colors = cost_colors(relative_cost(r) if r.state == "done" else None for r in rows)
    return points, colors


class StudyScene:
    """The overlays of the open study in one client's scene."""

    def __init__(self, client: viser.ClientHandle):
        self.scene = client.scene
        self._nodes: dict[str, viser.SceneNodeHandle] = {}
        self._ghost_target = False

    def _put(self, key: str, handle: viser.SceneNodeHandle) -> None:
        old = self._nodes.pop(key, None)
        if old is not None:
            old.remove()
        self._nodes[key] = handle

    def clear(self) -> None:
        for handle in self._nodes.values():
            handle.remove()
        self._nodes = {}

    def show(self, study: StudyView, selected: int | None) -> None:
        """Draw (or redraw, as rollouts arrive) the overlays of `study`."""
        s = self.scene
        for key, name in (("target", f"{ROOT}/target"), ("ghost_target", GHOST_TARGET)):
            if study.target is not None:  # the original, moved aside, keeps its own target
                self._put(key, s.add_icosphere(
                    name, ATTAIN_RADIUS, case_color(study.case), opacity=0.6,
                    position=study.target, cast_shadow=False,
                    visible=key == "target" or self._ghost_target,
                ))  # fmt: skip
        if study.lower is not None and study.upper is not None:
            lower, upper = np.array(study.lower), np.array(study.upper)
            self._put("box", s.add_box(
                f"{ROOT}/theta_box", (60, 60, 60), tuple(upper - lower), wireframe=True,
                position=tuple((lower + upper) / 2), cast_shadow=False,
            ))  # fmt: skip
        points, colors = theta_points(study)
        if len(points):
            self._put("thetas", s.add_point_cloud(
                f"{ROOT}/thetas", points, colors, point_size=0.012, point_shape="circle",
                precision="float32",
            ))  # fmt: skip
        self.select(study, selected)
        if study.scenario == "standing" and "bench" not in self._nodes:
            x, top = bench_pose()
            sx, sy, _ = Bench(x).size
            self._put("bench", s.add_box(
                f"{ROOT}/bench", (150, 110, 70), (sx, sy, top), position=(x, 0.0, top / 2),
            ))  # fmt: skip

    def show_ghost_target(self, visible: bool) -> None:
        """The original moved aside (side by side) shows its own copy of the target."""
        self._ghost_target = visible
        if "ghost_target" in self._nodes:
            self._nodes["ghost_target"].visible = visible

    def select(self, study: StudyView, index: int | None) -> None:
        """Ring the selected evaluation's theta."""
        row = None if index is None else study.rollout(index)
        if row is None:
            return
        self._put("selected", self.scene.add_icosphere(
            f"{ROOT}/selected", 0.012, (20, 20, 20), wireframe=True, position=row.theta,
            cast_shadow=False,
        ))  # fmt: skip
