"""iCub set-up shared by the scenarios: postures, task frames, foot contacts, default gains."""

from __future__ import annotations

import numpy as np

from core.control.contacts import Contact
from core.robot.model import RobotModel
from core.sim.scene import SOLE_CORNERS

ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_prosup",
              "wrist_pitch", "wrist_yaw")
HAND_OFFSET = (0.05, 0.0, 0.0)
"""The hand task point: 5 cm along x of `r_hand` / `l_hand`."""
FOOT_BODIES = frozenset({"l_ankle_2", "r_ankle_2"})
"""MuJoCo bodies carrying the soles (the URDF's foot links are fused into them)."""
HAND_BODIES = frozenset({"l_forearm", "r_forearm"})
"""MuJoCo bodies carrying the hands (the locked wrists fuse forearm, wrist and hand)."""


def arm_posture(values) -> dict[str, float]:
    """Both arms at the same 7 joint values (shoulder 3, elbow, wrist 3)."""
    return {f"{side}_{joint}": v for side in "lr" for joint, v in zip(ARM_JOINTS, values,
                                                                       strict=True)}


def locked_wrists(posture: dict[str, float]) -> tuple[tuple[str, float], ...]:
    """The locked joints' values taken from a posture (wrist pitch and yaw; neck at zero)."""
    return tuple(sorted((k, v) for k, v in posture.items()
                        if k.endswith(("wrist_pitch", "wrist_yaw"))))


def controlled(posture: dict[str, float], robot: RobotModel) -> np.ndarray:
    return robot.joint_vector({k: v for k, v in posture.items() if k in robot.joint_names})


def foot_contacts(robot: RobotModel) -> list[Contact]:
    return [Contact(robot, f"{side}_foot", robot.frame(f"{side}_sole"), SOLE_CORNERS, True)
            for side in "lr"]
