"""Task compatibility cost of one rollout (seed section 4.2, eq. 9-13).

Every term is a plain sum over the samples of a rollout, as in the seed, not an integral: the
absolute values scale with the sampling rate, the relative costs (eq. 13) do not, provided the
rollout and its original are sampled at the same period (``SAMPLE_PERIOD`` by default).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

SAMPLE_PERIOD = 0.01
"""Period (s) at which a rollout samples the series for the costs (the original's 10 ms)."""

BETA = 1e-4
"""Energy weight beta of eq. 11."""


@dataclass(frozen=True, eq=False)
class TaskTrace:
    """One task's sampled position ``x`` and reference ``x_ref`` (N, 3), its last waypoint
    ``goal`` (lambda_n) and its trajectory duration d_Lambda (s)."""

    name: str
    x: np.ndarray
    x_ref: np.ndarray
    goal: np.ndarray
    duration: float


@dataclass(frozen=True)
class CostBreakdown:
    """The components of eq. 12: per-task tracking and goal costs, the energy cost, t_end."""

    tracking: dict[str, float]
    goal: dict[str, float]
    energy: float
    t_end: float

    @property
    def total(self) -> float:
        """j_c = [j_e + sum_i (j_t^i + j_g^i)] / t_end (eq. 12)."""
        tasks = sum(self.tracking.values()) + sum(self.goal.values())
        return (self.energy + tasks) / self.t_end

    def to_dict(self) -> dict:
        """JSON-able form; ``total`` is included for readers and ignored by :meth:`from_dict`."""
        return {
            "tracking": dict(self.tracking),
            "goal": dict(self.goal),
            "energy": self.energy,
            "t_end": self.t_end,
            "total": self.total,
        }

    @classmethod
    def from_dict(cls, data: Mapping) -> CostBreakdown:
        return cls(
            tracking={k: float(v) for k, v in data["tracking"].items()},
            goal={k: float(v) for k, v in data["goal"].items()},
            energy=float(data["energy"]),
            t_end=float(data["t_end"]),
        )


def tracking_cost(x: np.ndarray, x_ref: np.ndarray) -> float:
    """j_t = sum_t ||x(t) - x_ref(t)||^2 (eq. 9)."""
    return float(np.sum((np.asarray(x) - np.asarray(x_ref)) ** 2))


def goal_cost(t: np.ndarray, x: np.ndarray, goal: np.ndarray, duration: float) -> float:
    """j_g = sum_t (t / d_Lambda) ||x(t) - lambda_n||^2 (eq. 10).

    A trajectory shorter than one sample period (d_Lambda = 0 when the task starts on its goal)
    counts as lasting one period: the weight t / max(d_Lambda, period) stays finite and is
    continuous as d_Lambda shrinks to 0, where t / d_Lambda would divide by zero.
    """
    t = np.asarray(t, dtype=float)
    weight = t / max(duration, t[1] - t[0])
    return float(np.sum(weight * np.sum((np.asarray(x) - goal) ** 2, axis=1)))


def energy_cost(tau: np.ndarray, beta: float = BETA) -> float:
    """j_e = beta * sum_t ||tau(t)||^2 (eq. 11)."""
    return beta * float(np.sum(np.asarray(tau) ** 2))


def compatibility_cost(
    t: np.ndarray, traces: Sequence[TaskTrace], tau: np.ndarray, beta: float = BETA
) -> CostBreakdown:
    """Costs of one rollout from series sampled at the times ``t`` (uniform, from 0).

    t_end is the last sample time; ``tau`` (N, n_joints) holds the applied torques.
    """
    t = _checked_times(t)
    names = [trace.name for trace in traces]
    if len(set(names)) != len(names):
        raise ValueError(f"task names must be unique, got {names}")
    tau = np.asarray(tau, dtype=float)
    if tau.ndim != 2 or len(tau) != len(t):
        raise ValueError(f"tau must be ({len(t)}, n_joints), got shape {tau.shape}")
    for trace in traces:
        _check_trace(trace, len(t))
    return CostBreakdown(
        tracking={tr.name: tracking_cost(tr.x, tr.x_ref) for tr in traces},
        goal={tr.name: goal_cost(t, tr.x, tr.goal, tr.duration) for tr in traces},
        energy=energy_cost(tau, beta),
        t_end=float(t[-1]),
    )


def relative_costs(cost: CostBreakdown, original: CostBreakdown) -> dict[str, float]:
    """Time-averaged components divided by the original rollout's (eq. 13 for ``total``).

    Tracking and goal are summed over tasks. A component that is zero in the original gives
    1.0 if it is zero here too and inf otherwise.
    """

    def averaged(c: CostBreakdown) -> dict[str, float]:
        return {
            "total": c.total,
            "tracking": sum(c.tracking.values()) / c.t_end,
            "goal": sum(c.goal.values()) / c.t_end,
            "energy": c.energy / c.t_end,
        }

    new, ref = averaged(cost), averaged(original)
    return {key: _ratio(new[key], ref[key]) for key in new}


def _ratio(value: float, reference: float) -> float:
    if reference == 0.0:
        return 1.0 if value == 0.0 else float("inf")
    return value / reference


def _checked_times(t: np.ndarray) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError(f"t must hold at least 2 sample times, got shape {t.shape}")
    steps = np.diff(t)
    if t[0] != 0.0 or steps[0] <= 0.0 or not np.allclose(steps, steps[0], rtol=1e-6, atol=0.0):
        raise ValueError("t must be uniformly spaced sample times starting at 0")
    return t


def _check_trace(trace: TaskTrace, n: int) -> None:
    for label, series in (("x", trace.x), ("x_ref", trace.x_ref)):
        if np.shape(series) != (n, 3):
            raise ValueError(f"{trace.name}.{label} must be ({n}, 3), got {np.shape(series)}")
    if np.shape(trace.goal) != (3,):
        raise ValueError(f"{trace.name}.goal must be (3,), got {np.shape(trace.goal)}")
    if not (np.isfinite(trace.duration) and trace.duration >= 0.0):
        raise ValueError(f"{trace.name}.duration must be finite and >= 0, got {trace.duration}")
