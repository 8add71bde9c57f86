import math

import numpy as np
import pytest

from core.trajectory import GRID_STEP, plan

V_MAX = A_MAX = 0.1


def rest_to_rest(distance: float, v_max: float = V_MAX, a_max: float = A_MAX) -> float:
    """Bang-bang (triangular or trapezoidal) time for one axis starting and ending at rest."""
    d = abs(distance)
    if d <= v_max**2 / a_max:
        return 2.0 * math.sqrt(d / a_max)
    return d / v_max + v_max / a_max


def polyline_bound(waypoints: np.ndarray) -> float:
    return sum(max(rest_to_rest(x) for x in seg) for seg in np.diff(waypoints, axis=0))


def straight_bound(waypoints: np.ndarray) -> float:
    return max(rest_to_rest(x) for x in waypoints[-1] - waypoints[0])


REACH_COM = np.array([[0.02, -0.07, 0.55], [0.015, -0.11, 0.51]])
STAND_COM = np.array([[-0.05, -0.09, 0.38], [0.0, -0.09, 0.37], [0.0, -0.09, 0.53]])
REVERSAL = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.02, 0.0]])
LONG_HAND = np.array([[0.25, -0.26, 0.65], [0.36, -0.23, 0.50], [0.5, 0.1, 0.9], [0.4, 0.0, 0.6]])
RANDOM = [np.random.default_rng(k).uniform(-0.15, 0.15, (2 + k % 3, 3)) for k in range(6)]
CASES = [REACH_COM, STAND_COM, REVERSAL, LONG_HAND, *RANDOM]


@pytest.fixture(params=range(len(CASES)), ids=lambda k: f"case{k}")
def planned(request):
    waypoints = CASES[request.param]
    return waypoints, plan(waypoints, V_MAX, A_MAX)


def test_limits_hold_at_every_sample(planned):
    _, traj = planned
    ts = np.random.default_rng(0).uniform(0.0, traj.duration, 2000)
    _, vel, acc = traj.sample_many(np.r_[ts, np.arange(0.0, traj.duration, GRID_STEP)])
    assert np.abs(vel).max() <= 1.02 * V_MAX
    assert np.abs(acc).max() <= 1.02 * A_MAX


def test_passes_through_every_waypoint(planned):
    waypoints, traj = planned
    pos, _, _ = traj.sample_many(np.arange(0.0, traj.duration, GRID_STEP))
    for point in waypoints:
        assert np.linalg.norm(pos - point, axis=1).min() < 1e-3


def test_duration_between_straight_and_polyline_bounds(planned):
    waypoints, traj = planned
    assert traj.duration <= polyline_bound(waypoints) * 1.005 + 0.01
    assert traj.duration >= straight_bound(waypoints) * 0.995


def test_starts_and_ends_at_rest_on_the_end_waypoints(planned):
    waypoints, traj = planned
    for t, point in [(-1.0, waypoints[0]), (0.0, waypoints[0]), (traj.duration, waypoints[-1]),
                     (traj.duration + 5.0, waypoints[-1])]:
        pos, vel, acc = traj.sample(t)
        np.testing.assert_allclose(pos, point, atol=1e-9)
        np.testing.assert_allclose(vel, 0.0, atol=1e-9)
    np.testing.assert_allclose(traj.sample(-1.0)[2], 0.0)
    np.testing.assert_allclose(traj.sample(traj.duration + 5.0)[2], 0.0)


def test_sample_many_matches_sample(planned):
    _, traj = planned
    ts = np.linspace(-0.5, traj.duration + 0.5, 301)
    many = traj.sample_many(ts)
    for k, t in enumerate(ts):
        for series, single in zip(many, traj.sample(t), strict=True):
            np.testing.assert_allclose(series[k], single, atol=1e-12)


def test_velocity_is_the_derivative_of_position():
    traj = plan(STAND_COM)
    ts = np.arange(0.0, traj.duration, GRID_STEP)
    pos, vel, acc = traj.sample_many(ts)
    np.testing.assert_allclose(np.gradient(pos, ts, axis=0), vel, atol=2e-4)
    np.testing.assert_allclose(np.cumsum(acc, axis=0)[:-1] * GRID_STEP, vel[1:], atol=2e-3)


def test_straight_line_is_exactly_time_optimal():
    traj = plan(REACH_COM)
    assert traj.duration == pytest.approx(straight_bound(REACH_COM), rel=1e-3)


def test_per_axis_limits():
    v_max, a_max = np.array([0.05, 0.1, 0.2]), np.array([0.2, 0.1, 0.05])
    traj = plan(LONG_HAND, v_max, a_max)
    _, vel, acc = traj.sample_many(np.arange(0.0, traj.duration, GRID_STEP))
    assert (np.abs(vel).max(axis=0) <= 1.02 * v_max).all()
    assert (np.abs(acc).max(axis=0) <= 1.02 * a_max).all()


def test_zero_length_path_holds_the_point():
    point = np.array([0.1, -0.2, 0.5])
    traj = plan(np.tile(point, (3, 1)))
    assert traj.duration == 0.0
    for t in (-1.0, 0.0, 2.0):
        pos, vel, acc = traj.sample(t)
        np.testing.assert_array_equal(pos, point)
        np.testing.assert_array_equal(np.r_[vel, acc], 0.0)
    pos, vel, _ = traj.sample_many(np.array([-1.0, 0.0, 3.0]))
    np.testing.assert_array_equal(pos, np.tile(point, (3, 1)))
    np.testing.assert_array_equal(vel, 0.0)


def test_repeated_waypoint_is_merged():
    with_repeat = plan(np.vstack([STAND_COM[:1], STAND_COM]))
    assert with_repeat.duration == pytest.approx(plan(STAND_COM).duration)


def test_result_is_immutable():
    traj = plan(REACH_COM)
    with pytest.raises(ValueError):
        traj.states[0, 0] = 1.0
    with pytest.raises(AttributeError):
        traj.duration = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("waypoints", "message"),
    [
        (np.zeros((1, 3)), "at least 2"),
        (np.zeros((3, 2)), "shape"),
        (np.zeros(3), "shape"),
        (np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]]), "finite"),
        (np.array([[0.0, 0.0, 0.0], [np.inf, 0.0, 0.0]]), "finite"),
    ],
)
def test_bad_waypoints_are_rejected(waypoints, message):
    with pytest.raises(ValueError, match=message):
        plan(waypoints)


@pytest.mark.parametrize("limits", [(0.0, 0.1), (0.1, -1.0), (np.nan, 0.1)])
def test_bad_limits_are_rejected(limits):
    with pytest.raises(ValueError, match="finite and positive"):
        plan(REACH_COM, *limits)
