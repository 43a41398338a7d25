""":meth:`ExactField.paths` (all starts at once) gives :meth:`ExactField.path`'s paths and
lengths bit for bit, starts inside zones and unreachable targets included.
"""

from __future__ import annotations

import numpy as np

from hmpc.config.load import load_scenario
from hmpc.core.geometry import make_zones
from hmpc.planning.exact import ExactField
from hmpc.planning.visibility import zone_graph


def _check(zones, starts, targets, margin=0.0):
    graph = zone_graph(zones, margin)
    for t in targets:
        field = ExactField(graph, t)
        batch = field.paths(starts)
        for s, (path, length) in zip(starts, batch, strict=True):
            ref_path, ref_len = field.path(s)
            assert np.float64(length).tobytes() == np.float64(ref_len).tobytes()
            if ref_path is None:
                assert path is None
            else:
                assert path is not None and path.tobytes() == ref_path.tobytes()


def test_batch_paths_match_single_paths():
    rng = np.random.default_rng(8)
    for name in ("thesis-5.5", "thesis-4.4.4"):
        zones = load_scenario(name).zones()
        starts = rng.uniform(0, 45e3, (16, 2))  # some inside the zones
        targets = rng.uniform(0, 45e3, (3, 2))
        _check(zones, starts, targets)
        _check(zones, starts[:7], targets[:2], margin=300.0)
    poly = make_zones([("P", [(2e4, 2e4, 4e3)], [np.array([[0.0, 0.0], [9e3, 1e3],
                                                            [4e3, 8e3]])])])
    _check(poly, rng.uniform(-2e3, 3e4, (12, 2)), rng.uniform(-2e3, 3e4, (3, 2)))
    ring = make_zones([("R", [(0.0, 0.0, 5e3)], [])])
    _check(ring, np.array([[0.0, 0.0], [9e3, 0.0]]), np.array([[1.0, 1.0], [8e3, 1e3]]))
