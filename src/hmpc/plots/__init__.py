"""Figures: of a run (:mod:`hmpc.plots.run` and the shared :mod:`hmpc.plots.common`,
re-exported here as ``hmpc.plots``), of a planner step (:mod:`hmpc.plots.planning`) and of
the chapter 6 stability analysis (:mod:`hmpc.plots.stability`).  Importing this package
imports matplotlib.
"""

from hmpc.plots import common, run
from hmpc.plots.common import *  # noqa: F403  (the public API: hmpc.plots.save_figure, ...)
from hmpc.plots.run import *  # noqa: F403  (the public API: hmpc.plots.trajectories, ...)

__all__ = [*common.__all__, *run.__all__]
