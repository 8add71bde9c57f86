"""MuJoCo scene built with MjSpec from the same URDF as the Pinocchio model.

What we add to the URDF: a free joint on the pelvis, the locked joints welded at their values,
a torque motor per controlled joint, box soles whose bottom corners are the controller's 4
contact points per foot, optional seat boxes under the thighs and a bench, a floor. The URDF's
collision meshes become boxes that MuJoCo's compiler fits to them (`link_shapes`), so that every
link can touch the floor and the bench and a fallen robot lies on them; visual meshes are kept
for rendering. Robot geoms do not collide with each other: MuJoCo tests only the explicit pairs
(each robot box with the floor and the bench), not all geoms against each other.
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
COLLISION_GROUP = 3
"""The geom group of the robot's collision boxes (hidden in renders)."""
SOLE_CORNERS = np.array([[x, y, 0.0] for x in (-0.02, 0.06) for y in (-0.02, 0.02)])
"""Contact points of each foot in its sole frame (x in {-0.02, 0.06}, y in {-0.02, 0.02})."""
SOLE_THICKNESS = 0.004
CLEARANCE = 0.005
"""A link shape on a body that carries a sole or seat box stays this far (m) inside the box's
resting face (extended to a plane), so that the box alone touches while it rests flat: the
controller's contact points are on the box."""
SHAPE_SOLREF = (2 * TIMESTEP, 1.0)
"""Contact time constant and damping ratio of the link boxes: as stiff as MuJoCo advises for the
step (twice it; the default 0.02 s is meant for 2 ms steps), so that a falling link's impact
sinks ~1 mm into the floor rather than ~2 cm. The sole and seat boxes keep MuJoCo's defaults,
which every result so far ran with."""


@dataclass(frozen=True)
class Bench:
    """A fixed bar (the original: 0.05 x 0.75 x 0.025 m) whose top is at `top` metres."""

    x: float
    top: float = 0.2175
    size: tuple[float, float, float] = (0.05, 0.75, 0.025)


@dataclass(frozen=True)
class SeatBox:
    """A collision box on a link (thigh or pelvis) that rests on the bench when seated, on its
    face towards `down` (a unit vector in the link frame)."""

    link: str
    pos: tuple[float, float, float]
    half_size: tuple[float, float, float]
    down: tuple[float, float, float] = (-1.0, 0.0, 0.0)


@dataclass(frozen=True)
class LinkShape:
    """A collision box fitted to a URDF link's collision mesh, placed in the link's frame."""

    link: str
    half_size: tuple[float, float, float]
    placement: pin.SE3


def _urdf_text(floating: bool = True) -> str:
    text = urdf_path().read_text().replace("package://iCub/", f"{share_dir()}/")
    extra = '<mujoco><compiler discardvisual="false" strippath="false"/></mujoco>'
    if floating:
        extra += ('<link name="tcopt_world"/>'
                  '<joint name="floating_base" type="floating">'
                  '<parent link="tcopt_world"/><child link="root_link"/></joint>')
    return text.replace("</robot>", extra + "</robot>")


@cache
def link_shapes() -> tuple[LinkShape, ...]:
    """A box per URDF collision mesh, fitted by MuJoCo's compiler: the box of the same inertia
    as the mesh's convex hull, in the hull's principal axes (~0.93 of the hull's volume; parts
    of the mesh stick out by up to 1-4 cm, the pelvis, chest and hands most). The URDF's sole
    plates (boxes) are left out: the sole boxes replace them. One compile of the URDF with
    its meshes, about a second, once per process."""
    spec = mujoco.MjSpec.from_string(_urdf_text(floating=False))
    spec.compiler.fusestatic = False  # each link its own body: the boxes come in link frames
    for mesh in spec.meshes:
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
    for geom in list(spec.geoms):
        if geom.group != 0 or geom.type != mujoco.mjtGeom.mjGEOM_MESH:
            spec.delete(geom)
        else:
            geom.type = mujoco.mjtGeom.mjGEOM_BOX  # a mesh given: the compiler fits the box
    model = spec.compile()
    return tuple(
        LinkShape(model.body(model.geom_bodyid[g]).name, tuple(model.geom_size[g]),
                  pin.XYZQUATToSE3(np.r_[model.geom_pos[g], model.geom_quat[g][[1, 2, 3, 0]]]))
        for g in range(model.ngeom))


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
    faces = {}  # body -> the resting faces of its sole or seat boxes (see CLEARANCE)
    for side in ("l", "r"):
        body, face = _add_sole_box(spec, robot, f"{side}_sole")
        faces.setdefault(body, []).append(face)
    for box in seat_boxes:
        geom = _add_box(spec, robot, box.link, pin.SE3(np.eye(3), np.array(box.pos)),
                        box.half_size)
        down = robot.frame(box.link).placement.rotation @ np.array(box.down)
        faces.setdefault(geom.parent.name, []).append(_face(_placement(geom), box.half_size, down))
    for shape in link_shapes():
        frame = robot.frame(shape.link)
        body = _body_of(robot, frame.joint)
        placement = frame.placement * shape.placement
        for face in faces.get(body, ()):
            placement = _inside(placement, shape.half_size, face)
        geom = _add_box(spec, robot, shape.link, placement, shape.half_size,
                        name=f"{shape.link}_shape", in_body=True, rgba=(0.9, 0.4, 0.2, 0.4))
        geom.solref = SHAPE_SOLREF
    for name, (body, placement) in (sites or {}).items():
        spec.body(body).add_site(name=name, pos=placement.translation,
                                 quat=pin.Quaternion(placement.rotation).coeffs()[[3, 0, 1, 2]])
    world = spec.worldbody
    environment = [world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
                                  size=[3, 3, 0.05], contype=0, conaffinity=0,
                                  rgba=[0.8, 0.8, 0.8, 1])]
    world.add_light(pos=[0, 0, 3], dir=[0, 0, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    if bench is not None:
        sx, sy, sz = bench.size
        environment.append(world.add_geom(
            name="bench", type=mujoco.mjtGeom.mjGEOM_BOX, size=[sx / 2, sy / 2, sz / 2],
            pos=[bench.x, 0, bench.top - sz / 2], contype=0, conaffinity=0,
            rgba=[0.5, 0.3, 0.2, 1]))
        world.add_geom(name="bench_leg", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[sx / 4, sy / 2, (bench.top - sz) / 2],
                       pos=[bench.x, 0, (bench.top - sz) / 2], contype=0, conaffinity=0,
                       rgba=[0.4, 0.25, 0.15, 1])
    _add_pairs(spec, [g for g in spec.geoms if g.group == COLLISION_GROUP], environment)
    return spec


def _add_pairs(spec: mujoco.MjSpec, robot: list, environment: list) -> None:
    """Each robot box against each environment geom, with the box's friction and solref (the
    floor and bench carry MuJoCo's defaults: the sole and seat boxes' too, the link boxes'
    stiffer solref applies). Explicit pairs skip MuJoCo's broad phase, which with 40 boxes
    made a step 18 % costlier, the pairs 4-6 %."""
    for box in robot:
        for other in environment:
            pair = spec.add_pair(geomname1=other.name, geomname2=box.name)
            slide, spin, roll = box.friction
            pair.friction = [slide, slide, spin, roll, roll]
            pair.solref = box.solref


def _add_sole_box(spec: mujoco.MjSpec, robot: RobotModel, sole: str):
    """Box under the sole: bottom face spans the 4 contact points and lies in the sole plane.
    Returns its body and that face (see `_face`)."""
    lo, hi = SOLE_CORNERS.min(axis=0), SOLE_CORNERS.max(axis=0)
    center = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, SOLE_THICKNESS / 2])
    half = ((hi[0] - lo[0]) / 2, (hi[1] - lo[1]) / 2, SOLE_THICKNESS / 2)
    geom = _add_box(spec, robot, sole, pin.SE3(np.eye(3), center), half, name=f"{sole}_box")
    return geom.parent.name, _face(_placement(geom), half, -_placement(geom).rotation[:, 2])


def _add_box(spec, robot, link, placement, half_size, name=None, in_body=False,
             rgba=(0.2, 0.2, 0.9, 0.4)) -> mujoco.MjsGeom:
    """A collision box on the MuJoCo body that carries `link`, placed in the link's frame (in
    the body's if `in_body`)."""
    frame = robot.frame(link)
    if not in_body:
        placement = frame.placement * placement
    return spec.body(_body_of(robot, frame.joint)).add_geom(
        name=name or f"{link}_seat", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half_size),
        pos=placement.translation, quat=pin.Quaternion(placement.rotation).coeffs()[[3, 0, 1, 2]],
        contype=0, conaffinity=0, friction=[1.0, 0.005, 0.0001], rgba=list(rgba),
        group=COLLISION_GROUP)


def _placement(geom: mujoco.MjsGeom) -> pin.SE3:
    """A geom's placement in its body."""
    return pin.XYZQUATToSE3(np.r_[geom.pos, np.asarray(geom.quat)[[1, 2, 3, 0]]])


def _reach(placement: pin.SE3, half_size, down: np.ndarray) -> float:
    """How far a box reaches along the unit vector `down`: the largest down . p of its points."""
    return float(down @ placement.translation
                 + np.abs(placement.rotation.T @ down) @ np.array(half_size))


def _face(placement: pin.SE3, half_size, down: np.ndarray) -> tuple[np.ndarray, float]:
    """The plane of a box's face towards `down` (body frame): (down, offset), the plane
    {p : down . p = offset} with the box on its inner side."""
    return down, _reach(placement, half_size, down)


def _inside(placement: pin.SE3, half_size, face: tuple[np.ndarray, float]) -> pin.SE3:
    """The box moved against `down`, if need be, until it lies CLEARANCE inside the face's
    plane."""
    down, offset = face
    excess = _reach(placement, half_size, down) - (offset - CLEARANCE)
    if excess <= 0:
        return placement
    return pin.SE3(placement.rotation, placement.translation - excess * down)


def _body_of(robot: RobotModel, joint: str) -> str:
    """MuJoCo body moved by a Pinocchio joint: the URDF child link of that joint."""
    return "root_link" if joint == "root_joint" else _child_links()[joint]


@cache
def _child_links() -> dict[str, str]:
    root = ElementTree.parse(urdf_path()).getroot()
    return {joint.get("name"): joint.find("child").get("link") for joint in root.iter("joint")}
