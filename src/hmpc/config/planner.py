"""The planner: shortest paths every interval_s and the team assignment (thesis 4.4)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from hmpc.core.schema import Duration, Length, Positive, Work, _Model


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
    shortcut: bool = Field(
        True,
        description=(
            "rollout: shorten the finished paths by string pulling (hmpc.planning.shortcut; "
            "not in the thesis: it gives up the fixed steps, and the thesis scenarios set "
            "false); on generated fields it brings rollout from 0.6 to 0.2 % mean excess over "
            "the shortest path (docs/performance.md)"
        ),
    )
    variable_last_step: bool = Field(
        False,
        description=(
            "the thesis's untested remedy for rollout 'kinks': the last step before a zone "
            "just reaches it instead of changing heading"
        ),
    )
    assignment: Literal["exhaustive", "milp", "lagrangian"] = Field(
        "exhaustive",
        description=(
            "team assignment: exhaustive enumeration (section 4.4.1; beyond 1e6 candidate "
            "assignments, assignment_large), the exact integer program, or the Lagrangian "
            "relaxation with local search (fast, approximate, its certified gap reported; "
            "not in the thesis)"
        ),
    )
    assignment_large: Literal["lagrangian", "milp"] = Field(
        "lagrangian",
        description=(
            "what exhaustive uses beyond its enumeration limit (1e6 candidate assignments, "
            "e.g. 12 UAVs / 6 emitters): lagrangian (about 0.15 s CPU at 64 UAVs / 32 "
            "emitters, within a certified 1-2 %; summary assignment_gap_max) or the exact "
            "integer program (milp, 2-30 s there)"
        ),
    )
    assignment_gap: float = Field(
        0.0,
        ge=0.0,
        description=(
            "integer-program assignment (milp, and exhaustive beyond its enumeration limit): 0 "
            "solves it exactly; > 0 first rounds its LP relaxation (plus a local search) and "
            "takes that assignment when its cost is within (1 + gap) of the LP bound, else "
            "solves exactly; changes the assignment (cost <= (1 + gap) optimum) when used; "
            "lagrangian: stop once certified within (1 + gap)"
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
    closing: Literal["turn", "none"] = Field(
        "turn",
        description=(
            "fixed-wing teams: turn plans around the gaps and concavities of the zones "
            "narrower than a turn diameter (the pockets of the narrow-passage warning, "
            "hmpc.core.closing), where the safe look-ahead would not let the UAVs fly; none "
            "plans through them as the thesis does (thesis-5.5 keeps none); no effect on "
            "idealized teams (not in the thesis)"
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
        600.0,
        description=(
            "wall-clock safety net of one heuristic or rollout call of a planner step, s (not "
            "in the thesis): when spent each pair keeps the best complete path found so far "
            "(then the fallback), and summary.json counts the step in planner_budget_hits, "
            "since its plan then depends on the machine and its load. The work budgets bind "
            "first: 600 s is 17 times what walk_work_budget takes compiled on the 2-core "
            "development machine at its slowest measured rate (35 s) and 2.3 times in numpy "
            "(numerics.kernels = numpy: 260 s); null: none"
        ),
    )
    rollout_max_evaluations: Work | None = Field(
        60000,
        description=(
            "deterministic budget of one rollout call, in base-policy evaluations (not in the "
            "thesis; then the unfinished rollouts finish along their incumbents, counted in "
            "planner_work_limit_hits): it bounds rollouts on circle zones, whose closed-form "
            "evaluations cost 0.005-0.1 ms; the built-ins need up to 10,567 in a step with "
            "variant best (defended-emitter; thesis-5.5 3,007), thesis-5.5 with variant all "
            "up to 104,193 (so it binds there); polygon fields reach walk_work_budget first; "
            "null: none"
        ),
    )
    walk_work_budget: Work | None = Field(
        100_000_000,
        description=(
            "deterministic budget of one heuristic or rollout call, in walk work units (not in "
            "the thesis): each vertex of Algorithm 4.1's lock-step walk (one step of one "
            "branch; the heuristic's and the rollout base policy's) counts once per zone "
            "circle and polygon edge, which tracks the walk's time (0.07-0.35 us a unit "
            "compiled, 0.7-2.6 us in numpy, where a rollout evaluation costs 0.005-7.5 ms). The "
            "heuristic starts no round once it is spent, the rollout no step (then as "
            "rollout_max_evaluations); the same stop on any machine. 1e8 is about 10-16 s "
            "compiled on the fields that reach it; the built-ins use under 20,000 in a step, "
            "the 64-UAV field's heuristic 1e6; null: none"
        ),
    )
