"""Figures: of a run (:mod:`hmpc.plots.run`, re-exported here as ``hmpc.plots``), of a
planner step (:mod:`hmpc.plots.planning`) and of the chapter 6 stability analysis
(:mod:`hmpc.plots.stability`).  Importing this package imports matplotlib.
"""

from hmpc.plots.run import *  # noqa: F403  (the public API: hmpc.plots.trajectories, ...)
from hmpc.plots.run import __all__ as __all__
