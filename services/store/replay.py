"""Compression of a rollout's replay data (`Rollout.replay()` of core) for the database.

Numeric arrays go into a compressed npz as float32 (ample for drawing, half the bytes);
everything else (names, scalars, ragged lists) rides along as one JSON entry. Loading never
unpickles, so a stored blob cannot run code.
"""

from __future__ import annotations

import io
import json
from typing import Any

import numpy as np

ENCODING = "npz-f32"
_JSON_KEY = "__json__"


def _as_numeric(value: Any) -> np.ndarray | None:
    try:
        array = np.asarray(value)
    except ValueError:  # ragged
        return None
    if array.dtype.kind in "fiub" and array.ndim >= 1:
        return array.astype(np.float32) if array.dtype.kind == "f" else array
    return None


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    raise TypeError(f"replay value of type {type(value).__name__} is not JSON-able")


def encode(replay: dict[str, Any]) -> bytes:
    arrays: dict[str, np.ndarray] = {}
    other: dict[str, Any] = {}
    for key, value in replay.items():
        array = _as_numeric(value)
        if array is None:
            other[key] = value
        else:
            arrays[key] = array
    text = json.dumps(other, default=_jsonable)
    arrays[_JSON_KEY] = np.frombuffer(text.encode(), dtype=np.uint8)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def decode(data: bytes) -> dict[str, Any]:
    """The replay as JSON-able lists (numbers rounded to float32)."""
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        out: dict[str, Any] = json.loads(npz[_JSON_KEY].tobytes().decode())
        for key in npz.files:
            if key != _JSON_KEY:
                out[key] = npz[key].tolist()
    return out
