"""What the dashboard draws of a spec study (scenario "spec", params {"spec": {...}}), read
from the stored spec: theta's names and box, and the fixed points the tasks head to.

theta is the free parameters' coordinates in declaration order (core.scenarios.spec); its
names are a parameter's name for a 1-long one, `name[i]` otherwise, as waypoints refer to
them. The fixed points are every waypoint and the finish point that resolve without theta
(numbers, fixed parameters, the task's start), in metres in the left-sole frame; resolving a
`start` needs the task's position in the initial posture, so core builds the scenario once
per spec (about a second: the robot, the seat of a seated set-up), in a tab's job thread.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from core.scenarios.spec import REFERENCE

log = logging.getLogger(__name__)

MARK_CACHE = 32
"""Specs whose fixed points are kept (a few studies' worth; one spec is a few points)."""


def free_parameters(spec: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """(name, parameter) of the free parameters (no `value`), in declaration order."""
    return [(name, p) for name, p in (spec.get("parameters") or {}).items()
            if p.get("value") is None]  # fmt: skip


def theta_names(spec: dict[str, Any]) -> tuple[str, ...]:
    """One name per theta coordinate: `p` for a 1-long free parameter, else `p[0]`, `p[1]`…"""
    names = []
    for name, p in free_parameters(spec):
        size = len(p.get("original") or p.get("lower") or ())
        names += [name] if size == 1 else [f"{name}[{k}]" for k in range(size)]
    return tuple(names)


def spec_bounds(spec: dict[str, Any]) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    """theta's box (lower, upper) as the spec declares it; None if a free one lacks bounds."""
    free = free_parameters(spec)
    if not free or any(p.get("lower") is None or p.get("upper") is None for _, p in free):
        return None
    lower = tuple(float(v) for _, p in free for v in p["lower"])
    upper = tuple(float(v) for _, p in free for v in p["upper"])
    return lower, upper


def uses_theta(point: Any, free: set[str]) -> bool:
    """Whether a waypoint (a parameter's name or three coordinates) moves with theta."""
    items = [point] if isinstance(point, str) else list(point)
    for item in items:
        if isinstance(item, str) and (m := REFERENCE.match(item)) and m["name"] in free:
            return True
    return False


@dataclass(frozen=True)
class Mark:
    """A fixed point of a task: a waypoint, or the finish point (with its radius)."""

    task: str
    label: str
    position: tuple[float, float, float]
    radius: float | None = None  # the finish radius; None: a waypoint


@dataclass(frozen=True)
class SpecMarks:
    """What a spec puts in the scene besides the robot and theta."""

    marks: tuple[Mark, ...] = ()
    bench: tuple[float, float, tuple[float, float, float]] | None = None  # x, top, size
    problem: str | None = None  # why nothing could be resolved (a spec core refuses)


def spec_marks(spec: dict[str, Any]) -> SpecMarks:
    """The fixed points and the bench of `spec` (cached per spec)."""
    return _marks(json.dumps(spec, sort_keys=True))


@lru_cache(maxsize=MARK_CACHE)
def _marks(key: str) -> SpecMarks:
    from core.scenarios import make_scenario

    try:
        scenario = make_scenario("spec", spec=json.loads(key))
        setup = scenario.setup  # a fresh set-up: its kinematics are at the initial posture
        starts = {name: task.position(setup.controller.kin)
                  for name, task in setup.tasks.items()}  # fmt: skip
    except Exception as exc:  # a stored spec core no longer takes: draw no points
        log.warning("spec not drawn: %s", exc)
        return SpecMarks(problem=str(exc).splitlines()[0] if str(exc) else repr(exc))
    spec = scenario.spec
    free = {name for name, _ in spec.free_parameters()}
    values = scenario.values(scenario.theta0)  # the free ones are never read below
    marks: list[Mark] = []
    for task in spec.tasks:
        if task.trajectory is None:
            continue
        waypoints = task.trajectory.waypoints
        for k, point in enumerate(waypoints):
            if uses_theta(point, free):
                continue
            label = (f"{task.name} goal" if k == len(waypoints) - 1
                     else f"{task.name} waypoint {k + 1}")  # fmt: skip
            marks.append(Mark(task.name, label, _xyz(
                scenario.point(point, starts[task.name], values))))  # fmt: skip
    finish = spec.finish
    if finish is not None and not uses_theta(finish.point, free):
        at = _xyz(scenario.point(finish.point, starts[finish.task], values))
        label = f"{finish.task} finish"
        same = [m for m in marks if m.task == finish.task and _close(m.position, at)]
        if same:  # the finish is a task's waypoint (the reach target): one sphere
            marks = [m for m in marks if m not in same]
            label = f"{same[0].label} · finish"
        marks.append(Mark(finish.task, label, at, float(finish.radius)))
    bench = scenario.bench
    return SpecMarks(
        tuple(marks),
        None if bench is None else (float(bench.x), float(bench.top),
                                    tuple(float(v) for v in bench.size)),
    )  # fmt: skip


def _xyz(point) -> tuple[float, float, float]:
    x, y, z = (float(v) for v in point)
    return x, y, z


def _close(a, b, tol: float = 1e-9) -> bool:
    return all(abs(u - v) <= tol for u, v in zip(a, b, strict=True))
