"""A scenario: a task set on the simulated robot, the decision variable theta and its bounds.

`Scenario.run(theta)` plans the task trajectories for theta, simulates the whole-body
controller at `control_rate` on 1 kHz physics (torques held between control ticks), records
the rollout every 10 ms and scores it. A fall is recorded but the rollout runs on to the time
limit, so that its costs see the tasks left unachieved. Subclasses give the setup, the
trajectories, the events (contact release) and the stop and success rules.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.control.contacts import Contact
from core.control.controller import WholeBodyController
from core.control.momentum import MomentumController
from core.control.tasks import Task
from core.robot.model import RobotModel
from core.rollout import Recorder, Rollout, costs_from_series
from core.sim.scene import TIMESTEP
from core.sim.simulator import Simulator
from core.trajectory import Trajectory

CONTROL_RATES = (1000, 500, 250, 200, 100)
DEFAULT_CONTROL_RATE = 100
"""The original ran its controller at 100 Hz; the test scenarios behave there as at 1 kHz."""
FALL_COM_ERROR = 0.10
"""A CoM this far (m) from its reference has lost balance (falls are not subtle)."""
MAX_QP_FAILURE_STREAK = 20
CONTROLLERS = ("weighted_qp", "momentum")
"""The weighted QP (`WholeBodyController`) or the seed's two-stage `MomentumController`."""


class RolloutAborted(Exception):
    """`Scenario.run` was told to stop: its caller no longer wants the result."""


@dataclass
class Setup:
    robot: RobotModel
    sim: Simulator
    controller: WholeBodyController | MomentumController
    tasks: dict[str, Task]
    q0: np.ndarray
    allowed_contacts: frozenset[str]
    """Bodies that may touch the environment; any other body touching it means a fall."""


class Scenario:
    name = "scenario"
    cost_tasks: tuple[str, ...] = ()
    visual = True
    """Keep the robot's meshes in the MuJoCo scene, for rendering. Set it to False before the
    first rollout to simulate without them (the same physics, ~50 MB less per scenario)."""

    def __init__(self, control_rate: int = DEFAULT_CONTROL_RATE, controller: str = "weighted_qp"):
        if control_rate not in CONTROL_RATES:
            raise ValueError(f"control_rate must be one of {CONTROL_RATES} Hz, got {control_rate}")
        if controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
        self.control_rate = control_rate
        self.controller = controller
        self._setup: Setup | None = None

    # To be given by subclasses ----------------------------------------------------------------
    lower: np.ndarray
    upper: np.ndarray
    theta0: np.ndarray

    def build(self) -> Setup:
        raise NotImplementedError

    def make_controller(self, robot: RobotModel, tasks: list[Task], contacts: list[Contact]):
        """The controller named by `controller`; the momentum one reads the measured support."""
        if self.controller == "momentum":
            return MomentumController(robot, tasks, contacts, support_wrench=self.measured_support)
        return WholeBodyController(robot, tasks, contacts)

    def measured_support(self) -> tuple[np.ndarray, np.ndarray]:
        """f_support, measured as the seed assumes: the external forces the simulator applies,
        in total and as a moment about the CoM."""
        setup = self.setup
        return setup.sim.applied_wrench(setup.controller.kin.com())

    def trajectories(self, theta: np.ndarray, setup: Setup) -> dict[str, Trajectory]:
        raise NotImplementedError

    def time_limit(self, trajectories: dict[str, Trajectory]) -> float:
        return 2.5 * max(tr.duration for tr in trajectories.values())

    def on_tick(self, t: float, setup: Setup) -> None:
        """Events at time t (contacts switched, forces applied)."""

    def finished(self, t: float, setup: Setup, trajectories) -> bool:
        """Success reached: the rollout stops early."""
        return False

    def balance_lost(self, t: float, setup: Setup) -> bool:
        """Fallen: the CoM far from its reference, or a body that may not touch does."""
        com = setup.tasks["com"]
        if np.linalg.norm(com.position(setup.controller.kin) - com.ref_pos) > FALL_COM_ERROR:
            return True
        return bool(setup.sim.contact_bodies() - setup.allowed_contacts)

    def summarise(self, series: dict, setup: Setup, trajectories, fell: bool) -> dict:
        return {}

    def default_budget(self, solver: str) -> int:
        return {"bo": 50, "cmaes": 100}[solver]

    # The loop ---------------------------------------------------------------------------------
    @property
    def setup(self) -> Setup:
        if self._setup is None:
            self._setup = self.build()
        return self._setup

    def check_theta(self, theta) -> np.ndarray:
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (3,) or not np.all(np.isfinite(theta)):
            raise ValueError(f"theta must be three finite numbers, got {theta.tolist()}")
        return theta

    def run(self, theta, should_stop: Callable[[], bool] | None = None) -> Rollout:
        """Simulate theta's rollout; `should_stop`, asked every control tick, aborts it
        (RolloutAborted), e.g. when a worker's lease on it was taken back."""
        theta = self.check_theta(theta)
        setup = self.setup
        sim, ctrl, robot = setup.sim, setup.controller, setup.robot
        trajectories = self.trajectories(theta, setup)
        t_limit = self.time_limit(trajectories)
        recorder = Recorder(list(self.cost_tasks))
        steps = round(1.0 / (self.control_rate * TIMESTEP))
        sim.reset(setup.q0)
        self.reset_controller(setup)
        fell, fall_time, error, stop = False, None, None, "time limit"
        failure_streak = 0
        started = time.perf_counter()
        ticks = 0
        while True:
            t = sim.time
            if should_stop is not None and should_stop():
                raise RolloutAborted(f"stopped at t={t:.3f} s")
            q, v = sim.state()
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                error = stop = f"simulation diverged at t={t:.3f} s"
                break
            self.on_tick(t, setup)
            for name, traj in trajectories.items():
                setup.tasks[name].set_reference(*traj.sample(t))
            command = ctrl.compute(q, v)
            ticks += 1
            failure_streak = 0 if command.ok else failure_streak + 1
            if recorder.due(t):
                kin = ctrl.kin
                positions = {n: setup.tasks[n].position(kin) for n in self.cost_tasks}
                references = {n: setup.tasks[n].ref_pos.copy() for n in self.cost_tasks}
                recorder.add(t, positions, references, command.tau, q)
            if self.finished(t, setup, trajectories):
                stop = "success"
                break
            if not fell and self.balance_lost(t, setup):
                fell, fall_time = True, t  # simulated on to the time limit: the costs
                # then see the tasks left unachieved, as in the original's rollouts
            if failure_streak >= MAX_QP_FAILURE_STREAK and not fell:
                # the task set is infeasible here: a failed rollout (the study's penalty).
                # After a fall the controller's fallback holds on to the time limit instead.
                error = stop = f"QP failed {failure_streak} ticks in a row at t={t:.3f} s"
                break
            if t >= t_limit:
                break
            sim.step(command.tau, steps)
        wall = time.perf_counter() - started
        series = recorder.series()
        goals = {name: trajectories[name].goal for name in self.cost_tasks}
        durations = {name: trajectories[name].duration for name in self.cost_tasks}
        cost = costs_from_series(series, goals, durations)
        t_end = float(series["t"][-1]) if len(series["t"]) else 0.0
        summary = {
            "scenario": self.name,
            "controller": self.controller,
            "theta": theta.tolist(),
            "fell": fell,
            "fall_time": fall_time,
            "t_end": t_end,
            "t_limit": t_limit,
            "qp_failures": ctrl.failures,
            "control_ticks": ticks,
            "control_rate": self.control_rate,
            "wall_s": wall,
            "rtf": t_end / wall if wall > 0 else math.inf,
            "com_final": ctrl.kin.com().tolist(),
            "stop_reason": stop,
            "error": error,
        }
        summary |= self.summarise(series, setup, trajectories, fell)
        failed = error is not None or cost is None
        return Rollout(summary=summary, series=series, cost=cost, failed=failed,
                       error=error, joint_names=robot.joint_names, events=self.events())

    def reset_controller(self, setup: Setup) -> None:
        setup.controller.reset()

    def events(self) -> dict[str, float]:
        return {}
