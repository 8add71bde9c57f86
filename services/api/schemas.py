"""Request and response bodies of the REST API, with the documented caps.

A request that breaks a rule gets a 422 whose `loc` names the field. Caps keep one request
from flooding the workers: at most MAX_BUDGET evaluations per study, MAX_SWEEP_TARGETS
targets per sweep, MAX_BATCH BO candidates per batch, coordinates within MAX_COORD metres.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

from core.costs import DEFAULT_CONVENTION

MAX_BUDGET = 200
MAX_SWEEP_TARGETS = 200
MAX_BATCH = 16
MAX_COORD = 5.0
MAX_PAGE = 500
MAX_OPTIONS = 20
MAX_ID = 2**31 - 1  # database integer keys
MIN_PRIORITY, MAX_PRIORITY = -100, 100
MAX_NAME = 200  # the name columns' length


def _no_nul(value: str) -> str:
    if "\x00" in value:
        raise ValueError("text must not contain NUL characters")
    return value


def _whole(value: Any) -> Any:
    """120.0 is an integer to JSON Schema: take it as 120 (the strict models refuse floats)."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


WHOLE = BeforeValidator(_whole)
"""After the bounds of an int field of a request (before them, pydantic leaves the bounds out
of the JSON schema): a JSON integer, never true/false or a string (strict mode)."""
Scenario = Literal["reaching", "standing"]
Solver = Literal["bo", "cmaes"]
Controller = Literal["weighted_qp", "momentum"]
CostConventionName = Literal["original", "paper"]
BoPreset = Literal["skopt", "original"]
StudyState = Literal["queued", "running", "done", "failed", "cancelled"]
RolloutState = Literal["queued", "running", "done", "failed", "cancelled"]
SweepState = Literal["running", "done", "cancelled"]
Weight = Annotated[float, Field(ge=0.0, le=1e6, allow_inf_nan=False)]
Coordinate = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD, allow_inf_nan=False)]
Vector3 = Annotated[list[Coordinate], Field(min_length=3, max_length=3)]
NO_NUL = "^[^\\x00]*$"
"""The NUL rule as a JSON Schema pattern (the check itself stays _no_nul, for its message)."""
Text = Annotated[str, AfterValidator(_no_nul), Field(json_schema_extra={"pattern": NO_NUL})]
Name = Annotated[Text, Field(min_length=1, max_length=MAX_NAME)]
Seed = Annotated[int, Field(ge=0, le=2**31 - 1), WHOLE]
Budget = Annotated[int, Field(ge=1, le=MAX_BUDGET), WHOLE]
BatchSize = Annotated[int, Field(ge=1, le=MAX_BATCH), WHOLE]
PRIORITY_DOC = ("Scheduling priority, higher first (default 0); the owner or the admin may "
                "change it while the work runs (PATCH).")
Priority = Annotated[int, Field(ge=MIN_PRIORITY, le=MAX_PRIORITY, description=PRIORITY_DOC), WHOLE]
OptionValue = (
    bool
    | Annotated[int, Field(ge=-(2**53), le=2**53)]
    | Annotated[float, Field(allow_inf_nan=False)]
    | Annotated[Text, Field(max_length=200)]
)
OptionKey = Annotated[Text, Field(min_length=1, max_length=64)]
RESERVED_OPTIONS = frozenset({"target", "com_goal", "support", "com_middle", "controller"})


def _unreserved(options: dict) -> dict:
    reserved = RESERVED_OPTIONS & set(options)
    if reserved:
        raise ValueError(f"{sorted(reserved)} are fields of the request, not options")
    return options


Options = Annotated[
    dict[OptionKey, OptionValue],
    Field(
        max_length=MAX_OPTIONS,
        description="Extra keyword arguments of the scenario (reaching: control_rate, v_max, "
        "a_max); checked by the scenario when the study starts, which fails with the reason. "
        f"The request's own fields ({', '.join(sorted(RESERVED_OPTIONS))}) are not options.",
        json_schema_extra={"propertyNames": {
            "minLength": 1, "maxLength": 64, "pattern": NO_NUL,
            "not": {"enum": sorted(RESERVED_OPTIONS)},
        }},
    ),
    AfterValidator(_unreserved),
]


class Strict(BaseModel):
    """A request body: no unknown fields, and no coercion (`"seed": false` or `"3"` is a 422,
    as the schema says), but for integral floats (Integer)."""

    model_config = ConfigDict(extra="forbid", strict=True)


class Bounds(Strict):
    """Box of theta (metres, left-sole frame); defaults to the scenario's own box.
    Cross-field rule: lower < upper on every axis."""

    lower: Vector3
    upper: Vector3

    @model_validator(mode="after")
    def _ordered(self) -> Bounds:
        for axis, lo, hi in zip("xyz", self.lower, self.upper, strict=True):
            if lo >= hi:
                raise ValueError(f"lower must be < upper on {axis} ({lo} >= {hi})")
        return self


class CostWeights(Strict):
    """The cost terms j_c uses and their weights; a term left out (or null) is not used.
    Cross-field rule: at least one term, and at least one weight > 0."""

    model_config = ConfigDict(json_schema_extra={"minProperties": 1})

    tracking: Weight | None = None
    goal: Weight | None = None
    energy: Weight | None = None

    @model_validator(mode="after")
    def _some_term(self) -> CostWeights:
        chosen = self.terms()
        if not chosen:
            raise ValueError("choose at least one cost term (tracking, goal, energy)")
        if not any(w > 0 for w in chosen.values()):
            raise ValueError("at least one cost term needs a positive weight")
        return self

    def terms(self) -> dict[str, float]:
        return self.model_dump(exclude_none=True)


COST_CONVENTION_DOC = (
    'How j_c combines the terms: "original" (default; the authors\' code, which produced the '
    "paper's figures: tracking and energy averaged over the rollout, the goal term a "
    'time-weighted sum) or "paper" (eq. 12: every term averaged).'
)
COST_WEIGHTS_DOC = ("The terms used and their weights (default: tracking, goal and energy, "
                    "each 1); at least one term, at least one weight > 0.")
BO_PRESET_DOC = ('BO only: "skopt" (default: scikit-optimize, 4 initial points) or "original" '
                 "(the authors' configuration; one point per batch). Cross-field rule: only "
                 'with solver "bo", and "original" only with batch_size 1 or unset.')
BATCH_SIZE_DOC = ("BO only: candidates asked per batch (default 1). Cross-field rule: above 1 "
                  'only with solver "bo" (cmaes asks a whole generation).')


def _check_preset(preset: str | None, solvers: list[str], batch_size: int | None) -> None:
    if preset is not None and "bo" not in solvers:
        raise ValueError("bo_preset applies to bo only")
    if preset == "original" and batch_size is not None and batch_size > 1:
        raise ValueError("the original bo preset asks one point at a time: batch_size 1")


class StudyCommon(Strict):
    """Fields shared by both scenarios and by sweeps."""

    solver: Solver
    name: Name | None = None
    seed: Seed = 0
    budget: Budget | None = Field(
        default=None, description="Maximum evaluations (default: the scenario's, per solver)."
    )
    bounds: Bounds | None = None
    controller: Controller = "weighted_qp"
    batch_size: BatchSize | None = Field(
        default=None, description=BATCH_SIZE_DOC
    )
    options: Options = Field(default_factory=dict)
    cost_convention: CostConventionName = Field(default=DEFAULT_CONVENTION,
                                                description=COST_CONVENTION_DOC)
    cost_weights: CostWeights | None = Field(default=None, description=COST_WEIGHTS_DOC)
    bo_preset: BoPreset | None = Field(default=None, description=BO_PRESET_DOC)
    priority: Priority = 0

    @field_validator("batch_size")
    @classmethod
    def _bo_only(cls, value, info):
        if value is not None and value > 1 and info.data.get("solver") == "cmaes":
            raise ValueError("batch_size applies to bo only (cmaes asks a whole generation)")
        return value

    @field_validator("bo_preset")
    @classmethod
    def _preset_fits(cls, value, info):
        _check_preset(value, [info.data.get("solver")], info.data.get("batch_size"))
        return value


class ReachingStudy(StudyCommon):
    scenario: Literal["reaching"]
    target: Vector3 = Field(description="Right-hand target (m, left-sole frame).")
    com_goal: Vector3 | None = Field(default=None, description="Original CoM goal waypoint.")


class StandingStudy(StudyCommon):
    scenario: Literal["standing"]
    support: bool = Field(default=False, description="External support on the forearms.")
    com_middle: Vector3 | None = Field(
        default=None, description="Original middle CoM waypoint (default: the seated CoM)."
    )


StudyCreate = Annotated[ReachingStudy | StandingStudy, Field(discriminator="scenario")]


class RandomTargets(Strict):
    random: Annotated[int, Field(ge=1, le=MAX_SWEEP_TARGETS), WHOLE]
    seed: Seed = 0


class SweepCreate(Strict):
    """One reaching study per target and solver."""

    scenario: Literal["reaching"] = "reaching"
    name: Name | None = None
    targets: (
        Literal["original"]
        | RandomTargets
        | Annotated[list[Vector3], Field(min_length=1, max_length=MAX_SWEEP_TARGETS)]
    ) = Field(description='"original" (the seed\'s 100), {"random": N, "seed": S}, or a list.')
    solvers: Annotated[
        list[Solver],
        Field(min_length=1, max_length=2, json_schema_extra={"uniqueItems": True},
              description="Each solver once; every target gets one study per solver."),
    ] = ["bo", "cmaes"]
    seed: Seed = 0
    budget: Budget | None = None
    bounds: Bounds | None = None
    controller: Controller = "weighted_qp"
    batch_size: BatchSize | None = Field(
        default=None, description=BATCH_SIZE_DOC + " Given to the sweep's bo studies only."
    )
    options: Options = Field(default_factory=dict)
    cost_convention: CostConventionName = Field(default=DEFAULT_CONVENTION,
                                                description=COST_CONVENTION_DOC)
    cost_weights: CostWeights | None = Field(default=None, description=COST_WEIGHTS_DOC)
    bo_preset: BoPreset | None = Field(default=None, description=BO_PRESET_DOC)
    priority: Priority = 0

    @field_validator("bo_preset")
    @classmethod
    def _preset_fits(cls, value, info):
        _check_preset(value, info.data.get("solvers") or [], info.data.get("batch_size"))
        return value

    @field_validator("solvers")
    @classmethod
    def _unique(cls, value: list[str]) -> list[str]:
        if len(set(value)) != len(value):
            raise ValueError("solvers repeat")
        return value


class PriorityPatch(Strict):
    """PATCH /studies/{id} and /sweeps/{id}: the new priority."""

    priority: Priority


class Page(BaseModel):
    total: int
    limit: int
    offset: int


class ProgressOut(BaseModel):
    evaluations: int
    budget: int | None
    done: int
    failed: int
    queued: int
    running: int


class Relative(BaseModel):
    total: float | None
    tracking: float | None
    goal: float | None
    energy: float | None


class BestOut(BaseModel):
    index: int
    rollout_id: int
    theta: list[float]
    j_c: float | None
    relative: Relative
    attained: bool | None
    stood: bool | None


class StudyOut(BaseModel):
    id: int
    name: str
    sweep_id: int | None
    scenario: Scenario
    solver: Solver
    params: dict[str, Any]
    solver_options: dict[str, Any]
    seed: int
    state: StudyState
    reason: str | None
    case: str | None
    progress: ProgressOut
    best: BestOut | None
    lower: list[float] | None
    upper: list[float] | None
    theta0: list[float] | None
    cost_convention: CostConventionName
    cost_weights: dict[str, float]
    owner: str = Field(description='Who submitted it: a token\'s name, or "admin".')
    priority: int
    created_at: datetime
    updated_at: datetime
    finished_at: datetime | None


class StudyPage(Page):
    items: list[StudyOut]


class RolloutOut(BaseModel):
    model_config = ConfigDict(from_attributes=True)

    id: int
    study_id: int
    index: int
    generation: int
    theta: list[float]
    state: RolloutState
    attempts: int
    lease_owner: str | None
    heartbeat_at: datetime | None
    enqueued_at: datetime | None
    started_at: datetime | None
    finished_at: datetime | None
    tracking: dict[str, float] | None
    goal: dict[str, float] | None
    energy: float | None
    t_end: float | None
    j_c: float | None
    rel_total: float | None
    rel_tracking: float | None
    rel_goal: float | None
    rel_energy: float | None
    attained: bool | None
    stood: bool | None
    fell: bool | None
    wall_s: float | None
    summary: dict[str, Any] | None
    error: str | None


class RolloutPage(Page):
    items: list[RolloutOut]


class TrajectoryOut(BaseModel):
    rollout_id: int
    encoding: str
    data: dict[str, Any]


class SweepOut(BaseModel):
    id: int
    name: str
    scenario: Scenario
    solvers: list[Solver]
    targets: dict[str, Any]
    cost_convention: CostConventionName
    cost_weights: dict[str, float]
    owner: str = Field(description='Who submitted it: a token\'s name, or "admin".')
    priority: int
    created_at: datetime
    state: SweepState
    progress: dict[str, int]
    solver_stats: dict[str, dict[str, dict[str, Any]]] = Field(
        description="Per solver and case: count, and mean/std of the best relative costs "
        "(total, tracking, goal, energy) and of the evaluations (seed Fig. 4)."
    )
    study_ids: list[int]


class Health(BaseModel):
    status: Literal["ok"]
    database: bool


class ExportRow(BaseModel):
    """One study of a sweep's export (JSON; the CSV has the same columns in this order)."""

    study_id: int
    solver: Solver
    bo_preset: BoPreset | None
    cost_convention: CostConventionName
    target_x: float | None
    target_y: float | None
    target_z: float | None
    state: StudyState
    reason: str | None
    case: str | None
    evaluations: int
    best_index: int | None
    best_theta: list[float] | None
    rel_total: float | None
    rel_tracking: float | None
    rel_goal: float | None
    rel_energy: float | None
    original_attained: bool | None
    best_attained: bool | None
