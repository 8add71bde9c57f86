"""Reach target sets: the original 100 and seeded random ones in the original box.

`core/data/original_right_hand_targets_100.txt` is a copy of the 100 targets the seed's
experiments used (shared/reference/original_right_hand_targets_100.txt, read from the
authors' public code): one `x y z` a line, metres, left-sole frame.
"""

from __future__ import annotations

from importlib import resources

import numpy as np

RANDOM_BOX = (np.array([-0.10, -0.40, 0.0]), np.array([0.60, 0.20, 1.0]))


def original_targets() -> np.ndarray:
    text = resources.files("core.data").joinpath("original_right_hand_targets_100.txt")
    return np.loadtxt(text.open())


def random_targets(n: int, seed: int = 0) -> np.ndarray:
    if not 1 <= n <= 1000:
        raise ValueError(f"number of random targets must be in [1, 1000], got {n}")
    lower, upper = RANDOM_BOX
    return np.random.default_rng(seed).uniform(lower, upper, size=(n, 3))
