"""Energy audit: the torques a rollout applied against the least torques its configuration needs.

A generalised force `a` (nv) is balanced by the active contacts' point forces f (least torque):

    min_f ||a_j - F_j f||^2   s.t.   a_b = F_b f,   D f <= 0,      tau = a_j - F_j f

with F = J_points^T and D the linearised friction cones, both the controller's own
(core/control/contacts.py), plus FORCE_TIE ||f||^2 so that f is unique (point forces inside one
foot that add up to no wrench cost no torque). a = g(q) gives the static minimum tau_s: what
holding the configuration against gravity on the same feet takes at least. a = M qdd + h with
the controller's qdd gives tau_m, the least torque of the motion the controller chose: the
same net contact wrench as the controller's forces, distributed differently. The applied
torques' excess over the static minimum then splits exactly into

    ||tau||^2 - ||tau_s||^2 = (||tau||^2 - ||tau_m||^2)   force distribution (internal forces)
                            + (||tau_m||^2 - ||tau_s||^2)  dynamics (M qdd + h - g)

Energies are eq. 11's, per second of rollout: beta sum_t ||tau(t)||^2 / t_end over the 10 ms
samples of the costs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import proxsuite

from core.control.contacts import Contact
from core.control.kinematics import Kinematics
from core.costs import BETA
from core.robot.model import RobotModel
from core.rollout import Rollout

FORCE_TIE = 1e-8
"""Weight of ||f||^2 in the least-torque problem: it picks one f among those giving the same
torques (and moves ||tau||^2 by ~1e-9 of itself); at 1e-10 ProxSuite stalled short of
TOLERANCE on some ticks."""
TOLERANCE = 1e-8
"""ProxSuite's absolute tolerance for the least-torque problem: the balance rows hold to it
(3e-11 of iCub's weight; at 1e-9 some residuals stalled at 1.2e-9, roundoff)."""
INFEASIBILITY = 0.0
"""ProxSuite's primal/dual infeasibility thresholds, off: every problem here is feasible by
construction, and at this tolerance its test declared some feasible ones infeasible."""
BALANCE_GAP = 1e-6
"""A wrench shortfall (N, N m) above which the contacts cannot balance `a` (least_torque)."""
JOINT_GROUPS = {"legs": ("hip", "knee", "ankle"), "torso": ("torso",),
                "arms": ("shoulder", "elbow", "wrist")}
"""Joint groups by a word of the joint name."""


@dataclass(frozen=True)
class LeastTorque:
    tau: np.ndarray
    forces: np.ndarray
    unbalanced: float = 0.0
    """How far (inf-norm, N and N m) the base rows miss a_b: 0 where the contacts balance it."""


def least_torque(a: np.ndarray, base_forces: np.ndarray, joint_forces: np.ndarray,
                 friction_rows: np.ndarray, forces: np.ndarray | None = None) -> LeastTorque:
    """The least-norm joint torques balancing `a` with friction-cone point forces.

    `base_forces` (6 x nf) and `joint_forces` (nj x nf) are -F_b and -F_j, as the controller
    writes them (tau = a_j + joint_forces f, a_b + base_forces f = 0); `friction_rows` is D.
    Where no such forces exist (a static CoM a few micrometres outside the support), the base
    rows are held to the nearest wrench the contacts give, min ||a_b + base_forces f|| first,
    and `unbalanced` says by how much it misses (far from any balance, a fallen robot's q, that
    nearest wrench can leave the forces no freedom and the solve fails: RuntimeError). Given
    `forces` (a solution of the controller's, which holds its rows to its own tolerance), the
    forces redistribute theirs instead: the base rows keep their net wrench and each cone row
    is held as tight as theirs.
    """
    n_fric = friction_rows.shape[0]
    a_b, a_j = a[:6], a[6:]
    if forces is None:
        bound = np.zeros(n_fric)
        nearest = _solve(base_forces.T @ base_forces, base_forces.T @ a_b, None, None,
                         friction_rows, bound, tie=0.0)
        gap = np.abs(a_b + base_forces @ nearest).max()
        wrench = -a_b if gap <= BALANCE_GAP else base_forces @ nearest
    else:
        wrench, bound = base_forces @ forces, np.maximum(friction_rows @ forces, 0.0)
    try:
        f = _solve(joint_forces.T @ joint_forces, joint_forces.T @ a_j, base_forces, wrench,
                   friction_rows, bound)
    except RuntimeError as exc:
        missing = np.abs(a_b + wrench).max()
        raise RuntimeError(f"{exc} (the contacts miss a_b by {missing:.3g})") from None
    return LeastTorque(a_j + joint_forces @ f, f, float(np.abs(a_b + base_forces @ f).max()))


def _solve(H, g, A, b, C, u, tie: float = FORCE_TIE) -> np.ndarray:
    """argmin x'(H + tie I)x/2 + g'x  s.t.  A x = b (if A is given), C x <= u."""
    n = H.shape[0]
    qp = proxsuite.proxqp.dense.QP(n, 0 if A is None else A.shape[0], C.shape[0], False)
    qp.settings.eps_abs = TOLERANCE
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = 10_000
    qp.settings.eps_primal_inf = qp.settings.eps_dual_inf = INFEASIBILITY
    qp.settings.verbose = False
    qp.init(H + tie * np.eye(n), g, A, b, C, np.full(C.shape[0], -1e20), u)
    qp.solve()
    if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        raise RuntimeError(f"least-torque QP not solved: {qp.results.info.status}")
    return qp.results.x.copy()


class StaticMinimum:
    """tau_s(q): the least joint torques holding q still (v = 0, qdd = 0) on the contacts
    active when it is made; base_forces, joint_forces and friction_rows hold the last q's maps
    (least_torque's)."""

    def __init__(self, robot: RobotModel, contacts: list[Contact]):
        self.kin = Kinematics(robot)
        self.contacts = [c for c in contacts if c.active]
        self.nv, self.nj = robot.nv, robot.nj
        nf = sum(c.n_force for c in self.contacts)
        self.base_forces, self.joint_forces = np.zeros((6, nf)), np.zeros((self.nj, nf))
        self.friction_rows = np.zeros((sum(c.friction_rows.shape[0] for c in self.contacts), nf))
        row = col = 0
        for c in self.contacts:
            k = c.friction_rows.shape[0]
            self.friction_rows[row:row + k, col:col + c.n_force] = c.friction_rows
            row, col = row + k, col + c.n_force

    def __call__(self, q: np.ndarray) -> LeastTorque:
        kin = self.kin
        kin.update(q, np.zeros(self.nv))  # h = g(q) at rest
        col = 0
        for c in self.contacts:
            cols = slice(col, col + c.n_force)
            c.fill(kin, np.zeros((c.n_hold, self.nv)), np.zeros(c.n_hold),
                   self.base_forces[:, cols], self.joint_forces[:, cols])
            col += c.n_force
        return least_torque(kin.h, self.base_forces, self.joint_forces, self.friction_rows)


def joint_groups(joint_names) -> dict[str, np.ndarray]:
    """Indices of each of JOINT_GROUPS in `joint_names` (every joint in exactly one)."""
    groups = {name: np.array([i for i, joint in enumerate(joint_names)
                              if any(word in joint for word in words)])
              for name, words in JOINT_GROUPS.items()}
    counted = np.sort(np.concatenate(list(groups.values())))
    if not np.array_equal(counted, np.arange(len(joint_names))):
        raise ValueError(f"joints not in exactly one of {list(JOINT_GROUPS)}: {joint_names}")
    return groups


@dataclass
class Audit:
    """A rollout's torques per cost sample: `applied`, the least torque of the controller's
    motion `motion` and the static minimum `static` (each N x nj), and the forces behind them
    (N x nf): the controller's `forces`, the static minimum's `static_forces`; `unbalanced`
    (N) is how far the static minimum's balance misses (0 but where q has no static balance)."""

    rollout: Rollout
    t: np.ndarray
    applied: np.ndarray
    motion: np.ndarray
    static: np.ndarray
    forces: np.ndarray
    static_forces: np.ndarray
    unbalanced: np.ndarray
    groups: dict[str, np.ndarray]

    KINDS = ("applied", "motion", "static")

    @property
    def t_end(self) -> float:
        return float(self.t[-1] - self.t[0])

    def rate(self, tau: np.ndarray, group: str | None = None) -> float:
        """beta sum_t ||tau_group(t)||^2 / t_end: eq. 11's energy per second."""
        part = tau if group is None else tau[:, self.groups[group]]
        return BETA * float(np.sum(part**2)) / self.t_end

    def rates(self) -> dict[str, dict[str, float]]:
        """Energy per second of each kind, in total and per joint group."""
        return {kind: {"total": self.rate(getattr(self, kind))}
                | {g: self.rate(getattr(self, kind), g) for g in self.groups}
                for kind in self.KINDS}

    def excess(self) -> dict[str, float]:
        """The applied energy's excess over the static minimum (per second), split into the
        force distribution and the dynamics."""
        r = {kind: self.rate(getattr(self, kind)) for kind in self.KINDS}
        return {"excess": r["applied"] - r["static"],
                "force_distribution": r["applied"] - r["motion"],
                "dynamics": r["motion"] - r["static"]}


def audit(scenario, theta) -> Audit:
    """Run theta's rollout in the scenario's Python reference loop, which exposes every tick's
    qdd and contact forces (the compiled loop gives the same rollout to roundoff), and audit
    the ticks the costs sample."""
    setup = scenario.setup
    ctrl, sim = setup.controller, setup.sim
    nv, nj = setup.robot.nv, setup.robot.nj
    static = StaticMinimum(setup.robot, ctrl.contacts)
    ticks: list[tuple] = []
    solve = ctrl.compute

    def probed(q, v):
        nonlocal static
        command = solve(q, v)
        if not command.ok:
            raise RuntimeError(f"QP failed at t={sim.time:.3f} s: an audit needs every solution")
        kin = ctrl.kin
        motion = least_torque(kin.M @ command.qdd + kin.h, ctrl.A[:6, nv:], ctrl.C[:nj, nv:],
                              ctrl.C[nj:, nv:], command.forces)
        if static.contacts != [c for c in ctrl.contacts if c.active]:  # a contact released
            static = StaticMinimum(setup.robot, ctrl.contacts)
        rest = static(q)
        ticks.append((sim.time, command.tau, motion.tau, rest.tau, command.forces,
                      rest.forces, rest.unbalanced))
        return command

    compiled = scenario.compiled
    scenario.compiled, ctrl.compute = False, probed
    try:
        rollout = scenario.run(theta)
    finally:
        scenario.compiled = compiled
        del ctrl.compute
    t = np.array([tick[0] for tick in ticks])
    sampled = np.searchsorted(t, rollout.series["t"])
    columns = [np.array([tick[k] for tick in ticks])[sampled] for k in range(1, 7)]
    return Audit(rollout, t[sampled], *columns, joint_groups(setup.robot.joint_names))
