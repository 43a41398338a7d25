"""Random safety fields with a polygon zone, shared by the compiled walk and segment tests.

Imported by test modules (pytest puts tests/ on sys.path); not a test module itself.
"""

from __future__ import annotations

import numpy as np

from hmpc.analysis.fields import random_field
from hmpc.config.scenario import Scenario, parse_scenario


def polygon_field(seed: int) -> tuple[Scenario, np.ndarray, np.ndarray]:
    """The first random field (hmpc.analysis.fields) of ``seed`` with a polygon: the
    scenario, its UAVs' and emitters' positions (m).
    """
    for k in range(50):
        data = random_field(np.random.default_rng([seed, k]), name=f"f{seed}")
        scn = parse_scenario(data, source=data["name"])
        if scn.zones().polygons:
            uavs = np.array([[u.x, u.y] for u in scn.uavs])
            ems = np.array([[e.x, e.y] for e in scn.emitters])
            return scn, uavs, ems
    raise AssertionError("no field with a polygon")
