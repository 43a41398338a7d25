"""String pulling of a finished path (not in the thesis): the rollout's ``shortcut`` option.

Section 4.4.4 notes that the rollout's paths are "still not quite optimal with some kinks".
:func:`shortcut_path` removes them: from each vertex it goes straight to the farthest later
vertex in clear view, which can only shorten the path and keeps it clear of the zones, but
gives up the fixed steps.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from hmpc.core.arrays import FloatArray
from hmpc.core.geometry import Zones, segments_intersect


def shortcut_path(path: ArrayLike, zones: Zones, margin: float = 0.0) -> FloatArray:
    """String pulling (not in the thesis): from each vertex, go straight to the farthest
    later vertex whose segment enters no zone (:func:`hmpc.core.geometry.segments_intersect`).

    Parameters
    ----------
    path : (K, 2) float array, m
        A path whose segments are clear.
    zones : Zones
        No-fly zones.
    margin : float, m
        Inflation of every zone.

    Returns
    -------
    (M, 2) float array, m
        A sub-sequence of the vertices, same ends, never longer (triangle inequality).
    """
    p = np.asarray(path, dtype=float).reshape(-1, 2)
    out = [0]
    i = 0
    while i < len(p) - 1:
        later = p[i + 1 :]
        clear = ~segments_intersect(zones, np.broadcast_to(p[i], later.shape), later, margin)
        clear[0] = True  # the path's own next segment
        i = i + 1 + int(np.flatnonzero(clear).max())
        out.append(i)
    return p[out]

