"""Parameters of the step-based shortest-path planners, as one validated value.

Algorithm 4.1 (the heuristic shortest path, thesis section 4.4.2,
:mod:`hmpc.planning.heuristic`) and the policy rollout built on it (section 4.4.3,
:mod:`hmpc.planning.rollout`) share their parameters: step length, heading increment,
margin, what "a step is in obstacle" tests, and the caps that make them terminate.
:class:`PathParams` holds them all, checked once when it is built, and every planning
function takes it as one argument; the planner step (:mod:`hmpc.planning.planner`) builds
one from a scenario's ``[planner]`` table.  Fields marked "rollout" are read by the rollout
only.  Per-call budgets given as a :func:`~hmpc.planning.clock.budget_clock` deadline are
arguments of the calls, not parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray

StepTest = Literal["segment", "endpoint"]
#: Implementations of the hot loops (``numerics.kernels``): numpy, or compiled by numba.
Kernels = Literal["numpy", "numba"]


@dataclass(frozen=True)
class PathParams:
    """Parameters of Algorithm 4.1 and of the rollout (frozen; validated when built).

    Attributes
    ----------
    step : float, m
        Step length; every step but the last of a path has this length (thesis section
        4.4.4: 2000 m).
    heading_step_deg : float, deg
        Heading increment, in (0, 180]: of the bypass steps of Algorithm 4.1 and of the
        rollout's heading options, which cover the whole circle (thesis: 5 deg).
    margin : float, m
        Inflation of every zone (safety buffer), >= 0.
    step_test : {"segment", "endpoint"}
        What "a step is in obstacle" tests: the step's segment (default; paths never cross
        a zone) or only its end point (reproduces the thesis's section 4.4.4 numbers; its
        paths cut zone edges, and the rollout then prunes nothing).
    variable_last_step : bool
        The thesis's untested remedy for rollout kinks: a shorter straight step just
        before a zone (:mod:`hmpc.planning.heuristic`); off: the thesis's Algorithm 4.1.
    max_branches : int
        Most branches Algorithm 4.1 creates per start-target pair (>= 1); a branch that
        would branch beyond it is dropped.
    max_steps : int, optional
        An Algorithm 4.1 branch that takes more steps than this is dropped (>= 0).
        Default ``4 |target - start| / step + 50`` per pair.
    fortified : bool
        Rollout: keep the best complete path seen and never return a longer one (the
        fortified rollout of Bertsekas; :mod:`hmpc.planning.rollout`).
    prune : bool
        Rollout: skip heading options whose lower bound cannot win (no effect on the
        result).
    shortcut : bool
        Rollout: shorten the finished paths by string pulling
        (:func:`hmpc.planning.shortcut.shortcut_path`; not in the thesis).
    rollout_max_steps : int, optional
        Rollout steps (>= 0) before giving up on a rollout and returning its incumbent.
        Default ``4 |target - start| / step + 50`` per pair.
    max_evaluations : int, optional
        Rollout: base-policy evaluations per call (>= 0, all pairs together) after which
        the unfinished rollouts finish along their incumbents (deterministic budget;
        None: none).
    max_walk_work : int, optional
        Walk work units per call (>= 0; a vertex of Algorithm 4.1's lock-step walk times
        the zones' pieces, :func:`hmpc.planning.walk.work_per_vertex`; not in the thesis),
        a deterministic budget: the heuristic's walk starts no round once it is spent
        (:class:`hmpc.planning.algorithms.HeuristicShortestPath`), the rollout counts the
        walks of its base policy and stops between steps as for ``max_evaluations``
        (:mod:`hmpc.planning.rollout`, "Budgets").  None: none.
    kernels : {"numpy", "numba"}
        Rollout: the base policy's circle walk in numpy
        (:func:`hmpc.planning.circle_walk.circle_walk`, default) or compiled
        (:func:`hmpc.kernels.numba.circle_walk.circle_walk_numba`, the same decisions,
        lengths equal to within rounding; needs numba).  Algorithm 4.1's lock-step walk
        (:mod:`hmpc.planning.walk`): "numba" runs its rounds compiled
        (:mod:`hmpc.kernels.numba.walk`, the numpy walk's tree and found branches bit for
        bit).  It and the rollout's option steps: "numba" tests the
        steps with :func:`hmpc.kernels.numba.segments.segments_intersect_numba` (the
        same booleans as :func:`hmpc.core.geometry.segments_intersect`); with circle zones and
        the segment test the whole rollout step is compiled around them
        (:mod:`hmpc.kernels.numba.rollout_step`, the numpy step's results bit for bit).

    Raises
    ------
    ValueError
        When a field is out of range; the message names the field.
    """

    step: float = 2000.0
    heading_step_deg: float = 5.0
    margin: float = 0.0
    step_test: StepTest = "segment"
    variable_last_step: bool = False
    max_branches: int = 64
    max_steps: int | None = None
    fortified: bool = True
    prune: bool = True
    shortcut: bool = False
    rollout_max_steps: int | None = None
    max_evaluations: int | None = None
    max_walk_work: int | None = None
    kernels: Kernels = "numpy"

    def __post_init__(self) -> None:
        if not (self.step > 0 and math.isfinite(self.step)):
            raise ValueError(f"step must be a finite length > 0 m, got {self.step}")
        if not 0 < self.heading_step_deg <= 180:
            raise ValueError(f"heading_step_deg must be in (0, 180], got {self.heading_step_deg}")
        if not (self.margin >= 0 and math.isfinite(self.margin)):
            raise ValueError(f"margin must be a finite distance >= 0 m, got {self.margin}")
        if self.step_test not in ("segment", "endpoint"):
            raise ValueError(f"step_test must be 'segment' or 'endpoint', got {self.step_test!r}")
        if self.kernels not in ("numpy", "numba"):
            raise ValueError(f"kernels must be 'numpy' or 'numba', got {self.kernels!r}")
        if self.max_branches < 1:
            raise ValueError(f"max_branches must be >= 1, got {self.max_branches}")
        for name in ("max_steps", "rollout_max_steps", "max_evaluations", "max_walk_work"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(f"{name} must be >= 0 or None, got {value}")
        # Normalized types (an int step is the same length as a float one).
        for name in ("step", "heading_step_deg", "margin"):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("variable_last_step", "fortified", "prune", "shortcut"):
            object.__setattr__(self, name, bool(getattr(self, name)))
        for name in ("max_branches", "max_steps", "rollout_max_steps", "max_evaluations",
                     "max_walk_work"):
            value = getattr(self, name)
            object.__setattr__(self, name, None if value is None else int(value))

    @property
    def endpoint(self) -> bool:
        """Whether "in obstacle" tests only the step's end point (``step_test``)."""
        return self.step_test == "endpoint"

    @property
    def n_headings(self) -> int:
        """Number of heading options over the whole circle, ``ceil(360 / heading_step_deg)``."""
        return int(np.ceil(360.0 / self.heading_step_deg - 1e-9))

    @property
    def heading_step_rad(self) -> float:
        """The heading increment, rad."""
        return math.radians(self.heading_step_deg)


def check_pairs(starts: ArrayLike, targets: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Start and target points of start-target pairs, as float arrays.

    Parameters
    ----------
    starts, targets : (P, 2) array_like, m
        Pair ``p`` goes from ``starts[p]`` to ``targets[p]``.

    Returns
    -------
    starts, targets : (P, 2) float arrays, m

    Raises
    ------
    ValueError
        When they are not finite (N, 2) points, or differ in shape.
    """
    p0 = check_points("starts", starts)
    t = check_points("targets", targets)
    if p0.shape != t.shape:
        raise ValueError(f"starts {p0.shape} and targets {t.shape} must have the same shape")
    return p0, t


def check_points(name: str, value: ArrayLike) -> FloatArray:
    """``value`` as finite (N, 2) points in metres; ValueError naming ``name`` otherwise."""
    p = np.asarray(value, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2 or not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be finite (N, 2) points in metres, got shape {p.shape}")
    return p


#: The defaults (the thesis's section 4.4.4 settings: 2000 m steps, 5 deg headings).
DEFAULT_PARAMS = PathParams()
