"""The seed's reported numbers (read off its figures; approximate), to put beside ours.

Source: `shared/reference/ORIGINAL_EXPERIMENTS.md`, "Reported results", which reads them
off the seed's Fig. 4 (reaching) and Fig. 8 (standing). Copied here so that a report needs
nothing but the database.
"""

from __future__ import annotations

# Reaching (Fig. 4): per case, (BO, CMA-ES) means of the best rollout's relative costs and
# of the evaluations to converge (the original rollout included).
REACHING = {
    "reachable": {
        "total": (0.98, 0.90), "energy": (0.96, 1.40), "goal": (0.98, 0.88),
        "tracking": (0.95, 0.87), "evaluations": (7.5, 19.7),
    },
    "possibly_reachable": {
        "total": (0.68, 0.68), "energy": (3.4, 3.5), "goal": (0.55, 0.58),
        "tracking": (0.60, 0.58), "evaluations": (11.7, 22.6),
    },
    "unreachable": {
        "total": (0.71, 0.63), "energy": (2.4, 2.55), "goal": (0.68, 0.59),
        "tracking": (0.63, 0.52), "evaluations": (9.2, 21.2),
    },
}  # fmt: skip
SOLVER_COLUMN = {"bo": 0, "cmaes": 1}

# Standing (Fig. 8): j_c in percent of the original (no support) rollout's.
STANDING_TOTAL_PERCENT = {"optimized": 16.0, "original_support": 13.0, "optimized_support": 10.5}
STANDING_HEIGHT_RATIO = 1.5
"""Without support, reaching z = 0.5 m takes over 1.5 x longer (seed section 5.2)."""
STANDING_FALL_TIME = 2.7
"""The original sit-to-stand loses balance at about 2.7 s; the optimized stands by ~5 s."""


def reaching_value(case: str, component: str, solver: str) -> float | None:
    """The seed's mean for a case, component and solver; None where it has none."""
    column = SOLVER_COLUMN.get(solver)
    values = REACHING.get(case, {}).get(component)
    return None if column is None or values is None else values[column]
