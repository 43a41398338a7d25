"""Speed options of a run (``[numerics]``): the backend, and what each of its parts changes.

``backend`` is the one switch: ``"compiled"`` runs the hot loops compiled by numba with the
incremental crossings, the look-ahead's manoeuvre table and closed-form UAV positions;
``"reference"`` runs the first implementation, the oracle of the tests.  The four parts
(``kernels``, ``crossings``, ``lookahead_table``, ``uav_positions``) were separate switches
before (issue 13); a file may still set one to override its backend's choice, and a file
written before ``backend`` existed means what it meant then (:meth:`Numerics._older_file`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from pydantic import (
    Field,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    model_serializer,
    model_validator,
)

from hmpc.core.schema import _keep_all, _Model

Backend = Literal["compiled", "reference"]


@dataclass(frozen=True)
class BackendParts:
    """The four parts of a backend, resolved (:attr:`Numerics.parts`)."""

    kernels: Literal["numpy", "numba"]
    crossings: Literal["all", "incremental"]
    lookahead_table: bool
    uav_positions: Literal["advance", "closed-form"]


#: Each backend's parts.
BACKENDS: dict[str, BackendParts] = {
    "compiled": BackendParts("numba", "incremental", True, "closed-form"),
    "reference": BackendParts("numpy", "all", False, "advance"),
}
#: The four parts, as fields of ``[numerics]`` (None: the backend's).
PARTS: tuple[str, ...] = ("kernels", "crossings", "lookahead_table", "uav_positions")


class Numerics(_Model):
    """Speed options that change results, if at all, only by floating-point rounding or by a
    measured approximation (issues 13 and 29, docs/performance.md).

    ``backend`` chooses all four parts at once (:data:`BACKENDS`); a part set here overrides
    its backend's choice (None: the backend's).  The parts resolved are :attr:`parts`.  A
    dump leaves out the parts that are None.
    """

    backend: Backend = Field(
        "compiled",
        description=(
            "compiled: the hot loops compiled by numba (kernels = 'numba'), crossings = "
            "'incremental', lookahead_table = true and uav_positions = 'closed-form'; "
            "reference: the first implementation (numpy, 'all', false, 'advance'), kept for "
            "validation and as the tests' oracle.  The two give the same decisions up to "
            "floating-point rounding, which the closed loop may amplify "
            "(tests/data/digests-differences.json: the largest differences measured on "
            "every built-in).  The first compiled run of a machine compiles the kernels it "
            "uses (cached on disk; `make run` compiles them at set-up)"
        ),
    )

    @model_validator(mode="before")
    @classmethod
    def _older_file(cls, data: Any) -> Any:
        """A table that sets any of the four parts and no ``backend`` was written before
        ``backend`` existed, when every part left out was the reference's: it keeps that
        meaning (``backend = "reference"``, its parts as given).
        """
        if isinstance(data, dict) and "backend" not in data and any(
                data.get(k) is not None for k in PARTS):
            return {"backend": "reference", **data}
        return data

    @property
    def parts(self) -> BackendParts:
        """The four parts: each one set here, else the backend's."""
        base = BACKENDS[self.backend]
        return BackendParts(*(getattr(base, k) if getattr(self, k) is None else getattr(self, k)
                              for k in PARTS))

    @model_serializer(mode="wrap")
    def _without_unset_parts(self, handler: SerializerFunctionWrapHandler,
                             info: SerializationInfo) -> Any:
        out = handler(self)
        if isinstance(out, dict) and not _keep_all(info):
            for k in PARTS:
                if out.get(k, 0) is None:
                    del out[k]
        return out

    lookahead_table: bool | None = Field(
        None,
        description=(
            "part of backend (compiled: true; reference: false). Fixed-wing look-ahead: "
            "prove 'straight, then hardest turn' continuations from a "
            "manoeuvre table flown once per speed and rotated/translated to each state, "
            "tested with 1e-6 m extra clearance (the exact search decides what it does not "
            "prove); admissibility differs from the reference only for an arc within 1e-6 m "
            "of an inflated zone, and never admits what the reference rejects"
        ),
    )
    crossings: Literal["all", "incremental"] | None = Field(
        None,
        description=(
            "part of backend (compiled: incremental; reference: all). Beam crossings of the "
            "event loop. all: whenever one (emitter, UAV) pair's "
            "crossing has passed, every pair is solved again from the current time (the "
            "reference); incremental: only the passed pairs are solved again, and the same "
            "solver call also finds the following crossing of every other pair, used when "
            "that one passes (both valid until the next controller tick changes the motion). "
            "Same crossings to about 1e-10 s (solver rounding and tolerance), so runs differ "
            "only by rounding that the closed loop may amplify; fewer solver calls"
        ),
    )
    uav_positions: Literal["advance", "closed-form"] | None = Field(
        None,
        description=(
            "part of backend (compiled: closed-form; reference: advance). UAV positions in "
            "the event loop. advance: every UAV is advanced to every "
            "event's time, chaining the motion event to event (the reference); closed-form: "
            "the state at the last motion change (a controller tick or a delayed command "
            "taking effect) is kept and a position is evaluated from it and the elapsed time "
            "(dynamics.motion, the arc of eq. (5.1) or the straight line), only for the "
            "detecting UAV at a detection and for all UAVs at ticks, samples and logs.  "
            "Applies to every configuration.  Same positions to rounding (measured: same "
            "detections, times within 5e-13 s, UAVs within 1.5e-9 m, final errors within "
            "6e-11 m and the same times to localize on thesis-5.5 and the 64/32 field), so "
            "runs differ only by rounding that the closed loop may amplify; no per-event "
            "advance of every UAV"
        ),
    )
    planner_warm_start: bool = Field(
        False,
        description=(
            "heuristic and rollout planners: a UAV-target pair with a clear line gets the "
            "straight path (waypoints every step_m); otherwise each planner step reuses the "
            "previous step's path of the pair, shifted to the UAV's new position (waypoints "
            "passed dropped, the new target estimate as its end), when the UAV is within "
            "step_m/2 of that path, the target moved less than step_m/2 and every segment "
            "clears the "
            "zones with the planner's margin; the other pairs are computed afresh.  Paths "
            "differ from the reference's (at most 2 (UAV offset + target move) longer than "
            "the previous path's remainder), first legs can be shorter than step_m; never a "
            "path cutting a zone, never no path where the reference finds one"
        ),
    )
    kernels: Literal["numpy", "numba"] | None = Field(
        None,
        description=(
            "part of backend (compiled: numba; reference: numpy). Hot loops in numpy or "
            "compiled by numba: the rollout planner's circle walk (hmpc.kernels.numba.circle_walk)"
            ", the beam crossings' Newton solve (hmpc.kernels.numba.crossings), the fixed-wing "
            "look-ahead's admissibility, Algorithm 5.1's depth-first search "
            "(hmpc.kernels.numba.lookahead; lookahead_table is then unused), Algorithm 5.2's "
            "cost evaluation and pick of the fixed-wing decision (hmpc.control."
            "sequential_numba, ES sensor only; 0 of 8,400 choices differ on thesis-5.5 and 2 "
            "random fields, costs within 1.1e-15 relative), the idealized "
            "one-step decision of section 4.5 (hmpc.kernels.numba.one_step: the costs, the "
            "zone exclusion and the choice; 0 of 48,672 decisions differ on thesis-4.6.1 and "
            "two random fields, costs within 1.1e-15 relative), and the per-detection path "
            "(hmpc.kernels.numba.detection: the ES measurement after the same "
            "normal draws, the Kalman predict and Joseph-form update, and with uav_positions "
            "= 'closed-form' the detecting UAV's position alone). The same decisions; the C "
            "library's atan2/hypot/asin/acos/sin/cos can differ from numpy's in the last bit, "
            "so path lengths differ by rounding (measured < 1e-15 relative), crossing times "
            "by solver rounding (measured < 2e-14 s, asserted 1e-9 s) and track covariances "
            "by a few ulp (asserted within the entrywise product bounds), which the closed "
            "loop may amplify (docs/performance.md; thesis-5.5 200 s: same detections, final "
            "errors within 1e-12 m); the look-ahead tests every clearance 1e-6 m more "
            "strictly than the reference, so it never admits an option the reference rejects "
            "(measured: 0 of 110,550 admissibility decisions differ on thesis-5.5 and 4 "
            "random fields); the first run compiles (cached on disk)"
        ),
    )


def backend_label(numerics: Numerics) -> str:
    """``numerics.backend``, followed by each part set apart from it (``summary.json``'s
    ``backend``): ``"compiled"``, ``"reference+kernels=numba"``.
    """
    base = BACKENDS[numerics.backend]
    own = [f"{k}={str(v).lower() if isinstance(v, bool) else v}" for k in PARTS
           if (v := getattr(numerics, k)) is not None and v != getattr(base, k)]
    return "+".join([numerics.backend, *own])
