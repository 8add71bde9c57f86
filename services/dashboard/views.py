"""Plain snapshots of stored rows, detached from any database session."""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime
from typing import Any

from services.dashboard.specs import free_parameters, spec_bounds, theta_names

COMPONENTS = ("total", "tracking", "goal", "energy")
FINISHED = ("done", "failed")


@dataclass(frozen=True)
class Entry:
    """A line of the picker: a sweep or a study, with its state and progress."""

    kind: str  # "sweep" or "study"
    id: int
    name: str
    state: str
    done: int  # finished evaluations (study) or finished studies (sweep)
    total: int | None  # budget (study) or number of studies (sweep); None if not known yet
    created_at: datetime

    @property
    def key(self) -> str:
        return f"{self.kind} {self.id}"

    @property
    def label(self) -> str:
        total = "?" if self.total is None else self.total
        return f"{self.kind} {self.id} · {self.name} · {self.state} · {self.done}/{total}"


@dataclass(frozen=True)
class RolloutRow:
    """One evaluation of a study, without its replay data."""

    id: int
    index: int
    state: str
    theta: tuple[float, ...]
    j_c: float | None = None
    relative: dict[str, float | None] = field(default_factory=dict)
    tracking: dict[str, float] = field(default_factory=dict)
    goal: dict[str, float] = field(default_factory=dict)
    energy: float | None = None
    t_end: float | None = None
    attained: bool | None = None
    fell: bool | None = None
    error: str | None = None

    @property
    def finished(self) -> bool:
        return self.state in FINISHED


@dataclass(frozen=True)
class StudyView:
    """A study and its evaluations, as stored."""

    id: int
    name: str
    scenario: str
    solver: str
    state: str
    reason: str | None
    params: dict[str, Any]
    lower: tuple[float, ...] | None
    upper: tuple[float, ...] | None
    theta0: tuple[float, ...] | None
    budget: int | None
    best_index: int | None
    case: str | None
    sweep_id: int | None
    rollouts: tuple[RolloutRow, ...]
    cost_convention: str = "original"
    cost_weights: dict[str, float] = field(default_factory=dict)
    bo_preset: str | None = None
    owner: str = "admin"
    priority: int = 0

    @property
    def target(self) -> tuple[float, float, float] | None:
        target = self.params.get("target")
        return tuple(target) if target is not None else None

    @property
    def support(self) -> bool:
        return bool(self.params.get("support"))

    @property
    def spec(self) -> dict[str, Any] | None:
        """The stored spec of a spec study (scenario "spec"); None for a built-in."""
        spec = self.params.get("spec") if self.scenario == "spec" else None
        return spec if isinstance(spec, dict) else None

    @property
    def bounds(self) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
        """theta's box: the row's (fixed when the study started), else the spec's."""
        if self.lower is not None and self.upper is not None:
            return self.lower, self.upper
        return None if self.spec is None else spec_bounds(self.spec)

    @property
    def theta_size(self) -> int:
        """theta's length: 3 for the built-ins, up to 12 for a spec."""
        bounds = self.bounds
        if bounds is not None:
            return len(bounds[0])
        if self.theta0 is not None:
            return len(self.theta0)
        if self.spec is not None:
            return len(theta_names(self.spec))
        return len(self.rollouts[0].theta) if self.rollouts else 3

    @property
    def theta_is_point(self) -> bool:
        """Whether theta is one point in space (a built-in's waypoint, or a spec whose only
        free parameter is 3 long), drawn in the scene; any other theta (three scalars on
        different waypoints, more than three coordinates) gets parallel coordinates."""
        if self.theta_size != 3:
            return False
        if self.spec is None:
            return True
        return len(free_parameters(self.spec)) == 1

    @property
    def theta_names(self) -> tuple[str, ...]:
        """A name per theta coordinate: the spec's (`com_goal[0]`…), x y z for a built-in."""
        names = theta_names(self.spec) if self.spec is not None else ()
        if len(names) == self.theta_size:
            return names
        if self.theta_size == 3:
            return ("x", "y", "z")
        return tuple(f"theta[{k}]" for k in range(self.theta_size))

    def rollout(self, index: int) -> RolloutRow | None:
        return next((r for r in self.rollouts if r.index == index), None)


@dataclass(frozen=True)
class SweepView:
    """A sweep, one flat row per study (`services.store.sweeps.study_table`) and its summary."""

    id: int
    name: str
    scenario: str
    solvers: tuple[str, ...]
    rows: tuple[dict[str, Any], ...]
    summary: dict[str, Any]
    cost_convention: str = "original"
    cost_weights: dict[str, float] = field(default_factory=dict)
    owner: str = "admin"
    priority: int = 0

