"""Checks shared by the end-to-end tests: no-fly-zone intrusion, at and between samples.

Imported by test modules (pytest puts tests/ on sys.path); not a test module itself.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from hmpc.core.geometry import Zones, contains, segments_intersect


def assert_no_zone_entry(zones: Zones, uavs: Mapping[str, Any]) -> None:
    """No recorded UAV sample inside a zone (the recorder's ``in_zone`` flag and an
    independent :func:`hmpc.core.geometry.contains`), and no straight flight between two
    consecutive samples of one UAV crossing a zone.

    ``uavs`` is ``uavs.parquet``'s columns (``uav``, ``x``, ``y``, ``in_zone``), as arrays
    or lists.
    """
    uid_col = np.asarray(uavs["uav"])
    x, y = np.asarray(uavs["x"], dtype=float), np.asarray(uavs["y"], dtype=float)
    assert not np.any(np.asarray(uavs["in_zone"], dtype=bool))
    assert not np.any(contains(zones, np.stack([x, y], axis=-1)))
    for uid in np.unique(uid_col):
        sel = uid_col == uid
        p = np.stack([x[sel], y[sel]], axis=-1)
        hit = segments_intersect(zones, p[:-1], p[1:])
        assert not np.any(hit), f"UAV {uid}: {int(np.count_nonzero(hit))} segments cross a zone"
