"""Small helpers for the markdown of the reports."""

from __future__ import annotations

import platform
from datetime import UTC, datetime
from importlib import metadata

VERSIONED = ("tcopt", "mujoco", "pin", "proxsuite", "toppra", "cma", "scikit-optimize",
             "celery", "sqlalchemy", "matplotlib")  # fmt: skip


def table(headers: list[str], rows: list[list]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def num(value, digits: int = 2) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def mean_std(cell: dict, digits: int = 2) -> str:
    if cell["mean"] is None:
        return "-"
    return f"{cell['mean']:.{digits}f} ± {cell['std']:.{digits}f}"


def duration(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    minutes, s = divmod(round(seconds), 60)
    return f"{minutes} min {s:02d} s" if minutes else f"{s} s"


def versions() -> str:
    """Python and the packages a run depends on, as one line."""
    found = []
    for name in VERSIONED:
        try:
            found.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            continue
    return f"Python {platform.python_version()}; " + ", ".join(found)


def generated_line(command: str) -> str:
    stamp = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    return f"Generated {stamp} from the database alone by `{command}`.  \nSoftware: {versions()}."
