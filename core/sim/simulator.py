"""MuJoCo stepping at 1 ms with torque motors, external forces and contact readings."""

from __future__ import annotations

import mujoco
import numpy as np

from core.robot.model import RobotModel
from core.sim.scene import Bench, SeatBox, build_spec
from core.sim.state_map import StateMap


class Simulator:
    def __init__(self, robot: RobotModel, bench: Bench | None = None,
                 seat_boxes: tuple[SeatBox, ...] = (), sites=None, visual: bool = True):
        self.robot = robot
        self.model = build_spec(robot, bench, seat_boxes, sites, visual).compile()
        self.data = mujoco.MjData(self.model)
        self.state_map = StateMap(robot, self.model)
        self._body_names = [self.model.body(i).name for i in range(self.model.nbody)]
        self._outside: dict[frozenset[str], np.ndarray] = {}

    @property
    def time(self) -> float:
        return float(self.data.time)

    def reset(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.state_map.to_mujoco(q, np.zeros(self.robot.nv) if v is None else v,
                                 self.data.qpos, self.data.qvel)
        mujoco.mj_forward(self.model, self.data)

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio (q, v) of the current MuJoCo state."""
        return self.state_map.to_pinocchio(self.data.qpos, self.data.qvel)

    def step(self, tau: np.ndarray, steps: int = 1) -> None:
        """Hold joint torques `tau` (Pinocchio joint order) for `steps` physics steps."""
        self.data.ctrl[:] = tau
        mujoco.mj_step(self.model, self.data, nstep=steps)

    def applied_torque(self) -> np.ndarray:
        """Torques the motors applied (after MuJoCo's clamping to the limits)."""
        return self.data.actuator_force.copy()

    def set_body_force(self, body: str, force: np.ndarray) -> None:
        """Constant world-frame force at the body's centre of mass (an external support)."""
        self.data.xfrc_applied[self.model.body(body).id, :3] = force

    def applied_wrench(self, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Total external force applied to the bodies, and its moment about `point` (world)."""
        applied = self.data.xfrc_applied
        (fx, fy, fz), (rx, ry, rz) = applied[:, :3].T, (self.data.xipos - point).T
        lever = np.array([ry @ fz - rz @ fy, rz @ fx - rx @ fz, rx @ fy - ry @ fx])
        return applied[:, :3].sum(axis=0), applied[:, 3:].sum(axis=0) + lever

    def contact_bodies(self) -> set[str]:
        """Names of robot bodies touching the environment now."""
        geoms = self.data.contact.geom[: self.data.ncon].ravel()
        bodies = np.unique(self.model.geom_bodyid[geoms])
        return {self._body_names[b] for b in bodies if b != 0}

    def outside_mask(self, bodies: frozenset[str]) -> np.ndarray:
        """Per geom: whether it belongs to a robot body that is not in `bodies`."""
        mask = self._outside.get(bodies)
        if mask is None:
            mask = self._outside[bodies] = np.array(
                [b != 0 and self._body_names[b] not in bodies for b in self.model.geom_bodyid])
        return mask

    def touches_outside(self, bodies: frozenset[str]) -> bool:
        """Whether a robot body not in `bodies` touches the environment now: what
        `contact_bodies() - bodies` tells, through one lookup of the geom mask (every tick)."""
        n = self.data.ncon
        return n > 0 and bool(self.outside_mask(bodies)[self.data.contact.geom[:n]].any())

    def site_position(self, name: str) -> np.ndarray:
        return self.data.site(name).xpos.copy()
