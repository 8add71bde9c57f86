"""Replay data (core's `Rollout.replay()`) turned into poses the 3-D scene can show.

A replay's `q` rows are Pinocchio configurations: base xyz, base quaternion (x, y, z, w),
then the controlled joints in `joint_names` order. The URDF also has the joints core locks
(neck, wrist pitch and yaw); they take the scenario's fixed values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

PATHS = ("com", "com_ref", "r_hand", "r_hand_ref")


@dataclass(frozen=True, eq=False)
class Frames:
    """Poses of one rollout over time: base pose and URDF joint values per sample."""

    t: np.ndarray  # (N,)
    base_position: np.ndarray  # (N, 3)
    base_wxyz: np.ndarray  # (N, 4)
    joints: np.ndarray  # (N, J), in the order of the URDF joint names given
    paths: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (N, 3)
    events: dict[str, float] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def __len__(self) -> int:
        return len(self.t)

    def index_at(self, t: float) -> int:
        """The last sample at or before time t (clamped to the recorded span)."""
        i = int(np.searchsorted(self.t, t + 1e-9, side="right")) - 1
        return min(max(i, 0), len(self.t) - 1)


def frames_from_replay(
    replay: Mapping[str, Any], urdf_joints: Sequence[str], locked: Mapping[str, float]
) -> Frames:
    """Frames of a decoded replay; `urdf_joints` is the joint order the robot view expects."""
    t = np.asarray(replay["t"], dtype=np.float64).reshape(-1)
    q = np.asarray(replay.get("q", np.zeros((0, 7))), dtype=np.float64).reshape(len(t), -1)
    names = list(replay.get("joint_names", ()))
    if q.shape[1] != 7 + len(names):
        raise ValueError(f"q has {q.shape[1]} columns, expected 7 + {len(names)} joints")
    column = {name: 7 + k for k, name in enumerate(names)}
    joints = np.zeros((len(t), len(urdf_joints)))
    for j, name in enumerate(urdf_joints):
        if name in column:
            joints[:, j] = q[:, column[name]]
        else:
            joints[:, j] = locked.get(name, 0.0)
    xyzw = q[:, 3:7]
    paths = {name: np.asarray(replay[name], dtype=np.float64).reshape(len(t), 3)
             for name in PATHS if name in replay}  # fmt: skip
    return Frames(
        t=t,
        base_position=q[:, :3].copy(),
        base_wxyz=np.column_stack([xyzw[:, 3], xyzw[:, :3]]),
        joints=joints,
        paths=paths,
        events={k: float(v) for k, v in dict(replay.get("events") or {}).items()},
    )


def segments(points: np.ndarray) -> np.ndarray:
    """A polyline (N, 3) as N-1 line segments (N-1, 2, 3), the form viser draws."""
    points = np.asarray(points, dtype=np.float32)
    if len(points) < 2:
        return np.zeros((0, 2, 3), np.float32)
    return np.stack([points[:-1], points[1:]], axis=1)
