"""UAV motion and its control: the dynamics model and the one-step-ahead controller with the
fixed-wing look-ahead (thesis 4.5, chapter 5).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from hmpc.core.schema import Acceleration, Duration, Length, LengthOrZero, Positive, _Model


class Dynamics(_Model):
    """UAV dynamics model and its parameters."""

    model: Literal["idealized", "fixed-wing"] = Field(
        "idealized",
        description="idealized (chapter 4) or fixed-wing coordinated-turn UAV (chapter 5)",
    )
    heading_increment_deg: Positive = Field(
        5.0,
        description=(
            "idealized UAV: heading-change options are multiples of this over the full circle "
            "(thesis: 'fixed increments', not given; 5 deg as the planner's)"
        ),
    )
    allow_stop: bool = Field(True, description="idealized UAV: zero speed is an option")
    accelerations: list[Acceleration] = Field(
        default_factory=lambda: [-5.0, -2.5, -1.25, -0.625, -0.3125, 0.0, 0.3125, 0.625, 1.25,
                                 2.5, 5.0],
        min_length=1,
        description="fixed-wing: transverse-acceleration options, m/s^2 (section 5.1)",
    )
    update_interval_s: Duration = Field(
        3.0, description="fixed-wing: controller update interval T, s (section 5.2: 3)"
    )
    @model_validator(mode="after")
    def _accelerations_bounded(self) -> Dynamics:
        if self.model == "fixed-wing" and 0.0 not in self.accelerations:
            raise ValueError("accelerations: a fixed-wing UAV needs the zero-turn option 0.0")
        return self

    @field_validator("heading_increment_deg")
    @classmethod
    def _divides_circle(cls, v: float) -> float:
        if v > 180:
            raise ValueError("must be at most 180 deg")
        return v


#: Controller fields that older scenario files held under ``dynamics``.
LOOKAHEAD_FIELDS = ("lookahead", "lookahead_steps", "lookahead_accelerations", "terminal")


class Controller(_Model):
    """The one-step-ahead controller (thesis 4.5)."""

    name: Literal["hierarchical", "myopic"] = Field(
        "hierarchical", description="hierarchical (planner-guided) or myopic (H = 0, no planner)"
    )
    horizon_s: Duration = Field(2.5, description="prediction time, s (thesis: 2.5)")
    max_interval_s: Duration = Field(
        2.5,
        description=(
            "the controller runs at every measurement and at least this often (so UAVs avoid "
            "zones before any emitter is detected), s"
        ),
    )
    k_lambda: Positive = Field(
        1e-3,
        description=(
            "C_E weight per m^2 of lambda_max (thesis: not given; 1e-3 keeps C_E below C_P in "
            "transit, so planner guidance holds, while still shaping the terminal geometry)"
        ),
    )
    k_d: Positive = Field(0.001, description="C_d weight, 1/m^2 (thesis ch. 6: 0.001)")
    k_v: Positive = Field(3.6, description="C_v weight, s^2/m^2 (thesis ch. 6: 3.6)")
    p_e: float = Field(
        0.95, gt=0, lt=1,
        description=(
            "P_e of the error ellipse whose major axis summary.json reports per emitter "
            "(final_ellipse_major_axis_m; section 4.5; thesis: not given)"
        ),
    )
    min_range_m: Length = Field(
        2000.0, description="UAVs keep at least this range from estimated emitters, m"
    )
    nfz_margin_m: LengthOrZero = Field(
        10.0, description="safety buffer around no-fly zones for the controller, m"
    )
    min_range_mode: Literal["auto", "exclude", "cost"] = Field(
        "auto",
        description=(
            "exclude options inside min_range (section 4.5) or add the range cost C_R "
            "(section 5.4); auto: exclude for idealized, cost for fixed-wing UAVs"
        ),
    )
    k_r: Positive = Field(
        1e5,
        description=(
            "K_R of C_R = K_R (R_min - R)/R_min (thesis: 'sufficiently large'; 1e5 makes 10 % "
            "inside R_min cost as much as reversing course, k_v (2 v_M)^2 = 13 000)"
        ),
    )
    approximation: Literal["auto", "hold", "extrapolate"] = Field(
        "auto",
        description=(
            "other UAVs during one UAV's option evaluation: held at their current states "
            "(chapter 4) or extrapolated with zero turn and replaced by each UAV's choice in "
            "turn (Algorithm 5.2); auto: hold for idealized, Algorithm 5.2 for fixed-wing"
        ),
    )
    terminal_range_m: LengthOrZero = Field(
        0.0,
        description=(
            "inside this range of its assigned emitter's estimate a UAV drops the path cost "
            "C_P and optimizes C_E (+ C_R) alone (not in the thesis; 0: never)"
        ),
    )
    lookahead: Literal["dfs", "hard-turns", "none"] = Field(
        "dfs",
        description=(
            "fixed-wing UAVs, no-fly-zone look-ahead: Algorithm 5.1 depth-first search, its simple "
            "variant (hard left or hard right only), or none (first step only)"
        ),
    )
    lookahead_steps: int = Field(
        7, ge=1, le=12, description="N_s, updates looked ahead including the first (thesis: 7)"
    )
    lookahead_accelerations: list[Acceleration] = Field(
        default_factory=lambda: [0.0, 5.0, -5.0],
        min_length=1,
        description="Algorithm 5.1's subset of controls for steps 2..N_s, m/s^2",
    )
    terminal: Literal["loiter", "none"] = Field(
        "loiter",
        description=(
            "fixed-wing: safe terminal set of the look-ahead. loiter: a continuation counts "
            "only if it ends on a hardest-turn loiter circle clear of every zone, which makes "
            "the look-ahead recursively feasible (never entering a zone is guaranteed, "
            "docs/safety.md); none: Algorithm 5.1 as written (N_s updates of clearance only)"
        ),
    )
