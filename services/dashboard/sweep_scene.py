"""What a sweep adds to the scene: every target around the robot, coloured by its case."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import viser

from services.dashboard.colors import case_color

ROOT = "/sweep"


def target_points(rows: Sequence[dict[str, Any]], solver: str) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) targets of `solver`'s studies and (N, 3) colours of their cases (grey: open)."""
    mine = [r for r in rows if r["solver"] == solver and r["target_x"] is not None]
    points = np.array([(r["target_x"], r["target_y"], r["target_z"]) for r in mine],
                      dtype=np.float32).reshape(-1, 3)  # fmt: skip
    colors = np.array([case_color(r["case"]) for r in mine], dtype=np.uint8).reshape(-1, 3)
    return points, colors


class SweepScene:
    def __init__(self, client: viser.ClientHandle):
        self.scene = client.scene
        self._targets: viser.SceneNodeHandle | None = None

    def clear(self) -> None:
        if self._targets is not None:
            self._targets.remove()
            self._targets = None

    def show(self, rows: Sequence[dict[str, Any]], solver: str) -> None:
        self.clear()
        points, colors = target_points(rows, solver)
        if len(points):
            self._targets = self.scene.add_point_cloud(
                f"{ROOT}/targets", points, colors, point_size=0.03, point_shape="circle",
                precision="float32",
            )  # fmt: skip
