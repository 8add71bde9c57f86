"""Frames of stored rollouts, read once and shared by every tab (a stored replay never
changes: a result is written once)."""

from __future__ import annotations

import threading
from collections import OrderedDict

from services.dashboard.frames import Frames, frames_from_replay
from services.dashboard.reader import Reader
from services.dashboard.robot import joint_names, locked_positions

CAPACITY = 64


class FrameStore:
    def __init__(self, reader: Reader, capacity: int = CAPACITY):
        self.reader = reader
        self.capacity = capacity
        self._frames: OrderedDict[int, Frames] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, rollout_id: int, scenario: str, spec: dict | None = None) -> Frames | None:
        """The rollout's frames; None while it has no replay stored (`spec`: a spec study's,
        whose posture sets the joints core locks)."""
        with self._lock:
            if rollout_id in self._frames:
                self._frames.move_to_end(rollout_id)
                return self._frames[rollout_id]
        replay = self.reader.replay(rollout_id)
        if replay is None or len(replay.get("t", ())) == 0:
            return None
        frames = frames_from_replay(replay, joint_names(), locked_positions(scenario, spec))
        with self._lock:
            self._frames[rollout_id] = frames
            while len(self._frames) > self.capacity:
                self._frames.popitem(last=False)
        return frames
