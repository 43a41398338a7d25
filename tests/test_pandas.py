"""RunResult.to_pandas(): the pandas extra, loaded lazily."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import hmpc

pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def short_run() -> hmpc.RunResult:
    return hmpc.simulate(hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=30))


def test_to_pandas_matches_the_tables(short_run: hmpc.RunResult) -> None:
    frames = short_run.to_pandas()
    tables = short_run.tables()
    assert set(frames) == {"uavs", "emitters", "tracks", "detections"}
    for name, tab in tables.items():
        df = frames[name]
        assert isinstance(df, pd.DataFrame)
        assert list(df.columns) == tab.schema.names
        assert len(df) == tab.num_rows
    uavs = frames["uavs"]
    np.testing.assert_array_equal(uavs["x"].to_numpy(), short_run.recording.uavs["x"])
    assert sorted(uavs["uav"].unique()) == [1, 2, 3, 4]


def test_to_pandas_without_pandas_names_the_extra(
    short_run: hmpc.RunResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(ImportError, match=r"hmpc\[pandas\]"):
        short_run.to_pandas()
