"""Where a reference implementation finds its compiled twin (``numerics.kernels = "numba"``).

Each compiled kernel of :mod:`hmpc.kernels.numba` is the twin of a reference in a role
package (planning, control, bounds), named after it.  The twin imports its reference's
types and constants; the reference never imports the twin.  It asks :func:`compiled` for
it by name instead, so numba and the kernel modules are imported only when a run uses the
compiled path, and the import graph points one way, from ``hmpc.kernels`` down to the role
packages (the layers contract in ``pyproject.toml``, checked by ``lint-imports``).

:data:`TWINS` is the whole table; ``tests/test_backend.py`` resolves every entry.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["TWINS", "compiled", "load"]

#: Compiled kernel name -> the module of :mod:`hmpc.kernels.numba` that defines it.
TWINS: dict[str, str] = {
    "posteriors_numba": "hmpc.kernels.numba.bound",
    "CompiledSensorModel": "hmpc.kernels.numba.detection",
    "circle_walk_numba": "hmpc.kernels.numba.circle_walk",
    "walk_numba": "hmpc.kernels.numba.walk",
    "segments_intersect_numba": "hmpc.kernels.numba.segments",
    "segments_hit_circles_numba": "hmpc.kernels.numba.segments",
    "CompiledQ": "hmpc.kernels.numba.rollout_step",
    "decide_numba": "hmpc.kernels.numba.one_step",
    "decide_idealized_numba": "hmpc.kernels.numba.one_step",
    "decision_constants": "hmpc.kernels.numba.one_step",
    "admissible_numba": "hmpc.kernels.numba.lookahead",
    "evaluate_sequential_numba": "hmpc.kernels.numba.sequential",
}


def compiled(name: str) -> Any:
    """The compiled kernel ``name`` of :data:`TWINS` (its module, and numba, imported on
    first use).

    Raises
    ------
    KeyError
        ``name`` is not a compiled kernel.
    """
    return getattr(importlib.import_module(TWINS[name]), name)


def load(*names: str) -> None:
    """Import the modules of the kernels ``names`` now (e.g. before a wall-clock budget
    starts, so that their import is not counted as work).
    """
    for module in dict.fromkeys(TWINS[n] for n in names):
        importlib.import_module(module)
