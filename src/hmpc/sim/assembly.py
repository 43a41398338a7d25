"""Build the parts of the hierarchical loop from a Scenario, resolving every "auto".

:func:`assemble` is the one place where configuration becomes components: the loop
(:mod:`hmpc.sim.simulation`) and the online controller (:mod:`hmpc.sim.online`) only receive them.
To plug in a part of one's own, replace it in the result::

    parts = dataclasses.replace(hmpc.assemble(scn), controller=MyController())
    res = hmpc.simulate(scn, parts=parts)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields, replace

import numpy as np
from numpy.typing import NDArray

from hmpc.config.scenario import Scenario
from hmpc.control.fixed_wing import FixedWingController
from hmpc.control.one_step import ControllerParams, OneStepController
from hmpc.control.safety import build_lookahead
from hmpc.core.arrays import FloatArray
from hmpc.core.components import (
    Associator,
    Controller,
    Dynamics,
    MeasurementModel,
    PerfectAssociator,
    Planner,
    Tracker,
    closed_form,
)
from hmpc.core.geometry import Zones
from hmpc.core.schema import ScenarioError
from hmpc.planning.closing import pockets_of
from hmpc.planning.planner import build_planner
from hmpc.planning.standoff import standoff_of
from hmpc.sensors.es.kind import init_r_scale
from hmpc.sensors.registry import filter_kind, kind
from hmpc.tracking.config import ImmConfig, white_interval
from hmpc.tracking.tracker import KalmanTracker
from hmpc.world.dynamics import FixedWingDynamics, IdealizedDynamics, MotionFn, UavState


@dataclass(frozen=True)
class Components:
    """Everything the loop needs besides the truth.

    Attributes
    ----------
    uav_ids : (U,) int array
        Scenario UAV ids, in the order of every (U, ...) array.
    initial_state : UavState
        UAV states at t = 0.
    zones : Zones
        No-fly zones.
    sensor : MeasurementModel
    dynamics : Dynamics
    controller : Controller
    planner : Planner or None
        None: no upper level (the myopic controller).
    replan_interval_s : float, s
        T_P, the planner's period.
    tracker : Tracker
        A template: each mission starts from a copy.
    associator : Associator
    incremental_crossings : bool
        ``numerics.crossings = "incremental"``: the loop solves again only the beam
        crossings that have passed (:meth:`hmpc.sim.simulation._Run.next_detection`).
    closed_form_positions : bool
        ``numerics.uav_positions = "closed-form"``: the loop evaluates UAV positions from
        the state at the last motion change instead of advancing every UAV at every event
        (:attr:`hmpc.sim.simulation._Run.state`).
    uav_position : callable or None
        ``f(motion, i, t) -> (2,)``, m: UAV index ``i``'s position at ``t`` (s) under the
        motion of the last change, for a detection with closed-form positions; None: the
        loop evaluates every UAV's and takes row ``i`` (the reference).  With
        ``numerics.kernels = "numba"``: :func:`hmpc.kernels.numba.detection.uav_position`.
    """

    uav_ids: NDArray[np.int64]
    initial_state: UavState
    zones: Zones
    sensor: MeasurementModel
    dynamics: Dynamics
    controller: Controller
    planner: Planner | None
    replan_interval_s: float
    tracker: Tracker
    associator: Associator
    incremental_crossings: bool = False
    closed_form_positions: bool = False
    uav_position: Callable[[MotionFn, int, float], FloatArray] | None = None
    #: what :func:`assemble` built: the scenario and each field's value identity (or, for
    #: a number or flag, its value); :func:`user_parts` compares against it.  None: not
    #: built by :func:`assemble`.
    built: tuple[Scenario, dict[str, object]] | None = field(default=None, repr=False,
                                                             compare=False)


def _fingerprint(parts: Components) -> dict[str, object]:
    """Each field of ``parts`` (but ``built``) by identity, numbers and flags by value."""
    out: dict[str, object] = {}
    for f in fields(parts):
        if f.name == "built":
            continue
        v = getattr(parts, f.name)
        out[f.name] = v if isinstance(v, bool | int | float) or v is None else id(v)
    return out


def user_parts(parts: Components, scn: Scenario) -> dict[str, str]:
    """The parts of ``parts`` that :func:`assemble` of ``scn`` did not build, each by its
    qualified class name (``"mymodule.MyController"``; ``"None"``, a part removed): empty
    for ``assemble(scn)`` itself, every part for components built another way or for
    another scenario.  A run with user parts cannot be reproduced from its scenario.json
    (issue 30, item 6).
    """
    built = parts.built
    same = built is not None and (built[0] is scn or built[0] == scn)
    now = _fingerprint(parts)
    out: dict[str, str] = {}
    for name, key in now.items():
        if same and built is not None and built[1].get(name) == key:
            continue
        v = getattr(parts, name)
        out[name] = "None" if v is None else f"{type(v).__module__}.{type(v).__qualname__}"
    return out


def assemble(scn: Scenario) -> Components:
    """The components a Scenario describes.

    Resolves ``controller.min_range_mode`` and ``controller.approximation`` ("auto": the
    thesis's choice for the dynamics model, section 4.5 or 5.4).

    Raises
    ------
    ScenarioError
        A combination the validated fields cannot express alone (Algorithm 5.2 without a
        fixed-wing UAV, a planner that cannot be built).
    """
    zones = scn.zones()
    kernels = scn.numerics.parts.kernels
    if kernels == "numba":
        require_numba(scn)
    sensor = build_sensor(scn)
    params, extrapolate = controller_params(scn)
    dynamics, controller = _dynamics_and_controller(scn, params, extrapolate, sensor, zones)
    try:
        planner = build_planner(scn.planner, warm_start=scn.numerics.planner_warm_start,
                                standoff=standoff_of(scn), pockets=pockets_of(scn),
                                kernels=kernels)
    except ValueError as err:
        raise ScenarioError(f"{scn.name}: planner: {err}") from None
    state = UavState(
        pos=np.array([[u.x, u.y] for u in scn.uavs], dtype=float),
        heading=np.deg2rad([u.heading_deg for u in scn.uavs]),
        speed=dynamics.cruise_speed.copy(),
        accel=np.zeros(len(scn.uavs)),
    )
    parts = Components(
        uav_ids=np.array([u.id for u in scn.uavs], dtype=np.int64),
        initial_state=state,
        zones=zones,
        sensor=sensor,
        dynamics=dynamics,
        controller=controller,
        planner=planner if params.guided else None,
        replan_interval_s=scn.planner.interval_s,
        tracker=_with_oosm(scn, build_tracker(scn)),
        associator=PerfectAssociator(),
        incremental_crossings=scn.numerics.parts.crossings == "incremental",
        closed_form_positions=scn.numerics.parts.uav_positions == "closed-form",
        uav_position=_uav_position(kernels),
    )
    object.__setattr__(parts, "built", (scn, _fingerprint(parts)))
    return parts


def controller_params(scn: Scenario) -> tuple[ControllerParams, bool]:
    """The ``[controller]`` table as :class:`ControllerParams` for the scenario's dynamics,
    with every "auto" resolved, and whether Algorithm 5.2 extrapolates the other UAVs.

    Raises
    ------
    ScenarioError
        ``approximation = "extrapolate"`` without a fixed-wing UAV.
    """
    dm, c = scn.dynamics, scn.controller
    fixed_wing = dm.model == "fixed-wing"
    mode = c.min_range_mode if c.min_range_mode != "auto" else (
        "cost" if fixed_wing else "exclude")
    approx = c.approximation if c.approximation != "auto" else (
        "extrapolate" if fixed_wing else "hold")
    if approx == "extrapolate" and not fixed_wing:
        raise ScenarioError(
            f"{scn.name}: controller.approximation: 'extrapolate' (Algorithm 5.2) needs "
            "dynamics.model = 'fixed-wing'"
        )
    params = ControllerParams(
        # The fixed-wing controller evaluates options where they lead after one update.
        horizon=dm.update_interval_s if fixed_wing else c.horizon_s,
        k_lambda=c.k_lambda, k_d=c.k_d, k_v=c.k_v,
        min_range=c.min_range_m, nfz_margin=c.nfz_margin_m,
        guided=c.name == "hierarchical",
        range_cost_k=c.k_r if mode == "cost" else 0.0,
        terminal_range=c.terminal_range_m,
        nfz_check_time=0.0 if fixed_wing else c.max_interval_s,
        kernels="numba" if scn.numerics.parts.kernels == "numba" and not fixed_wing
        else "numpy",
    )
    return params, approx == "extrapolate"


def _dynamics_and_controller(scn: Scenario, params: ControllerParams, extrapolate: bool,
                             sensor: MeasurementModel, zones: Zones
                             ) -> tuple[IdealizedDynamics | FixedWingDynamics, Controller]:
    """The UAV model of ``[dynamics]`` and its controller: chapter 5's fixed-wing one with
    the look-ahead, or section 4.5's one-step-ahead controller.
    """
    dm, c = scn.dynamics, scn.controller
    cruise = np.array([u.speed for u in scn.uavs], dtype=float)
    if dm.model == "fixed-wing":
        fixed = FixedWingDynamics(
            cruise_speed=cruise,
            accelerations=np.array(dm.accelerations, dtype=float),
            update_interval=dm.update_interval_s,
        )
        look = replace(build_lookahead(c, dm), table=scn.numerics.parts.lookahead_table,
                       kernels=scn.numerics.parts.kernels)
        return fixed, FixedWingController(params, look, fixed, sensor, zones,
                                          extrapolate=extrapolate)
    ideal = IdealizedDynamics(
        cruise_speed=cruise,
        heading_increment=np.deg2rad(dm.heading_increment_deg),
        allow_stop=dm.allow_stop,
    )
    return ideal, OneStepController(params, ideal, sensor, zones, c.max_interval_s)


def _uav_position(kernels: str) -> Callable[[MotionFn, int, float], FloatArray] | None:
    """The one-UAV position of ``numerics.kernels`` (None: the reference's every-UAV one);
    numba is imported only for "numba".
    """
    if kernels != "numba":
        return None
    from hmpc.kernels.numba.detection import uav_position

    return uav_position


def require_numba(scn: Scenario) -> None:
    """Raise a ScenarioError naming the field that asks for numba (``numerics.kernels`` where
    set, else ``numerics.backend``) when numba cannot be imported: numba is a dependency of
    hmpc, so this is a broken or partial install.
    """
    import importlib.util

    if importlib.util.find_spec("numba") is None:
        field, value = (("kernels", "numba") if scn.numerics.kernels is not None
                        else ("backend", "compiled"))
        raise ScenarioError(f"{scn.name}: numerics.{field}: {value!r} needs numba, which is "
                            "not installed (pip install numba, or set numerics.backend = "
                            "\"reference\")")


def build_sensor(scn: Scenario) -> MeasurementModel:
    """The ``[sensor]`` table's sensor model, in SI units: its kind's
    (:func:`hmpc.sensors.registry.kind`; a kind may build its compiled twin for
    ``numerics.kernels = "numba"``).
    """
    return kind(scn.sensor.model).build(scn)


def build_tracker(scn: Scenario) -> Tracker:
    """The ``[tracker]`` table's tracker: ``kalman`` (section 4.3), ``imm``, ``bearing-ekf``,
    ``power-ekf``, ``scan-ekf`` or ``tdoa-ekf``; with ``association = "gnn"`` wrapped in
    :class:`hmpc.tracking.association.GnnTracker`.
    """
    t = scn.tracker
    if t.association == "gnn":
        from hmpc.tracking.association import GnnTracker

        return GnnTracker(_build_filter(scn), gate_probability=t.gate_probability,
                          confirm_m=t.confirm_m, confirm_n=t.confirm_n,
                          confirm_slot_s=t.confirm_slot_s, timeout_s=t.track_timeout_s)
    return _build_filter(scn)


def _with_oosm(scn: Scenario, tracker: Tracker) -> Tracker:
    """With late detections (``delays``), ``tracker`` wrapped in the exact re-filter
    (:class:`hmpc.tracking.oosm.RefilterTracker`), keeping the history one latency can reach back
    (bounded for uniform jitter; all of it for exponential jitter); else ``tracker``.
    """
    d = scn.delays
    if d is None or not d.measurement_delayed:
        return tracker
    from hmpc.tracking.oosm import RefilterTracker

    reach = (d.measurement_s + d.measurement_jitter_s if d.measurement_jitter == "uniform"
             else np.inf)
    return RefilterTracker(tracker, history_s=reach)


def _build_filter(scn: Scenario) -> Tracker:
    """The filter of ``tracker.model``: a sensor kind's own (:func:`filter_kind`), else
    the section 4.3 Kalman filter (compiled with ``numerics.kernels = "numba"``) or the IMM,
    which fuse any Cartesian fix.
    """
    t = scn.tracker
    owner = filter_kind(t.model)
    if owner is not None:
        return owner.filters[t.model](scn)
    scale = init_r_scale(scn)
    if isinstance(t, ImmConfig):
        from hmpc.tracking.imm import ImmMode, ImmTracker

        modes = None if t.imm_models is None else tuple(
            ImmMode(md.kind, md.accel_sigma, float(np.deg2rad(md.rate_deg_s)), md.sojourn_s,
                    None if md.exit_to is None else tuple(md.exit_to))
            for md in t.imm_models)
        imm = ImmTracker(tuple(t.imm_sigmas), t.imm_sojourn_s, t.init_velocity_sigma,
                         t.track_timeout_s, init_r_scale=scale, modes=modes,
                         white_s=white_interval(t))
        return _expected_r(imm, t.fix_covariance)
    if scn.numerics.parts.kernels == "numba":
        from hmpc.kernels.numba.detection import CompiledKalmanTracker

        # "expected": every fix through fuse_fix (the compiled kernel evaluates R at the
        # prediction itself), its update still compiled
        es = build_sensor(scn) if t.fix_covariance == "predicted" else None
        return _expected_r(CompiledKalmanTracker(
            t.accel_sigma, t.init_velocity_sigma, t.track_timeout_s, init_r_scale=scale,
            white_s=white_interval(t), sensor=None if es is None else closed_form(es)),
            t.fix_covariance)
    return _expected_r(KalmanTracker(t.accel_sigma, t.init_velocity_sigma, t.track_timeout_s,
                                     init_r_scale=scale, white_s=white_interval(t)),
                       t.fix_covariance)


def _expected_r(tracker: Tracker, fix_covariance: str) -> Tracker:
    """``tracker`` marked to fuse a fix with R's expectation over the prediction
    (``tracker.fix_covariance = "expected"``, :func:`hmpc.tracking.tracker.fuse_fix`).
    """
    if fix_covariance == "expected":
        setattr(tracker, "expected_r", True)  # noqa: B010 - a flag fuse_fix reads
    return tracker
