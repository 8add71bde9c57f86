"""The iCub of `icub-models` in a client's scene, through viser's URDF helper.

The URDF (with its meshes) is loaded once per process; `package://iCub/` mesh URIs resolve
to `core.robot.model.share_dir()`. Each `RobotView` puts one robot under its own base frame,
which the recorded floating-base pose moves; the joints core locks take the scenario's values.
"""

from __future__ import annotations

import threading
from functools import cache
from pathlib import Path

import numpy as np
import trimesh
import viser
import yourdfpy
from viser.extras import ViserUrdf

from core.robot.model import LOCKED_JOINTS, share_dir, urdf_path
from core.scenarios.icub import locked_wrists
from core.scenarios.reaching import Reaching
from core.scenarios.standing import seated_posture

PACKAGE = "package://iCub/"
KEEP_FACES = 0.12
"""Share of mesh triangles kept: the model has 273k, too many for software WebGL in a tab."""

# ViserUrdf.update_cfg poses the shared yourdfpy model, then reads transforms from it: one
# robot at a time.
_URDF_LOCK = threading.Lock()


def resolve_mesh(fname: str) -> str:
    """yourdfpy's filename handler: `package://iCub/...` to a file under the share folder."""
    if fname.startswith(PACKAGE):
        return str(share_dir() / fname.removeprefix(PACKAGE))
    return str(Path(urdf_path()).parent / fname)


@cache
def load_urdf() -> yourdfpy.URDF:
    """The robot with its visual meshes, simplified (about 3 s, once per process)."""
    urdf = yourdfpy.URDF.load(
        str(urdf_path()),
        filename_handler=resolve_mesh,
        build_collision_scene_graph=False,
        load_collision_meshes=False,
    )
    geometry = urdf.scene.geometry
    for name, mesh in geometry.items():
        geometry[name] = simplified(mesh)
    return urdf


def simplified(mesh: trimesh.Trimesh, keep: float = KEEP_FACES) -> trimesh.Trimesh:
    """The mesh with about `keep` of its triangles, in its main colour."""
    if len(mesh.faces) < 1000:
        return mesh
    color = mesh.visual.main_color
    small = mesh.simplify_quadric_decimation(percent=1.0 - keep)
    small.visual.face_colors = color
    return small


def joint_names() -> tuple[str, ...]:
    """The URDF's moving joints, in the order `RobotView.show` takes their values."""
    return tuple(load_urdf().actuated_joint_names)


def locked_positions(scenario: str, spec: dict | None = None) -> dict[str, float]:
    """Values of the joints core locks, for the posture of `scenario` (a spec study: its
    spec's posture, and the joints it locks, as core.scenarios.from_spec does)."""
    if spec is not None:
        robot = spec.get("robot") or {}
        posture = dict(robot.get("posture") or {})
    else:
        posture = seated_posture() if scenario == "standing" else Reaching.posture()
    values = {name: 0.0 for name in LOCKED_JOINTS}
    values.update(dict(locked_wrists(posture)))
    if spec is not None:
        values.update({k: float(v) for k, v in (robot.get("locked") or {}).items()})
    return values


class RobotView:
    """One robot in a client's scene; hidden until it is first posed."""

    def __init__(
        self,
        client: viser.ClientHandle,
        name: str,
        color: tuple[int, int, int] | None = None,
        opacity: float | None = None,
    ):
        self.base = client.scene.add_frame(name, show_axes=False, visible=False)
        override = None if color is None else tuple(c / 255 for c in color)
        if override is not None and opacity is not None:
            override = (*override, opacity)
        with _URDF_LOCK:
            self.urdf = ViserUrdf(client, load_urdf(), root_node_name=name,
                                  mesh_color_override=override)  # fmt: skip

    @property
    def visible(self) -> bool:
        return self.base.visible

    @visible.setter
    def visible(self, value: bool) -> None:
        self.base.visible = value

    def show(self, position: np.ndarray, wxyz: np.ndarray, joints: np.ndarray,
             links: tuple[str, ...] = ()) -> dict[str, np.ndarray]:  # fmt: skip
        """Pose the robot; returns the positions of `links` (in the parent frame's axes)."""
        with _URDF_LOCK:
            self.urdf.update_cfg(joints)
            poses = {link: load_urdf().get_transform(link) for link in links}
        self.base.position = position
        self.base.wxyz = wxyz
        rotation = viser.transforms.SO3(np.asarray(wxyz, dtype=float))
        return {link: rotation.apply(T[:3, 3]) + position for link, T in poses.items()}

    def remove(self) -> None:
        self.urdf.remove()
        self.base.remove()
