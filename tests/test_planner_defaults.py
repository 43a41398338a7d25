"""Planner defaults beyond the thesis and the thesis scenarios that keep the thesis's
behaviour (issue 34): rollout paths string-pulled (``planner.shortcut``), fixed-wing zones
closed by the turn radius (``planner.closing``)."""

from __future__ import annotations

import numpy as np
import pytest

from hmpc.config.builtins import builtin_names
from hmpc.config.load import load_scenario
from hmpc.core.geometry import segments_intersect
from hmpc.planning.planner import build_planner

THESIS = ("thesis-fig4.1", "thesis-4.4.4", "thesis-4.6.1", "thesis-4.6.2", "thesis-5.5")


def test_thesis_scenarios_say_they_keep_the_thesis_planner() -> None:
    for name in THESIS:
        scn = load_scenario(name)
        assert scn.planner.shortcut is False, name
    assert load_scenario("thesis-5.5").planner.closing == "none"
    others = [n for n in builtin_names() if n not in THESIS]
    assert others and all(load_scenario(n).planner.shortcut for n in others)


@pytest.mark.parametrize("variant", ["best", "all"])
def test_shortcut_rollout_is_never_longer_and_stays_clear(variant: str) -> None:
    """thesis-4.4.4's 4 x 2 step: every string-pulled rollout path is no longer than the
    thesis's rollout path (string pulling only removes vertices), at least one is shorter
    (the thesis's kinks), and none crosses a zone."""
    scn = load_scenario("thesis-4.4.4")
    zones = scn.zones()
    uavs = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    plans = {}
    for shortcut in (False, True):
        cfg = scn.planner.model_copy(update={"name": "rollout", "rollout_variant": variant,
                                             "shortcut": shortcut})
        plans[shortcut] = build_planner(cfg)(0.0, uavs, targets, zones)
    a, b = plans[False].lengths, plans[True].lengths
    assert np.all(b <= a * (1 + 1e-12))
    assert np.any(b < a - 1.0)
    for path in plans[True].paths:
        assert path is not None
        assert not segments_intersect(zones, path[:-1], path[1:], 0.0).any()
