"""The iCub model: one URDF from `icub-models` gives the Pinocchio model used by the controller.

The simulator (`core.sim.scene`) builds its MuJoCo model from the same URDF text, so both share
the robot's kinematics, masses and inertias. The neck and the wrist pitch/yaw are locked at the
scenario's posture (the original controlled 25 joints: torso 3, each arm 5, each leg 6).
"""

from __future__ import annotations

import pathlib
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache

import icub_models
import numpy as np
import pinocchio as pin

MODEL_NAME = "iCubGazeboV2_5"
LOCKED_JOINTS = (
    "neck_pitch", "neck_roll", "neck_yaw",
    "l_wrist_pitch", "l_wrist_yaw", "r_wrist_pitch", "r_wrist_yaw",
)
PLACEHOLDER_EFFORT = 1000.0
"""URDF efforts above this are placeholders (the model carries 50000 N m on arms and torso)."""
DEFAULT_EFFORT = 24.0
"""Torque limit where the URDF has none that is realistic (the original clamped at 24 N m)."""
ARMATURE = 0.01
"""Rotor inertia (kg m^2) given to both models; it keeps the light joints well conditioned."""


@cache
def urdf_path() -> pathlib.Path:
    return pathlib.Path(str(icub_models.get_model_file(MODEL_NAME)))


def share_dir() -> pathlib.Path:
    """The folder that `package://iCub/` mesh URIs point to."""
    return urdf_path().parents[2]


@dataclass(frozen=True)
class Frame:
    """A point attached to a joint's body: its parent joint and placement in that body."""

    name: str
    joint: str
    placement: pin.SE3


class RobotModel:
    """Pinocchio free-flyer model of iCub with some joints locked, and its joint tables.

    Joint tables (`joint_names`, limits, damping) follow Pinocchio's ordering of the actuated
    joints, which is the ordering of every joint vector in tcopt.
    """

    def __init__(self, locked: Mapping[str, float] | None = None):
        locked = {name: 0.0 for name in LOCKED_JOINTS} | dict(locked or {})
        full = pin.buildModelFromUrdf(str(urdf_path()), pin.JointModelFreeFlyer())
        q_ref = pin.neutral(full)
        for name, value in locked.items():
            q_ref[full.joints[full.getJointId(name)].idx_q] = value
        lock_ids = [full.getJointId(name) for name in locked]
        self.locked = locked
        self.model: pin.Model = pin.buildReducedModel(full, lock_ids, q_ref)
        m = self.model
        self.joint_names: tuple[str, ...] = tuple(m.names[i] for i in range(2, m.njoints))
        self.nq, self.nv, self.nj = m.nq, m.nv, m.nv - 6
        effort = np.array(m.effortLimit[6:])
        self.effort_limit = np.where(effort > PLACEHOLDER_EFFORT, DEFAULT_EFFORT, effort)
        self.lower = np.array(m.lowerPositionLimit[7:])
        self.upper = np.array(m.upperPositionLimit[7:])
        self.velocity_limit = np.array(m.velocityLimit[6:])
        self.damping = np.array(m.damping[6:])
        m.armature[6:] = ARMATURE
        self.mass = float(pin.computeTotalMass(m))

    def joint_index(self, name: str) -> int:
        """Index of an actuated joint in the joint vectors."""
        return self.joint_names.index(name)

    def joint_vector(self, values: Mapping[str, float]) -> np.ndarray:
        """Joint vector with the given joints set and every other joint at zero."""
        qj = np.zeros(self.nj)
        for name, value in values.items():
            qj[self.joint_index(name)] = value
        return qj

    def frame(self, link: str, offset=(0.0, 0.0, 0.0)) -> Frame:
        """A point `offset` (in the link's frame) on a URDF link, as its parent joint sees it."""
        f = self.model.frames[self.model.getFrameId(link)]
        placement = f.placement * pin.SE3(np.eye(3), np.asarray(offset, float))
        return Frame(f"{link}+{tuple(offset)}", self.model.names[f.parentJoint], placement)

    def add_frame(self, frame: Frame) -> int:
        """Register `frame` in the Pinocchio model (idempotent) and return its id."""
        if self.model.existFrame(frame.name):
            return self.model.getFrameId(frame.name)
        joint_id = self.model.getJointId(frame.joint)
        parent = self.model.frames[self.model.getFrameId(frame.joint)]
        return self.model.addFrame(
            pin.Frame(frame.name, joint_id, self.model.getFrameId(parent.name), frame.placement,
                      pin.FrameType.OP_FRAME))

    def configuration(self, base: pin.SE3, qj: np.ndarray) -> np.ndarray:
        """Pinocchio configuration from a base placement and a joint vector."""
        return np.concatenate([pin.SE3ToXYZQUAT(base), qj])

    def standing_on_left_sole(self, qj: np.ndarray, heading_link: str = "root_link") -> np.ndarray:
        """Configuration whose left sole sits at the world origin, flat, facing +x.

        Heading comes from `heading_link` (the pelvis: its own x axis points backward, so
        forward is its -x projected on the floor), since the feet may be turned out.
        """
        data = self.model.createData()
        q = self.configuration(pin.SE3.Identity(), qj)
        pin.framesForwardKinematics(self.model, data, q)
        sole = data.oMf[self.model.getFrameId("l_sole")]
        forward = -data.oMf[self.model.getFrameId(heading_link)].rotation[:, 0]
        forward = forward - forward.dot(sole.rotation[:, 2]) * sole.rotation[:, 2]
        forward /= np.linalg.norm(forward)
        up = sole.rotation[:, 2]
        world_in_base = pin.SE3(np.column_stack([forward, np.cross(up, forward), up]),
                                sole.translation)
        return self.configuration(world_in_base.inverse(), qj)


@cache
def load_robot(locked: tuple[tuple[str, float], ...] = ()) -> RobotModel:
    """Cached RobotModel; `locked` as sorted (name, value) pairs so it can be a cache key."""
    return RobotModel(dict(locked))
