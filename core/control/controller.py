"""Weighted whole-body QP over x = (qdd, f), torques rebuilt from the dynamics (TSID's layout).

    min  sum_i w_i ||J_i qdd + Jdot_i v - a_des_i||^2 + eps_q ||qdd||^2 + eps_f ||f||^2
    s.t. M_b qdd + h_b = F_b f                       floating-base dynamics (6 rows)
         J_c qdd + Jdot_c v = -k v_c                 contacts held (6 per foot, 3 per point)
         -tau_max <= M_j qdd + h_j - F_j f <= tau_max torque limits
         D f <= 0                                    linearised friction cones
         qdd_min <= qdd_j <= qdd_max                 joint position/velocity limits (box)
    tau = M_j qdd + h_j - F_j f,  F = J_points^T (generalised force of the point forces)

ProxSuite's dense solver is allocated once per active contact set, updated in place every tick
and warm-started from the previous solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import proxsuite

from core.control.contacts import Contact
from core.control.kinematics import Kinematics
from core.control.tasks import Task
from core.robot.model import RobotModel

INF = 1e20
REG_QDD, REG_FORCE = 1e-7, 1e-9
LIMIT_HORIZON = 0.05
"""Look-ahead (s) over which joint position and velocity limits bound the acceleration."""
SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED


@dataclass
class Command:
    tau: np.ndarray
    ok: bool
    qdd: np.ndarray
    forces: np.ndarray


class WholeBodyController:
    """Stacks tasks and contacts into one QP, solves it, returns joint torques."""

    def __init__(self, robot: RobotModel, tasks: list[Task], contacts: list[Contact],
                 eps_abs: float = 1e-5, max_iter: int = 200):
        self.robot = robot
        self.tasks = tasks
        self.contacts = contacts
        self.kin = Kinematics(robot)
        self.eps_abs, self.max_iter = eps_abs, max_iter
        nv = robot.nv
        rows = sum(t.dim for t in tasks)
        self._task_J = np.zeros((rows, nv))
        self._task_r = np.zeros(rows)
        self._sqrt_w = np.concatenate([np.full(t.dim, np.sqrt(t.weight)) for t in tasks])
        self._slices = np.cumsum([0] + [t.dim for t in tasks])
        self._layout: tuple[bool, ...] | None = None
        self.last_tau = np.zeros(robot.nj)
        self.failures = 0

    # Layout ----------------------------------------------------------------------------------
    def _allocate(self) -> None:
        """(Re)allocate the QP for the current active contact set."""
        robot, nv, nj = self.robot, self.robot.nv, self.robot.nj
        active = [c for c in self.contacts if c.active]
        self._active = active
        nf = sum(c.n_force for c in active)
        n_hold = sum(c.n_hold for c in active)
        n_fric = sum(c.friction_rows.shape[0] for c in active)
        n = nv + nf
        self._nf = nf
        self.H = np.zeros((n, n))
        self.H[nv:, nv:] = REG_FORCE * np.eye(nf)
        self.g = np.zeros(n)
        self.A = np.zeros((6 + n_hold, n))
        self.b = np.zeros(6 + n_hold)
        self.C = np.zeros((nj + n_fric, n))
        self.l = np.full(nj + n_fric, -INF)
        self.u = np.zeros(nj + n_fric)
        self.F = np.zeros((nv, nf))
        r, col = nj, nv
        for c in active:
            k = c.friction_rows.shape[0]
            self.C[r:r + k, col:col + c.n_force] = c.friction_rows
            r, col = r + k, col + c.n_force
        self.l_box = np.full(n, -INF)
        self.u_box = np.full(n, INF)
        self.qp = proxsuite.proxqp.dense.QP(n, self.A.shape[0], self.C.shape[0], True)
        self.qp.settings.eps_abs = self.eps_abs
        self.qp.settings.max_iter = self.max_iter
        self.qp.settings.verbose = False
        self._initialised = False
        self._layout = tuple(c.active for c in self.contacts)
        self._tau_max = robot.effort_limit

    def reset(self) -> None:
        """Forget the previous rollout: counters, held torque and the solver's warm start."""
        self.failures = 0
        self.last_tau = np.zeros(self.robot.nj)
        self._layout = None

    # Tick ------------------------------------------------------------------------------------
    def compute(self, q: np.ndarray, v: np.ndarray) -> Command:
        """Torques for state (q, v); on a failed solve, the previous torques (and ok=False)."""
        self.update(q, v)
        self.build()
        return self.solve()

    # The three stages of a tick, public so that bench/control_tick.py can time each.
    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Rigid-body terms for (q, v); the QP is reallocated if the active contacts changed."""
        if self._layout != tuple(c.active for c in self.contacts):
            self._allocate()
        self.kin.update(q, v)

    def build(self) -> None:
        """Write the QP matrices for the current tick in place."""
        kin, nv, nj = self.kin, self.robot.nv, self.robot.nj
        M, h = kin.M, kin.h
        for task, s, e in zip(self.tasks, self._slices[:-1], self._slices[1:], strict=True):
            J, r = task.rows(kin)
            self._task_J[s:e] = J
            self._task_r[s:e] = r
        weighted_J = self._task_J * self._sqrt_w[:, None]
        weighted_r = self._task_r * self._sqrt_w
        H_qq = weighted_J.T @ weighted_J
        H_qq.flat[:: nv + 1] += REG_QDD
        self.H[:nv, :nv] = H_qq
        self.g[:nv] = -(weighted_J.T @ weighted_r)
        # Contacts: hold equalities and the generalised force map F.
        row, col = 6, 0
        for c in self._active:
            J, rhs = c.hold_rows(kin)
            self.A[row:row + c.n_hold, :nv] = J
            self.b[row:row + c.n_hold] = rhs
            self.F[:, col:col + c.n_force] = c.force_map(J)
            row, col = row + c.n_hold, col + c.n_force
        self.A[:6, :nv] = M[:6]
        self.A[:6, nv:] = -self.F[:6]
        self.b[:6] = -h[:6]
        self.C[:nj, :nv] = M[6:]
        self.C[:nj, nv:] = -self.F[6:]
        self.l[:nj] = -self._tau_max - h[6:]
        self.u[:nj] = self._tau_max - h[6:]
        self.l_box[6:nv], self.u_box[6:nv] = self._acceleration_bounds(kin.q[7:], kin.v[6:])

    def _acceleration_bounds(self, qj: np.ndarray, vj: np.ndarray):
        """qdd bounds keeping q and qd within limits over LIMIT_HORIZON (never empty)."""
        T, robot = LIMIT_HORIZON, self.robot
        lo = np.maximum(2 * (robot.lower - qj - vj * T) / T**2, (-robot.velocity_limit - vj) / T)
        hi = np.minimum(2 * (robot.upper - qj - vj * T) / T**2, (robot.velocity_limit - vj) / T)
        return np.minimum(lo, hi), np.maximum(lo, hi)

    def solve(self) -> Command:
        """Solve the QP built for this tick and rebuild the torques."""
        qp, nv, nj = self.qp, self.robot.nv, self.robot.nj
        if not self._initialised:
            qp.init(self.H, self.g, self.A, self.b, self.C, self.l, self.u, self.l_box, self.u_box)
            self._initialised = True
        else:
            qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            qp.update(self.H, self.g, self.A, self.b, self.C, self.l, self.u, self.l_box,
                      self.u_box)
        qp.solve()
        x = qp.results.x
        if qp.results.info.status != SOLVED or not np.all(np.isfinite(x)):
            self.failures += 1
            self._initialised = False  # cold start next tick
            return Command(self.last_tau.copy(), False, np.zeros(nv), np.zeros(self._nf))
        qdd, f = x[:nv], x[nv:]
        tau = self.C[:nj] @ x + self.kin.h[6:]
        np.clip(tau, -self._tau_max, self._tau_max, out=tau)
        self.last_tau = tau
        return Command(tau.copy(), True, qdd.copy(), f.copy())

    def contact_forces(self, forces: np.ndarray) -> dict[str, np.ndarray]:
        """Split a solution's force vector into world-frame point forces per active contact."""
        out, col = {}, 0
        for c in self._active:
            out[c.name] = c.world_forces(self.kin, forces[col:col + c.n_force])
            col += c.n_force
        return out
