"""PathParams: the planning parameters as one frozen value, validated once."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hmpc.planning.params import DEFAULT_PARAMS, PathParams, check_pairs


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"step": 0.0}, "step"),
        ({"step": math.inf}, "step"),
        ({"step": math.nan}, "step"),
        ({"heading_step_deg": 0.0}, "heading_step_deg"),
        ({"heading_step_deg": 181.0}, "heading_step_deg"),
        ({"margin": -1.0}, "margin"),
        ({"margin": math.nan}, "margin"),
        ({"step_test": "corner"}, "step_test"),
        ({"max_branches": 0}, "max_branches"),
        ({"max_steps": -1}, "max_steps"),
        ({"rollout_max_steps": -1}, "rollout_max_steps"),
        ({"max_evaluations": -1}, "max_evaluations"),
    ],
)
def test_bad_parameters_name_the_field(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PathParams(**kwargs)


def test_defaults_are_the_thesis_settings_and_frozen():
    p = PathParams()
    assert p == DEFAULT_PARAMS
    assert (p.step, p.heading_step_deg, p.margin, p.step_test) == (2000.0, 5.0, 0.0, "segment")
    assert p.n_headings == 72 and p.heading_step_rad == pytest.approx(math.radians(5.0))
    assert not p.endpoint and p.fortified and p.prune and not p.shortcut
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.step = 1000.0  # type: ignore[misc]
    assert dataclasses.replace(p, step=1000.0).step == 1000.0
    with pytest.raises(ValueError, match="margin"):
        dataclasses.replace(p, margin=-5.0)  # replace validates too


def test_types_are_normalized():
    p = PathParams(step=1500, heading_step_deg=6, margin=0, max_steps=np.int64(40))
    assert type(p.step) is float and type(p.heading_step_deg) is float
    assert type(p.margin) is float and type(p.max_steps) is int
    assert p == PathParams(step=1500.0, heading_step_deg=6.0, max_steps=40)
    assert p.n_headings == 60
    assert PathParams(heading_step_deg=7.0).n_headings == 52  # ceil(360 / 7)
    assert hash(p) == hash(PathParams(step=1500.0, heading_step_deg=6.0, max_steps=40))


def test_check_pairs():
    s, t = check_pairs([[0, 0]], [[1, 1]])
    assert s.dtype == float and t.shape == (1, 2)
    with pytest.raises(ValueError, match="finite"):
        check_pairs([[0, np.nan]], [[1, 1]])
    with pytest.raises(ValueError, match="same shape"):
        check_pairs([[0, 0]], [[1, 1], [2, 2]])
    with pytest.raises(ValueError, match="targets"):
        check_pairs([[0, 0]], [1, 1])
