"""A robot replaying one rollout, with its CoM and hand paths and support forces.

Everything of an actor hangs under one scene frame, so the original rollout can be shown
ghosted in place or moved aside (side by side) by moving that frame alone.
"""

from __future__ import annotations

import numpy as np
import viser

from services.dashboard.frames import Frames, segments
from services.dashboard.robot import RobotView

SUPPORT_LINKS = ("l_forearm", "r_forearm")
ARROW_M_PER_N = 0.03


class PathStyle:
    """Colours of an actor's paths: actual and reference, CoM and hand."""

    def __init__(self, com, com_ref, hand, hand_ref, refs: bool = True):
        self.colors = {"com": com, "com_ref": com_ref, "r_hand": hand, "r_hand_ref": hand_ref}
        self.refs = refs


MAIN_STYLE = PathStyle((31, 119, 180), (140, 190, 230), (120, 50, 170), (200, 160, 225))
GHOST_STYLE = PathStyle((110, 110, 110), None, (150, 150, 150), None, refs=False)


class Actor:
    """One robot and its overlays under the scene frame `root` of a client."""

    def __init__(self, client: viser.ClientHandle, root: str, style: PathStyle,
                 color=None, opacity=None):  # fmt: skip
        self.client = client
        self.root = client.scene.add_frame(root, show_axes=False, visible=False)
        self.name = root
        self.style = style
        self.robot = RobotView(client, f"{root}/robot", color, opacity)
        self._t = 0.0
        self.frames: Frames | None = None
        self.support_force: np.ndarray | None = None
        self._paths: list[viser.SceneNodeHandle] = []
        self._markers = {
            key: client.scene.add_icosphere(f"{root}/{key}_now", 0.012, style.colors[key],
                                            subdivisions=2, visible=False)
            for key in ("com", "r_hand")
        }  # fmt: skip
        self._arrows: viser.SceneNodeHandle | None = None
        self._with_paths = True

    @property
    def visible(self) -> bool:
        return self.root.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self.root.visible = value and self.frames is not None

    def load(self, frames: Frames, support_force: np.ndarray | None = None,
             paths: bool = True) -> None:  # fmt: skip
        """Replace the rollout shown (with its paths, unless not `paths`); `show` poses it."""
        for handle in self._paths:
            handle.remove()
        self._paths = []
        self.frames = frames
        self.support_force = support_force
        self._with_paths = paths
        for marker in self._markers.values():
            marker.visible = False
        scene = self.client.scene
        for key, points in frames.paths.items() if paths else ():
            color = self.style.colors.get(key)
            if color is None or (key.endswith("_ref") and not self.style.refs):
                continue
            thickness = 2.0 if key.endswith("_ref") else 3.0
            self._paths.append(scene.add_line_segments(
                f"{self.name}/path_{key}", segments(points), color,
                thickness=thickness, thickness_units="screen",
            ))  # fmt: skip
        if self._arrows is not None:
            self._arrows.remove()
            self._arrows = None

    def show(self, t: float) -> int:
        """Pose the robot at time t (its last pose after its end); returns the frame index."""
        frames = self.frames
        if frames is None or len(frames) == 0:
            return 0
        self._t = t
        i = frames.index_at(t)
        links = SUPPORT_LINKS if self.support_force is not None else ()
        positions = self.robot.show(frames.base_position[i], frames.base_wxyz[i],
                                    frames.joints[i], links)  # fmt: skip
        self.robot.visible = True
        for key, marker in self._markers.items():
            if self._with_paths and key in frames.paths:
                marker.position = frames.paths[key][i]
                marker.visible = True
        if links:
            self._show_arrows(positions)
        return i

    def restyle(self, color=None, opacity=None) -> None:
        """Rebuild the robot in another colour (None: the URDF's) and opacity, same pose."""
        visible = self.robot.visible
        self.robot.remove()
        self.robot = RobotView(self.client, f"{self.name}/robot", color, opacity)
        if visible:
            self.show(self._t)

    def _show_arrows(self, positions: dict[str, np.ndarray]) -> None:
        starts = np.array([positions[link] for link in SUPPORT_LINKS])
        ends = starts + ARROW_M_PER_N * self.support_force
        points = np.stack([starts, ends], axis=1).astype(np.float32)
        if self._arrows is None:
            self._arrows = self.client.scene.add_arrows(
                f"{self.name}/support", points, (230, 60, 60),
                shaft_radius=0.006, head_radius=0.014, head_length=0.03,
            )  # fmt: skip
        else:
            self._arrows.points = points
