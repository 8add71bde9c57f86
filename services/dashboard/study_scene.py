"""What a study adds to the scene: the reach target coloured by case, the theta box, every
evaluated theta coloured by its cost, the selected one, and the bench of sit-to-stand.

A spec study draws its spec's fixed points instead of the reach target (every waypoint that
resolves without theta, labelled with its task; the finish point as a sphere of the finish
radius, coloured by case) and its bench if it is seated. Its theta box and thetas are drawn
when theta has three coordinates; a longer theta is the study panel's parallel coordinates.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import viser

from core.scenarios.reaching import ATTAIN_RADIUS
from core.sim.scene import Bench
from services.dashboard.colors import case_color, cost_colors, task_color
from services.dashboard.series import relative_cost
from services.dashboard.specs import SpecMarks
from services.dashboard.views import StudyView

ROOT = "/study"
GHOST_TARGET = "/original/target"
WAYPOINT_RADIUS = 0.015
LABEL_LIFT = 0.03


@cache
def bench_pose() -> tuple[float, float]:
    """(x, top) of the sit-to-stand bench (core settles the seat first: ~2.5 s, once)."""
    from core.scenarios.standing import seated_start

    _, x, top, _ = seated_start()
    return float(x), float(top)


def theta_points(study: StudyView) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) thetas of the finished evaluations and their (N, 3) cost colours."""
    rows = [r for r in study.rollouts if r.finished and len(r.theta) == 3]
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

    def show(self, study: StudyView, selected: int | None,
             marks: SpecMarks | None = None) -> None:  # fmt: skip
        """Draw (or redraw, as rollouts arrive) the overlays of `study`; `marks`: its spec's
        fixed points and bench (`specs.spec_marks`), for a spec study."""
        s = self.scene
        for key, name in (("target", f"{ROOT}/target"), ("ghost_target", GHOST_TARGET)):
            if study.target is not None:  # the original, moved aside, keeps its own target
                self._put(key, s.add_icosphere(
                    name, ATTAIN_RADIUS, case_color(study.case), opacity=0.6,
                    position=study.target, cast_shadow=False,
                    visible=key == "target" or self._ghost_target,
                ))  # fmt: skip
        if marks is not None:
            self._show_marks(study, marks)
        bounds = study.bounds
        if study.theta_is_point and bounds is not None:
            lower, upper = np.array(bounds[0]), np.array(bounds[1])
            self._put("box", s.add_box(
                f"{ROOT}/theta_box", (60, 60, 60), tuple(upper - lower), wireframe=True,
                position=tuple((lower + upper) / 2), cast_shadow=False,
            ))  # fmt: skip
        points, colors = theta_points(study) if study.theta_is_point else ((), ())
        if len(points):
            self._put("thetas", s.add_point_cloud(
                f"{ROOT}/thetas", points, colors, point_size=0.012, point_shape="circle",
                precision="float32",
            ))  # fmt: skip
        self.select(study, selected)
        bench = None
        if study.scenario == "standing":
            x, top = bench_pose()
            bench = (x, top, Bench(x).size)
        elif marks is not None:
            bench = marks.bench
        if bench is not None and "bench" not in self._nodes:
            x, top, (sx, sy, _) = bench
            self._put("bench", s.add_box(
                f"{ROOT}/bench", (150, 110, 70), (sx, sy, top), position=(x, 0.0, top / 2),
            ))  # fmt: skip

    def _show_marks(self, study: StudyView, marks: SpecMarks) -> None:
        """The spec's fixed points: waypoints small, in their task's colour; the finish point
        a sphere of its radius in the case's colour (copied beside the original moved aside,
        as the reach target is); each labelled."""
        s = self.scene
        for k, mark in enumerate(marks.marks):
            if mark.radius is None:
                self._put(f"mark{k}", s.add_icosphere(
                    f"{ROOT}/spec/mark{k}", WAYPOINT_RADIUS, task_color(mark.task),
                    position=mark.position, cast_shadow=False,
                ))  # fmt: skip
                lift = WAYPOINT_RADIUS
            else:
                for key, name in ((f"mark{k}", f"{ROOT}/spec/mark{k}"),
                                  ("ghost_target", GHOST_TARGET)):  # fmt: skip
                    self._put(key, s.add_icosphere(
                        name, mark.radius, case_color(study.case), opacity=0.6,
                        position=mark.position, cast_shadow=False,
                        visible=key != "ghost_target" or self._ghost_target,
                    ))  # fmt: skip
                lift = mark.radius
            x, y, z = mark.position
            self._put(f"mark{k}_label", s.add_label(
                f"{ROOT}/spec/label{k}", mark.label, position=(x, y, z + lift + LABEL_LIFT),
                anchor="bottom-center",
            ))  # fmt: skip

    def show_ghost_target(self, visible: bool) -> None:
        """The original moved aside (side by side) shows its own copy of the target."""
        self._ghost_target = visible
        if "ghost_target" in self._nodes:
            self._nodes["ghost_target"].visible = visible

    def select(self, study: StudyView, index: int | None) -> None:
        """Ring the selected evaluation's theta (a 3-coordinate theta only)."""
        row = None if index is None else study.rollout(index)
        if row is None or len(row.theta) != 3 or not study.theta_is_point:
            return
        self._put("selected", self.scene.add_icosphere(
            f"{ROOT}/selected", 0.012, (20, 20, 20), wireframe=True, position=row.theta,
            cast_shadow=False,
        ))  # fmt: skip
