"""Pinocchio and MuJoCo models built from the one URDF agree on mass, CoM, gravity and frames."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from core.robot.model import load_robot
from core.sim.simulator import Simulator

FRAMES = {"l_sole": (0, 0, 0), "r_sole": (0, 0, 0), "r_hand": (0.05, 0, 0), "l_hand": (0.05, 0, 0)}


@pytest.fixture(scope="module")
def setup():
    robot = load_robot()
    frames = {name: robot.frame(name, offset) for name, offset in FRAMES.items()}
    ids = {name: robot.add_frame(f) for name, f in frames.items()}
    from core.sim.scene import _body_of

    sites = {name: (_body_of(robot, f.joint), f.placement) for name, f in frames.items()}
    return robot, Simulator(robot, sites=sites), ids


def random_configurations(robot, n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        qj = rng.uniform(robot.lower, robot.upper)
        base = pin.SE3(pin.rpy.rpyToMatrix(*rng.uniform(-0.5, 0.5, 3)), rng.uniform(-1, 1, 3))
        v = rng.normal(size=robot.nv)
        yield robot.configuration(base, qj), v


def test_total_mass(setup):
    robot, sim, _ = setup
    assert sim.model.body_mass.sum() == pytest.approx(robot.mass, rel=1e-9)
    assert robot.mass == pytest.approx(33.06, abs=0.01)


def test_state_round_trip(setup):
    robot, sim, _ = setup
    for q, v in random_configurations(robot, 3):
        sim.reset(q, v)
        q2, v2 = sim.state()
        np.testing.assert_allclose(q2, q, atol=1e-12)
        np.testing.assert_allclose(v2, v, atol=1e-12)


def test_com_frames_gravity_and_mass_matrix_agree(setup):
    robot, sim, ids = setup
    data = robot.model.createData()
    for q, v in random_configurations(robot, 5, seed=1):
        sim.reset(q, v)
        m, d = sim.model, sim.data
        pin.framesForwardKinematics(robot.model, data, q)
        com = pin.centerOfMass(robot.model, data, q)
        np.testing.assert_allclose(d.subtree_com[1], com, atol=1e-9)
        for name, fid in ids.items():
            np.testing.assert_allclose(d.site(name).xpos, data.oMf[fid].translation, atol=1e-9)
            np.testing.assert_allclose(d.site(name).xmat.reshape(3, 3), data.oMf[fid].rotation,
                                       atol=1e-9)
        # Gravity torques on the joints: MuJoCo's bias force at rest is Pinocchio's g(q).
        sim.reset(q)
        mujoco.mj_forward(m, d)
        g = pin.computeGeneralizedGravity(robot.model, data, q)
        np.testing.assert_allclose(d.qfrc_bias[sim.state_map.dof_index], g[6:], atol=1e-8)
        # Joint-space mass matrix with armature.
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)  # MuJoCo 4 signature: (m, d, dst)
        M = pin.crba(robot.model, data, q)
        idx = sim.state_map.dof_index
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(full[np.ix_(idx, idx)], M[6:, 6:], atol=1e-8)
