"""The planner: shortest paths every interval_s and the team assignment (thesis 4.4)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hmpc.core.schema import Duration, Length, Positive, _Model


class Planner(_Model):
    """The planner, run every interval_s (thesis 4.4)."""

    name: Literal["heuristic", "rollout", "exact"] = Field(
        "heuristic",
        description=(
            "shortest-path algorithm: heuristic (Algorithm 4.1), rollout (section 4.4.3, "
            "Algorithm 4.1 as base policy), exact (tangent visibility graph, not in the thesis)"
        ),
    )
    interval_s: Duration = Field(60.0, description="planner update interval T_P, s (thesis: 60)")
    step_m: Length = Field(
        2000.0,
        description=(
            "path step, m (thesis: 2000); the planners' paths, walks and rollouts take a step "
            "per step_m, so the memory estimate bounds it from below against the field's "
            "extent (hmpc.config.limits)"))
    heading_step_deg: Positive = Field(
        5.0, le=180.0,
        description=(
            "heading increment, deg, at most 180 (thesis: 5); the planners hold a heading "
            "option per heading_step_deg of the circle, so the memory estimate bounds it from "
            "below (hmpc.config.limits)"))
    team_size: int = Field(2, ge=1, le=3, description="UAVs per emitter (thesis: 2)")
    rollout_variant: Literal["best", "all", "assigned"] = Field(
        "best",
        description=(
            "rollout on the best heuristic path per UAV-emitter pair (the thesis's choice), on "
            "every heuristic branch, or only on the paths of the final assignment"
        ),
    )
    variable_last_step: bool = Field(
        False,
        description=(
            "the thesis's untested remedy for rollout 'kinks': the last step before a zone "
            "just reaches it instead of changing heading"
        ),
    )
    assignment: Literal["exhaustive", "milp"] = Field(
        "exhaustive",
        description="team assignment: exhaustive enumeration (section 4.4.1) or integer program",
    )
    assignment_gap: float = Field(
        0.0,
        ge=0.0,
        description=(
            "integer-program assignment (milp, and exhaustive beyond its enumeration limit): 0 "
            "solves it exactly; > 0 first rounds its LP relaxation (plus a local search) and "
            "takes that assignment when its cost is within (1 + gap) of the LP bound, else "
            "solves exactly; changes the assignment (cost <= (1 + gap) optimum) when used"
        ),
    )
    standoff: Literal["pair", "none"] = Field(
        "pair",
        description=(
            "an emitter (estimate) inside a zone, or within a fixed-wing turn radius of one: "
            "pair plans its pair to two observation points outside the zones, about 90 deg "
            "apart at the emitter (hmpc.planning.standoff; not in the thesis); none plans to "
            "the emitter itself as the thesis does (no path: the pair goes unassigned)"
        ),
    )
    fallback: Literal["exact", "none"] = Field(
        "exact",
        description=(
            "where the heuristic or rollout finds no path although UAV and emitter are outside "
            "every zone (or runs out of time_budget_s): exact takes the exact planner's path "
            "(not in the thesis; counted as planner_fallbacks in the summary), none leaves the "
            "pair without a path as the thesis does"
        ),
    )
    time_budget_s: Duration | None = Field(
        20.0,
        description=(
            "wall-clock budget of one planner step's heuristic or rollout paths, s; when spent "
            "each pair keeps the best complete path found so far (then the fallback). Not in "
            "the thesis; it binds only on pathological fields (results then depend on the "
            "machine's speed); null: no budget"
        ),
    )
    rollout_max_evaluations: int | None = Field(
        60000, ge=1,
        description=(
            "deterministic budget of one rollout step, in base-policy evaluations (not in the "
            "thesis): about 10 s on the 2-core development machine, so it binds before "
            "time_budget_s and results stay reproducible unless a machine is twice as slow; "
            "thesis-5.5 needs up to 3,007 (variant best) or 31,870 (all) in a step; null: none"
        ),
    )
