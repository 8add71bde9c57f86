"""MuJoCo scene built with MjSpec from the same URDF as the Pinocchio model.

What we add to the URDF: a free joint on the pelvis, the locked joints welded at their values,
a torque motor per controlled joint, box soles whose bottom corners are the controller's 4
contact points per foot, optional seat boxes under the thighs and a bench, a floor. The URDF's
own collision meshes are dropped (visual meshes are kept for rendering), and robot geoms do not
collide with each other: contype/conaffinity bits let them touch only the environment.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from xml.etree import ElementTree

import mujoco
import numpy as np
import pinocchio as pin

from core.robot.model import ARMATURE, RobotModel, share_dir, urdf_path

TIMESTEP = 0.001
ROBOT_BITS, WORLD_BITS = 2, 1
SOLE_CORNERS = np.array([[x, y, 0.0] for x in (-0.02, 0.06) for y in (-0.02, 0.02)])
"""Contact points of each foot in its sole frame (x in {-0.02, 0.06}, y in {-0.02, 0.02})."""
SOLE_THICKNESS = 0.004


@dataclass(frozen=True)
class Bench:
    """A fixed bar (the original: 0.05 x 0.75 x 0.025 m) whose top is at `top` metres."""

    x: float
    top: float = 0.2175
    size: tuple[float, float, float] = (0.05, 0.75, 0.025)


@dataclass(frozen=True)
class SeatBox:
    """A collision box on a link (thigh or pelvis) that rests on the bench when seated."""

    link: str
    pos: tuple[float, float, float]
    half_size: tuple[float, float, float]


def _urdf_text() -> str:
    text = urdf_path().read_text().replace("package://iCub/", f"{share_dir()}/")
    extra = (
        '<mujoco><compiler discardvisual="false" strippath="false"/></mujoco>'
        '<link name="tcopt_world"/>'
        '<joint name="floating_base" type="floating">'
        '<parent link="tcopt_world"/><child link="root_link"/></joint>'
    )
    return text.replace("</robot>", extra + "</robot>")


def _joint_axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_axisAngle2Quat(quat, axis, angle)
    return quat


def build_spec(robot: RobotModel, bench: Bench | None = None,
               seat_boxes: tuple[SeatBox, ...] = (), sites: dict[str, tuple[str, pin.SE3]] = None,
               visual: bool = True) -> mujoco.MjSpec:
    """The scene's MjSpec. `sites`: name -> (body, placement in body) for frames we track.
    visual=False drops the visual meshes (~50 MB compiled), which never touch the dynamics."""
    spec = mujoco.MjSpec.from_string(_urdf_text())
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for geom in list(spec.geoms):
        if geom.group == 0 or not visual:  # URDF collision meshes: replaced by our shapes
            spec.delete(geom)
        else:
            geom.contype, geom.conaffinity = 0, 0
    if not visual:
        for mesh in list(spec.meshes):
            spec.delete(mesh)
    for name, value in robot.locked.items():
        joint = spec.joint(name)
        body = joint.parent
        rotation = _joint_axis_rotation(np.array(joint.axis), value)
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, np.array(body.quat), rotation)
        body.quat = quat
        spec.delete(joint)
    for name, limit, damping in zip(robot.joint_names, robot.effort_limit, robot.damping,
                                    strict=True):
        joint = spec.joint(name)
        joint.armature = ARMATURE
        joint.damping = np.r_[damping, np.zeros(len(joint.damping) - 1)]  # linear term only
        actuator = spec.add_actuator(name=name, target=name,
                                     trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_motor()
        actuator.ctrllimited = True
        actuator.ctrlrange = [-limit, limit]
    for side in ("l", "r"):
        _add_sole_box(spec, robot, f"{side}_sole")
    for box in seat_boxes:
        _add_box(spec, robot, box.link, pin.SE3(np.eye(3), np.array(box.pos)), box.half_size)
    for name, (body, placement) in (sites or {}).items():
        spec.body(body).add_site(name=name, pos=placement.translation,
                                 quat=pin.Quaternion(placement.rotation).coeffs()[[3, 0, 1, 2]])
    world = spec.worldbody
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.05],
                   contype=WORLD_BITS, conaffinity=ROBOT_BITS, rgba=[0.8, 0.8, 0.8, 1])
    world.add_light(pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    if bench is not None:
        sx, sy, sz = bench.size
        world.add_geom(name="bench", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[sx / 2, sy / 2, sz / 2], pos=[bench.x, 0, bench.top - sz / 2],
                       contype=WORLD_BITS, conaffinity=ROBOT_BITS, rgba=[0.5, 0.3, 0.2, 1])
        world.add_geom(name="bench_leg", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[sx / 4, sy / 2, (bench.top - sz) / 2],
                       pos=[bench.x, 0, (bench.top - sz) / 2], contype=0, conaffinity=0,
                       rgba=[0.4, 0.25, 0.15, 1])
    return spec


def _add_sole_box(spec: mujoco.MjSpec, robot: RobotModel, sole: str) -> None:
    """Box under the sole: bottom face spans the 4 contact points and lies in the sole plane."""
    lo, hi = SOLE_CORNERS.min(axis=0), SOLE_CORNERS.max(axis=0)
    center = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, SOLE_THICKNESS / 2])
    half = ((hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, SOLE_THICKNESS / 2)
    _add_box(spec, robot, sole, pin.SE3(np.eye(3), center), half, name=f"{sole}_box")


def _add_box(spec, robot, link, placement_in_link, half_size, name=None) -> None:
    frame = robot.frame(link)
    placement = frame.placement * placement_in_link
    spec.body(_body_of(robot, frame.joint)).add_geom(
        name=name or f"{link}_seat", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half_size),
        pos=placement.translation, quat=pin.Quaternion(placement.rotation).coeffs()[[3, 0, 1, 2]],
        contype=ROBOT_BITS, conaffinity=WORLD_BITS, friction=[1.0, 0.005, 0.0001],
        rgba=[0.2, 0.2, 0.9, 0.4], group=3)


def _body_of(robot: RobotModel, joint: str) -> str:
    """MuJoCo body moved by a Pinocchio joint: the URDF child link of that joint."""
    return "root_link" if joint == "root_joint" else _child_links()[joint]


@cache
def _child_links() -> dict[str, str]:
    root = ElementTree.parse(urdf_path()).getroot()
    return {joint.get("name"): joint.find("child").get("link") for joint in root.iter("joint")}
