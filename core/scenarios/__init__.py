"""Scenarios by name: `make_scenario("reaching", target=...)`, `make_scenario("standing")`."""

from __future__ import annotations

from core.scenarios.base import Scenario
from core.scenarios.reaching import Balance, Reaching, classify
from core.scenarios.standing import Standing

SCENARIOS = {"reaching": Reaching, "standing": Standing, "balance": Balance}


def make_scenario(name: str, **params) -> Scenario:
    try:
        cls = SCENARIOS[name]
    except KeyError:
        raise ValueError(f"unknown scenario {name!r}; choose one of {sorted(SCENARIOS)}") from None
    return cls(**params)


__all__ = ["SCENARIOS", "Scenario", "classify", "make_scenario"]
