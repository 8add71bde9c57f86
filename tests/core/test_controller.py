"""Whole-body controller on the real iCub model: balance, and the QP solution checked against
the dynamics, friction cones and torque limits it promises (no mocks)."""

import copy

import numpy as np
import pinocchio as pin
import pytest

from core.control.controller import (
    REG_FORCE,
    REG_QDD,
    REG_SHEAR,
    REG_TAU,
    WholeBodyController,
)
from core.control.tasks import CoMTask, FramePositionTask
from core.scenarios.reaching import Balance, Reaching

TARGET = (0.25, -0.22, 0.60)
FRICTION = 1.0 - 0.05


@pytest.fixture(scope="module")
def reaching():
    return Reaching(TARGET, control_rate=1000)


def mid_reach(scenario, ticks=150):
    """Drive the reach at 1 kHz for `ticks` ticks; return the controller's state then."""
    setup = scenario.setup
    sim, ctrl = setup.sim, setup.controller
    trajectories = scenario.trajectories(scenario.theta0, setup)
    sim.reset(setup.q0)
    scenario.reset_controller(setup)
    for _ in range(ticks):
        q, v = sim.state()
        for name, traj in trajectories.items():
            setup.tasks[name].set_reference(*traj.sample(sim.time))
        command = ctrl.compute(q, v)
        sim.step(command.tau)
    return sim.state()


def check_solution(ctrl, command, tau_max):
    """M qdd + h = S^T tau + F f, D f <= 0 per contact, |tau| <= tau_max, contacts held."""
    kin, nv = ctrl.kin, ctrl.robot.nv
    assert command.ok
    F = ctrl.force_map()
    assert F.shape == (nv, command.forces.size)
    residual = kin.M @ command.qdd + kin.h - np.r_[np.zeros(6), command.tau] - F @ command.forces
    assert np.abs(residual).max() < 1e-3
    col = 0
    for contact in ctrl.contacts:
        if not contact.active:
            continue
        f = command.forces[col:col + contact.n_force]
        assert (contact.friction_rows @ f).max() < 1e-4
        world = contact.world_forces(kin, f)
        assert world[:, 2].min() > -1e-4
        assert np.all(np.linalg.norm(world[:, :2], axis=1) <= FRICTION * world[:, 2] + 1e-4)
        col += contact.n_force
    assert np.all(np.abs(command.tau) <= tau_max + 1e-9)
    hold = ctrl.A[6:, :nv] @ command.qdd - ctrl.b[6:]
    assert np.abs(hold).max() < 1e-3


def test_balance_ten_seconds():
    summary = Balance(10.0).run(Balance(10.0).theta0).summary
    assert not summary["fell"]
    assert summary["t_end"] >= 10.0
    assert summary["qp_failures"] == 0
    assert summary["com_drift_max"] < 0.01


def test_solution_satisfies_dynamics_friction_and_limits(reaching):
    q, v = mid_reach(reaching)
    ctrl = reaching.setup.controller
    command = ctrl.compute(q, v)
    check_solution(ctrl, command, reaching.setup.robot.effort_limit)
    total = sum(f[:, 2].sum() for f in ctrl.contact_forces(command.forces).values())
    assert total == pytest.approx(reaching.setup.robot.mass * 9.81, rel=0.05)


def test_torque_limits_bind(reaching):
    """Halve the limit of the most loaded arm joint: the QP keeps the torque inside it."""
    q, v = mid_reach(reaching)
    setup = reaching.setup
    free = setup.controller.compute(q, v).tau
    arm = [i for i, name in enumerate(setup.robot.joint_names) if "shoulder" in name]
    joint = max(arm, key=lambda i: abs(free[i]))
    robot = copy.copy(setup.robot)
    robot.effort_limit = setup.robot.effort_limit.copy()
    robot.effort_limit[joint] = 0.5 * abs(free[joint])
    ctrl = WholeBodyController(robot, list(setup.tasks.values()), setup.controller.contacts)
    command = ctrl.compute(q, v)
    check_solution(ctrl, command, robot.effort_limit)
    assert abs(command.tau[joint]) == pytest.approx(robot.effort_limit[joint], rel=1e-3)


def test_contact_switched_off_has_no_forces(reaching):
    q, v = mid_reach(reaching)
    setup = reaching.setup
    contacts = [copy.copy(c) for c in setup.controller.contacts]
    ctrl = WholeBodyController(setup.robot, list(setup.tasks.values()), contacts)
    both = ctrl.compute(q, v)
    assert set(ctrl.contact_forces(both.forces)) == {"l_foot", "r_foot"}
    contacts[0].active = False
    one = ctrl.compute(q, v)
    assert one.forces.size == both.forces.size - contacts[0].n_force
    assert set(ctrl.contact_forces(one.forces)) == {"r_foot"}
    assert ctrl.A.shape[0] == 6 + contacts[1].n_hold
    check_solution(ctrl, one, setup.robot.effort_limit)


def test_stacked_costs_match_task_rows(reaching):
    """The vectorised build equals the plain sum of w ||J qdd - r||^2 over Task.rows plus the
    regularisers eps_q ||qdd||^2 + eps_f ||f_n||^2 + eps_t ||f_t||^2 + eps_tau ||tau||^2,
    tau = M_j qdd + h_j - F_j f, also when another controller shares the tasks (as a second
    controller would)."""
    q, v = mid_reach(reaching, ticks=50)
    ctrl = reaching.setup.controller
    other = WholeBodyController(ctrl.robot, ctrl.tasks, ctrl.contacts)
    other.compute(q, v)
    for task in ctrl.tasks:
        task.set_reference(task.position(ctrl.kin) + 0.01 if task.dim == 3
                           else task.position(ctrl.kin))
    ctrl.compute(q, v)
    nv, kin = ctrl.robot.nv, ctrl.kin
    F = ctrl.force_map()
    nf = F.shape[1]
    H = np.diag(np.r_[np.full(nv, REG_QDD), np.tile([REG_SHEAR, REG_SHEAR, REG_FORCE], nf // 3)])
    g = np.zeros(nv + nf)
    for task in ctrl.tasks:
        J, r = task.rows(kin)
        H[:nv, :nv] += task.weight * J.T @ J
        g[:nv] -= task.weight * J.T @ r
    torque_rows = np.hstack([kin.M[6:], -F[6:]])
    H += REG_TAU * torque_rows.T @ torque_rows
    g += REG_TAU * torque_rows.T @ kin.h[6:]
    assert np.allclose(ctrl.H, H, rtol=1e-10, atol=1e-12)
    assert np.allclose(ctrl.g, g, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("make", [
    lambda robot: CoMTask("com", 1.0, 1.0),
    lambda robot: FramePositionTask(robot, robot.frame("r_hand", (0.05, 0, 0)), 1.0, 1.0),
    lambda robot: FramePositionTask(robot, robot.frame("chest"), 1.0, 1.0, axes=(0, 1)),
], ids=["com", "hand", "chest-xy"])
def test_task_jacobian_matches_finite_differences(reaching, make):
    robot = reaching.setup.robot
    task = make(robot)
    kin = WholeBodyController(robot, [task], []).kin
    rng = np.random.default_rng(3)
    q = reaching.setup.q0.copy()
    q[7:] += rng.uniform(-0.2, 0.2, robot.nj)
    kin.update(q, np.zeros(robot.nv))
    J, _ = task.rows(kin)
    x = task.position(kin)
    eps = 1e-6
    numeric = np.zeros_like(J)
    for i in range(robot.nv):
        dv = np.zeros(robot.nv)
        dv[i] = eps
        kin.update(pin.integrate(robot.model, q, dv), np.zeros(robot.nv))
        numeric[:, i] = (task.position(kin) - x) / eps
    assert np.abs(J - numeric).max() < 1e-5
