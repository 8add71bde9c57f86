"""Scenarios built once per worker process and reused by every rollout of their study.

Building one (robot model, simulator, controller) costs ~0.1 s, a rollout ~0.5-1.5 s, so a
worker keeps the most recently used ones; the key is the study's scenario name and params.
Workers never render: their scenes leave out the visual meshes (~50 MB each).
"""

from __future__ import annotations

import json
from collections import OrderedDict
from typing import Any

from core.scenarios import Scenario, make_scenario

CAPACITY = 128
"""Enough for the studies a sweep has in flight to stay warm (~2.4 MB each without meshes)."""

_cache: OrderedDict[str, Scenario] = OrderedDict()


def get_scenario(name: str, params: dict[str, Any]) -> Scenario:
    key = json.dumps([name, params], sort_keys=True)
    scenario = _cache.get(key)
    if scenario is None:
        scenario = make_scenario(name, **params)
        scenario.visual = False
        _cache[key] = scenario
        while len(_cache) > CAPACITY:
            _cache.popitem(last=False)
    _cache.move_to_end(key)
    return scenario
