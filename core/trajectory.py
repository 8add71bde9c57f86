"""Time-optimal task trajectories through Cartesian waypoints (seed section 4.1).

The original used Kunz & Stilman's time-optimal path following; here TOPPRA parameterises the
polyline through the waypoints under per-axis velocity and acceleration limits. The result is
tabulated on a uniform grid of at most ``GRID_STEP`` at plan time and linearly interpolated,
because the controller samples it at 1 kHz and toppra's own evaluation costs far more.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import toppra
import toppra.algorithm
import toppra.constraint

GRID_STEP = 1e-3
"""Spacing (s) of the tabulated trajectory: the controller's period."""

MIN_SEGMENT = 1e-9
"""Consecutive waypoints closer than this (m) are merged: a null segment has no direction."""


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Positions, velocities and accelerations tabulated on a uniform grid over [0, duration].

    ``states`` has one row per grid time ``k * duration / (len(states) - 1)``: position,
    velocity, acceleration (9 columns). A zero-duration trajectory has one row and holds it.
    """

    waypoints: np.ndarray
    duration: float
    states: np.ndarray

    @property
    def start(self) -> np.ndarray:
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        """The last waypoint, lambda_n of the goal cost (eq. 10)."""
        return self.waypoints[-1]

    def sample(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(pos, vel, acc) at time t; at rest on the start before 0 and on the goal after."""
        if t < 0.0:
            return self.start.copy(), np.zeros(3), np.zeros(3)
        if t >= self.duration:
            return self.goal.copy(), np.zeros(3), np.zeros(3)
        u = t * (len(self.states) - 1) / self.duration
        i = min(int(u), len(self.states) - 2)
        row = self.states[i] + (u - i) * (self.states[i + 1] - self.states[i])
        return row[:3], row[3:6], row[6:]

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Vectorised :meth:`sample`: (pos, vel, acc), each (len(ts), 3)."""
        ts = np.asarray(ts, dtype=float).reshape(-1)
        rows = np.zeros((ts.size, 9))
        rows[ts < 0.0, :3] = self.start
        rows[ts >= self.duration, :3] = self.goal
        inside = (ts >= 0.0) & (ts < self.duration)
        u = ts[inside] * (len(self.states) - 1) / self.duration
        i = np.minimum(u.astype(int), len(self.states) - 2)
        rows[inside] = self.states[i] + (u - i)[:, None] * (self.states[i + 1] - self.states[i])
        return rows[:, :3], rows[:, 3:6], rows[:, 6:]


def plan(waypoints: np.ndarray, v_max: float = 0.1, a_max: float = 0.1) -> Trajectory:
    """Time-optimal trajectory along the polyline through ``waypoints`` (n, 3), n >= 2.

    The first row is the current position. ``v_max`` and ``a_max`` bound every axis (scalars or
    per-axis (3,) arrays). Each segment is a TOPPRA rest-to-rest motion, so the duration is the
    sum over segments of the slowest axis's bang-bang time. Coincident consecutive waypoints are
    merged; if all coincide the result is a zero-duration trajectory holding the point.
    """
    points = _validated(waypoints)
    v_lim = _limit(v_max, "v_max")
    a_lim = _limit(a_max, "a_max")
    keep = np.r_[True, np.linalg.norm(np.diff(points, axis=0), axis=1) > MIN_SEGMENT]
    knots = points[keep]
    if len(knots) == 1:
        return Trajectory(points, 0.0, _frozen(np.r_[knots[0], np.zeros(6)][None, :]))
    segments = [_segment(a, b, v_lim, a_lim) for a, b in zip(knots[:-1], knots[1:], strict=True)]
    ends = np.cumsum([float(seg.path_interval[1]) for seg in segments])
    duration = float(ends[-1])
    ts = np.linspace(0.0, duration, max(2, math.ceil(duration / GRID_STEP) + 1))
    which = np.minimum(np.searchsorted(ends, ts, side="right"), len(segments) - 1)
    states = np.empty((ts.size, 9))
    for k, seg in enumerate(segments):
        rows = which == k
        local = np.clip(ts[rows] - (ends[k] - seg.path_interval[1]), 0.0, seg.path_interval[1])
        states[rows] = np.hstack([seg(local), seg(local, 1), seg(local, 2)])
    return Trajectory(points, duration, _frozen(states))


def _segment(a: np.ndarray, b: np.ndarray, v_lim: np.ndarray, a_lim: np.ndarray):
    """TOPPRA rest-to-rest parameterisation of the straight line from a to b.

    A straight line, not a spline through all waypoints: the path stays in the waypoints' convex
    hull (the theta box is a static-stability box), passes every waypoint exactly and varies
    continuously with theta, at the price of stopping at inner waypoints (the original blended
    corners with Kunz & Stilman's 0.1 m path deviation).
    """
    line = toppra.SplineInterpolator([0.0, float(np.linalg.norm(b - a))], np.vstack([a, b]))
    constraints = [
        toppra.constraint.JointVelocityConstraint(v_lim),
        toppra.constraint.JointAccelerationConstraint(a_lim),
    ]
    # Constant path acceleration between gridpoints respects the limits at the gridpoints
    # exactly (the default spline refit of the timed path overshoots them by up to ~25%).
    solver = toppra.algorithm.TOPPRA(constraints, line, parametrizer="ParametrizeConstAccel")
    timed = solver.compute_trajectory(0.0, 0.0)
    if timed is None:
        raise RuntimeError(f"TOPPRA found no parameterisation from {a.tolist()} to {b.tolist()}")
    return timed


def _validated(waypoints: np.ndarray) -> np.ndarray:
    points = np.array(waypoints, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"waypoints must be an (n, 3) array, got shape {points.shape}")
    if len(points) < 2:
        raise ValueError(f"need at least 2 waypoints (current position first), got {len(points)}")
    if not np.isfinite(points).all():
        raise ValueError(f"waypoints must be finite, got {points.tolist()}")
    return _frozen(points)


def _limit(value: float | np.ndarray, name: str) -> np.ndarray:
    limit = np.broadcast_to(np.asarray(value, dtype=float), (3,)).copy()
    if not (np.isfinite(limit).all() and (limit > 0).all()):
        raise ValueError(f"{name} must be finite and positive, got {value}")
    return limit


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array
