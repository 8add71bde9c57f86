"""The worker's scenario cache: reused per study parameters, least recently used evicted,
built without visual meshes."""

from __future__ import annotations

from services.worker import scenarios
from services.worker.scenarios import get_scenario


def test_scenarios_are_reused_and_the_least_recently_used_is_evicted(monkeypatch):
    monkeypatch.setattr(scenarios, "CAPACITY", 2)
    monkeypatch.setattr(scenarios, "_cache", type(scenarios._cache)())
    a = get_scenario("reaching", {"target": [0.3, -0.2, 0.5]})
    b = get_scenario("reaching", {"target": [0.3, -0.2, 0.6]})
    assert get_scenario("reaching", {"target": [0.3, -0.2, 0.5]}) is a  # a is now the newest
    c = get_scenario("balance", {"duration": 1.0})
    assert len(scenarios._cache) == 2
    assert get_scenario("reaching", {"target": [0.3, -0.2, 0.5]}) is a
    assert get_scenario("reaching", {"target": [0.3, -0.2, 0.6]}) is not b  # evicted, rebuilt
    assert get_scenario("balance", {"duration": 1.0}) is not c  # evicted by b's rebuild
    assert not a.visual and a.setup.sim.model.nmesh == 0
