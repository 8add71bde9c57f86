"""The compiled loop, if it can run here: imported once and checked against the libraries that
are running.

A module compiled against another MuJoCo reads the simulator's structs at the wrong offsets,
and one compiled against another Pinocchio may misread the serialized model: neither would
fail loudly. So a module whose stamp (`_rollout.built_with()`, the header versions it was
compiled with) differs from the running versions is refused like a missing one, and rollouts
run in the Python loop after one warning line that names the fix.
"""

from __future__ import annotations

import functools
import importlib
import logging
from importlib.metadata import version
from types import ModuleType

log = logging.getLogger("tcopt.native")

FIX = ("rollouts run in the Python loop (about 2x slower); to fix it, reinstall tcopt "
       "(`pip install <tcopt checkout or wheel>`, with -e for a checkout you edit), which "
       "brings back the library versions it pins and builds the loop against them")


def running_versions() -> dict[str, object]:
    """The versions of this environment, keyed and formatted as `built_with()` gives them."""
    import mujoco
    import pinocchio
    import proxsuite

    return {"pinocchio": pinocchio.__version__, "proxsuite": proxsuite.__version__,
            "mujoco": mujoco.mj_version(), "eigen": version("cmeel-eigen")}


def mismatches(built: dict, running: dict) -> list[str]:
    """'name built (running other)' for each library whose versions differ."""
    return [f"{name} {built.get(name, 'unknown')} (running {value})"
            for name, value in running.items() if built.get(name) != value]


@functools.cache
def compiled_module() -> ModuleType | None:
    """`core.native._rollout`, or None (after one warning) when it is missing or stale."""
    try:
        module = importlib.import_module("core.native._rollout")
    except ImportError as exc:
        log.warning("tcopt: the compiled rollout loop is not installed (%s); %s", exc, FIX)
        return None
    built = module.built_with() if hasattr(module, "built_with") else {}
    differ = mismatches(built, running_versions())
    if differ:
        log.warning("tcopt: the compiled rollout loop was built for %s; %s",
                    ", ".join(differ), FIX)
        return None
    return module


def available() -> bool:
    """Whether weighted-QP rollouts can run in the compiled loop here."""
    return compiled_module() is not None
