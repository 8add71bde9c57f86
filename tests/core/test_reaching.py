"""Reaching while balancing, simulated: a near target is attained, a far one is not and the
robot stays up, the default control rate behaves as 1 kHz control does, and a rollout can be
told to stop."""

import numpy as np
import pytest

from core.scenarios.base import DEFAULT_CONTROL_RATE, STOP_CHECK_PERIOD, RolloutAborted
from core.scenarios.reaching import ATTAIN_RADIUS, Balance, Reaching

NEAR = (0.25, -0.22, 0.60)
FAR = (0.60, -0.40, 0.95)


def reach(target, control_rate=None):
    scenario = Reaching(target, control_rate=control_rate)
    return scenario.run(scenario.theta0)


@pytest.fixture(scope="module")
def near_rollouts():
    return {rate: reach(NEAR, rate) for rate in (DEFAULT_CONTROL_RATE, 1000)}


def test_near_target_attained_while_balanced(near_rollouts):
    rollout = near_rollouts[DEFAULT_CONTROL_RATE]
    s = rollout.summary
    assert s["attained"] and s["hand_error_final"] <= ATTAIN_RADIUS
    assert not s["fell"] and s["error"] is None
    assert s["qp_failures"] == 0
    com = rollout.series["com"]
    assert np.abs(com[:, 2] - com[0, 2]).max() < 0.03  # the CoM follows its goal, no sagging


def test_far_target_missed_without_falling():
    scenario = Reaching(FAR)
    rollout = scenario.run(scenario.theta0)
    s = rollout.summary
    assert not s["attained"] and s["hand_error_final"] > 0.1
    assert not s["fell"] and s["error"] is None
    assert s["t_end"] >= s["t_limit"] - 0.02  # ran to the time limit, standing
    # Stretching for it drives joints (torso roll, elbow, knees) to their limits: the
    # acceleration bounds keep them there.
    robot, qj = scenario.setup.robot, rollout.series["q"][:, 7:]
    assert np.all(qj >= robot.lower - 5e-3) and np.all(qj <= robot.upper + 5e-3)


def test_default_control_rate_ends_as_one_kilohertz(near_rollouts):
    """The default (100 Hz) reach ends as the 1 kHz one: this is what backs the default."""
    slow, fast = near_rollouts[DEFAULT_CONTROL_RATE], near_rollouts[1000]
    assert slow.summary["attained"] and fast.summary["attained"]
    assert abs(slow.summary["hand_error_final"] - fast.summary["hand_error_final"]) < 0.003
    assert np.linalg.norm(np.subtract(slow.summary["com_final"],
                                      fast.summary["com_final"])) < 0.005
    assert abs(slow.summary["t_end"] - fast.summary["t_end"]) < 0.1
    n = min(len(slow.series["t"]), len(fast.series["t"]))
    for task in ("r_hand", "com"):
        gap = np.linalg.norm(slow.series[task][:n] - fast.series[task][:n], axis=1)
        assert gap.max() < 0.005, task


@pytest.mark.parametrize("compiled", [False, True], ids=["python", "compiled"])
def test_a_rollout_told_to_stop_raises_instead_of_returning_a_result(compiled):
    """The Python loop asks every control tick, the compiled one every STOP_CHECK_PERIOD."""
    scenario = Balance(2.0)
    scenario.compiled = compiled
    asked = []

    def should_stop():
        asked.append(scenario.setup.sim.time)
        return len(asked) > 3

    with pytest.raises(RolloutAborted, match=r"stopped at t=\d"):
        scenario.run(scenario.theta0, should_stop)
    period = 0.01 if not compiled else STOP_CHECK_PERIOD
    assert np.diff(asked) == pytest.approx(period, abs=0.011)
    assert scenario.run(scenario.theta0, lambda: False).summary["t_end"] >= 2.0  # still usable
