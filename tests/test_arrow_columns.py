"""``hmpc.io.outputs.table``: the Arrow arrays built from numpy buffers are ``pa.array``'s,
and writing a run's tables does not import pandas (issue 29: 0.2 s of start-up)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from hmpc.io.outputs import _arrow, table

SRC = str(Path(__file__).resolve().parents[1] / "src")
RNG = np.random.default_rng(5)


@pytest.mark.parametrize("values", [
    RNG.normal(size=37), RNG.normal(size=37).astype(np.float32), np.array([np.nan, -0.0, np.inf]),
    RNG.integers(-5, 5, 37), RNG.integers(0, 9, 37).astype(np.int32),
    RNG.integers(0, 9, 37).astype(np.uint8), RNG.random(37) < 0.5, np.array([True] * 9),
    np.zeros(0), np.zeros(0, dtype=bool), RNG.normal(size=(8, 2))[:, 0],  # a strided view
    ["a", "b"],
])
def test_columns_are_pa_array(values: object) -> None:
    got = _arrow(pa, values)
    want = pa.array(values)
    assert got.type == want.type and got.null_count == want.null_count == 0
    g, w = got.to_numpy(zero_copy_only=False), want.to_numpy(zero_copy_only=False)
    if g.dtype.kind in "fiub":  # the same bits (NaN and -0.0 included)
        assert g.dtype == w.dtype and g.tobytes() == w.tobytes()
    else:
        assert got.to_pylist() == want.to_pylist()


def test_nullable_ids_match_pa_array_with_a_mask() -> None:
    ids = np.array([3, -1, 0, 7, -1, 2, 2, -1, 5, 1], dtype=np.int64)
    got = table({"assigned_emitter": ids, "t": np.arange(10.0)}).column("assigned_emitter")
    want = pa.array(ids, mask=ids < 0, type=pa.int64())
    assert got.chunk(0).equals(want) and got.null_count == 3


def test_writing_tables_imports_no_pandas(tmp_path: Path) -> None:
    code = ("import sys, numpy as np\n"
            "from pathlib import Path\n"
            "from hmpc.io.outputs import table, write_tables\n"
            "t = table({'t': np.arange(4.0), 'uav': np.arange(4), 'in_zone': np.zeros(4, bool),"
            " 'assigned_emitter': np.array([1, -1, 2, -1])})\n"
            f"write_tables(Path({str(tmp_path)!r}), {{'uavs': t}})\n"
            "print('pandas' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env={"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin"})
    assert done.stdout.strip() == "False"
    import pyarrow.parquet as pq

    back = pq.read_table(tmp_path / "uavs.parquet")
    assert back.column("assigned_emitter").to_pylist() == [1, None, 2, None]
    assert back.column("in_zone").to_pylist() == [False] * 4


def test_a_code_column_is_the_dictionary_pyarrow_builds() -> None:
    """The ``status`` codes become the strings they index, as ``pa.array`` would encode."""
    import pyarrow as pa

    from hmpc.control.status import STATUSES
    from hmpc.io.outputs import _dictionary

    codes = np.array([0, 4, 1, 1, 2, 3, 0], dtype=np.int8)
    got = _dictionary(pa, codes, STATUSES)
    assert got.to_pylist() == [STATUSES[c] for c in codes]
    assert got.dictionary.equals(pa.array(list(STATUSES)))
    got.validate(full=True)
