"""hmpc: hierarchical MPC of UAVs for passive emitter localization.

The public API (README, "Python API")::

    import hmpc
    scn = hmpc.load_scenario("thesis-4.6.1")        # a built-in name or a path
    scn = scn.with_overrides(**{"controller.name": "myopic", "duration_s": 600})
    res = hmpc.simulate(scn)                         # a RunResult
    res.summary(); res.tables(); res.write("DIR")
    fig = hmpc.plots.trajectories(res)               # a matplotlib Figure

Parts of one's own: ``hmpc.assemble(scn)`` gives the :class:`Components`; replace one
(``dataclasses.replace(parts, controller=...)``) and pass ``parts=`` to :func:`simulate`.
The controller online: :class:`OnlineController` (and ``hmpc serve``).

Names are imported on first use, so ``import hmpc`` stays cheap and never touches the
matplotlib backend.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

if TYPE_CHECKING:
    from hmpc import plots
    from hmpc.config.load import load_scenario
    from hmpc.config.scenario import Scenario, parse_scenario
    from hmpc.core.components import (
        Command,
        Context,
        Controller,
        Dynamics,
        MeasurementModel,
        Planner,
        TickSchedule,
        Tracker,
    )
    from hmpc.core.schema import ScenarioError
    from hmpc.sim.assembly import Components, assemble
    from hmpc.sim.online import OnlineController
    from hmpc.sim.result import RunResult, load_run
    from hmpc.sim.simulation import simulate
    from hmpc.version import version_info

_WHERE = {
    "Command": "hmpc.core.components", "Context": "hmpc.core.components",
    "Controller": "hmpc.core.components", "Dynamics": "hmpc.core.components",
    "MeasurementModel": "hmpc.core.components", "Planner": "hmpc.core.components",
    "TickSchedule": "hmpc.core.components", "Tracker": "hmpc.core.components",
    "Components": "hmpc.sim.assembly", "assemble": "hmpc.sim.assembly",
    "OnlineController": "hmpc.sim.online", "RunResult": "hmpc.sim.result",
    "load_run": "hmpc.sim.result",
    "Scenario": "hmpc.config.scenario", "ScenarioError": "hmpc.core.schema",
    "load_scenario": "hmpc.config.load", "parse_scenario": "hmpc.config.scenario",
    "simulate": "hmpc.sim.simulation", "version_info": "hmpc.version",
}

__all__ = [
    "Command", "Components", "Context", "Controller", "Dynamics", "MeasurementModel",
    "OnlineController", "Planner", "RunResult", "Scenario", "ScenarioError", "TickSchedule",
    "Tracker", "__version__", "assemble", "load_run", "load_scenario", "parse_scenario",
    "plots",
    "simulate", "version_info",
]


def __getattr__(name: str) -> Any:
    if name == "plots":
        return importlib.import_module("hmpc.plots")
    if name in _WHERE:
        value = getattr(importlib.import_module(_WHERE[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hmpc' has no attribute {name!r}")


def __dir__() -> list[str]:
    return __all__
