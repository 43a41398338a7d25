"""Units and names of the run tables (issue 30, item 5): one list of columns
(hmpc.io.columns), every Parquet column with its unit in the Arrow metadata, CSV headers with
units, and a geodetic run's latitude, longitude and course columns."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pymap3d
import pytest

import hmpc
from hmpc.app.cli import main
from hmpc.core.angles import heading_to_course
from hmpc.core.geodesy import course_at, heading_at, to_geodetic
from hmpc.io.columns import (
    COLUMNS,
    COURSES,
    LAT_LON,
    OPTIONAL_TABLES,
    TABLES,
    UNIT_SUFFIX,
    UNITS_KEY,
    column,
    header,
    labelled,
    markdown,
)
from hmpc.io.outputs import table

ROOT = Path(__file__).resolve().parents[1]
SRC = str(ROOT / "src")
EXAMPLE = ROOT / "examples" / "geodetic" / "scenario.toml"
ORIGIN = (51.2, -1.9, 0.0)
#: Short runs whose tables hold every optional column between them: the PCRLB and NEES,
#: the status (thesis-4.6.1), confirmed (clutter: GNN), power_dbm (received-power).
RUNS = ("thesis-4.6.1", "clutter", "received-power")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Any, Path]]:
    """60-s runs of :data:`RUNS` and their directories, without plots (about 3 s)."""
    out = {}
    for name in RUNS:
        d = tmp_path_factory.mktemp(name) / "run"
        res = hmpc.simulate(hmpc.load_scenario(name).with_overrides(duration_s=60))
        res.write(d, plots=False)
        out[name] = res, d
    return out


@pytest.fixture(scope="module")
def run_dirs(runs: dict[str, tuple[Any, Path]]) -> dict[str, Path]:
    return {name: d for name, (_, d) in runs.items()}


@pytest.fixture(scope="module")
def geo() -> Any:
    """The geodetic example, 60 s, exact planner (its scenario has an origin)."""
    scn = hmpc.load_scenario(EXAMPLE).with_overrides(duration_s=60, **{"planner.name": "exact"})
    return hmpc.simulate(scn)


@pytest.fixture(scope="module")
def geo_dir(geo: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("geo") / "run"
    geo.write(d, plots=False)
    return d


def _same(a: Any, b: Any) -> bool:
    """Two Arrow columns of the same type and values, bit for bit (NaN equal to NaN)."""
    if a.type != b.type or a.null_count != b.null_count:
        return False
    x, y = a.to_numpy(zero_copy_only=False), b.to_numpy(zero_copy_only=False)
    if x.dtype.kind in "fiub" and x.dtype == y.dtype:
        return bool(x.tobytes() == y.tobytes())
    return bool(a.to_pylist() == b.to_pylist())


def _csv(path: Path) -> tuple[list[str], dict[str, np.ndarray]]:
    """A CSV's header and its numeric columns (empty cells and text as NaN)."""
    with path.open() as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]

    def num(v: str) -> float:
        try:
            return float(v)
        except ValueError:
            return float("nan")

    return head, {h: np.array([num(r[k]) for r in body]) for k, h in enumerate(head)}


# -- the one list ---------------------------------------------------------------------------

@pytest.mark.parametrize("run", RUNS)
def test_every_parquet_column_carries_its_unit(run_dirs: dict[str, Path], run: str) -> None:
    for name in TABLES:
        tab = pq.read_table(run_dirs[run] / f"{name}.parquet")
        listed = {c.name for c in COLUMNS[name]}
        missing = [c for c in tab.column_names if c not in listed]
        assert missing == [], f"{name}: columns without an entry in hmpc.io.columns: {missing}"
        for f in tab.schema:
            entry = column(name, f.name)
            assert f.metadata is not None, f"{name}.{f.name}: no field metadata"
            assert f.metadata[b"unit"].decode() == entry.unit
            assert f.metadata[b"description"].decode() == entry.description != ""
        meta = tab.schema.metadata
        assert meta[b"hmpc.table"] == name.encode()
        assert json.loads(meta[UNITS_KEY]) == {c: column(name, c).unit for c in tab.column_names}


def test_optional_columns_seen(run_dirs: dict[str, Path]) -> None:
    names = {(t, c) for d in run_dirs.values() for t in TABLES
             for c in pq.read_schema(d / f"{t}.parquet").names}
    assert {("tracks", "pcrlb_m"), ("tracks", "nees"), ("tracks", "confirmed"),
            ("detections", "uav_x"), ("detections", "uav_y"), ("detections", "power_dbm"),
            ("uavs", "status")} <= names


@pytest.mark.parametrize("run", RUNS)
def test_the_values_are_the_tables(runs: dict[str, tuple[Any, Path]], run: str) -> None:
    """The metadata changes no column: the files hold RunResult.tables()' arrays."""
    res, d = runs[run]
    for name, tab in res.tables().items():
        back = pq.read_table(d / f"{name}.parquet")
        assert back.column_names == tab.column_names
        for c in tab.column_names:
            assert _same(back.column(c), tab.column(c)), (name, c)


def test_the_list_is_complete_and_consistent() -> None:
    from hmpc.control.status import STATUSES

    expected = {
        "uavs": {"t": "s", "uav": "", "x": "m", "y": "m", "vx": "m/s", "vy": "m/s",
                 "speed": "m/s", "heading": "rad", "assigned_emitter": "", "in_zone": "",
                 "status": ""},
        "emitters": {"t": "s", "emitter": "", "x": "m", "y": "m"},
        "tracks": {"t": "s", "emitter": "", "x": "m", "y": "m", "vx": "m/s", "vy": "m/s",
                   "pxx": "m^2", "pxy": "m^2", "pyy": "m^2", "update": "", "confirmed": "",
                   "pcrlb_m": "m", "nees": ""},
        "detections": {"t": "s", "uav": "", "emitter": "", "bearing": "rad", "range": "m",
                       "zx": "m", "zy": "m", "uav_x": "m", "uav_y": "m", "power_dbm": "dBm",
                       "arrival_time_s": "s"},
        "commands": {"t": "s", "uav": "", "heading": "rad", "speed": "m/s", "accel": "m/s^2",
                     "choice": "", "status": "", "cost": "", "C_E": "", "C_d": "", "C_v": "",
                     "C_R": "", "idle": ""},
        "platforms": {"t": "s", "platform": "", "kind": "", "x": "m", "y": "m",
                      "heading": "rad", "speed": "m/s", "phase": "", "jamming": "",
                      "js_db": "", "hazard": "", "exposure": "", "threat_sigma_deg": "deg",
                      "in_zone": "",
                      "threat_range": "m"},
        "looks": {"t": "s", "platform": "", "kind": "", "emitter": "", "bearing": "rad",
                  "range": "m",
                  "sensor_x": "m", "sensor_y": "m"},
    }
    assert tuple(COLUMNS) == TABLES + OPTIONAL_TABLES
    for name, cols in COLUMNS.items():
        names = [c.name for c in cols]
        assert len(names) == len(set(names)), name
        assert all(c.unit == "" or c.unit in UNIT_SUFFIX for c in cols)
        assert {c.name: c.unit for c in cols if c.when != "geodetic runs"} == expected[name]
        geodetic = {c.name for c in cols if c.when == "geodetic runs"}
        derived = {n for p in LAT_LON.get(name, ()) for n in p[2:]} | \
            {p[3] for p in COURSES.get(name, ())}
        assert geodetic == derived, name
    status = column("uavs", "status").description
    assert all(s in status for s in STATUSES)
    with pytest.raises(KeyError, match="uavs.range"):
        column("uavs", "range")


def test_csv_labels() -> None:
    assert [labelled(n, u) for n, u in [("bearing", "rad"), ("t", "s"), ("vx", "m/s"),
                                         ("pxx", "m^2"), ("pcrlb_m", "m"), ("lat_deg", "deg"),
                                         ("power_dbm", "dBm"), ("uav", ""), ("nees", "")]] == \
        ["bearing_rad", "t_s", "vx_m_s", "pxx_m2", "pcrlb_m", "lat_deg", "power_dbm", "uav",
         "nees"]
    assert header("detections", ["t", "range", "plugin_field"]) == \
        ["t_s", "range_m", "plugin_field"]


def test_docs_table_is_the_list() -> None:
    text = (ROOT / "docs" / "outputs.md").read_text(encoding="utf-8")
    begin, end = "<!-- columns: begin -->\n", "<!-- columns: end -->"
    assert begin in text and end in text
    got = text.split(begin, 1)[1].split(end, 1)[0].strip("\n") + "\n"
    assert got == markdown(), ("docs/outputs.md is out of date: paste the output of "
                               "python -c 'from hmpc.io.columns import markdown; "
                               "print(markdown())'")


# -- CSV ------------------------------------------------------------------------------------

def test_csv_headers_say_the_unit(run_dirs: dict[str, Path], tmp_path: Path) -> None:
    run = run_dirs["thesis-4.6.1"]
    assert main(["export", str(run), "--format", "csv", "--out", str(tmp_path)]) == 0
    heads = {}
    for name in TABLES:
        head, _ = _csv(tmp_path / f"{name}.csv")
        assert head == header(name, pq.read_schema(run / f"{name}.parquet").names)
        heads[name] = head
    assert heads["uavs"][:9] == ["t_s", "uav", "x_m", "y_m", "vx_m_s", "vy_m_s",
                                 "heading_rad", "assigned_emitter", "in_zone"]
    assert heads["uavs"][-1] == "speed_m_s"  # after the README's columns
    assert "status" in heads["uavs"] and "lat_deg" not in heads["uavs"]
    assert heads["detections"][:9] == ["t_s", "uav", "emitter", "bearing_rad", "range_m",
                                       "zx_m", "zy_m", "uav_x_m", "uav_y_m"]
    assert {"pxx_m2", "pxy_m2", "pyy_m2", "update", "pcrlb_m", "nees"} <= set(heads["tracks"])


def test_geodetic_csv_has_lat_lon_and_course(geo_dir: Path, tmp_path: Path) -> None:
    assert main(["export", str(geo_dir), "--format", "csv", "--out", str(tmp_path)]) == 0
    head, u = _csv(tmp_path / "uavs.csv")
    k = head.index("y_m")
    assert head[k + 1:k + 3] == ["lat_deg", "lon_deg"]
    assert head[head.index("heading_rad") + 1] == "course_deg"
    e, n, _ = pymap3d.geodetic2enu(u["lat_deg"], u["lon_deg"], 0.0, *ORIGIN)
    np.testing.assert_allclose(e, u["x_m"], atol=1e-3, rtol=0)
    np.testing.assert_allclose(n, u["y_m"], atol=1e-3, rtol=0)
    c = u["course_deg"]
    assert np.all((c >= 0) & (c < 360))
    # the course is the heading from north, clockwise, within the meridian convergence
    # (the example's UAVs stay within 0.1 deg of longitude of the origin)
    gap = (c - heading_to_course(u["heading_rad"]) + 180) % 360 - 180
    assert np.all(np.abs(gap) < 0.1) and np.any(np.abs(gap) > 1e-4)
    np.testing.assert_allclose(c, course_at(u["heading_rad"], u["x_m"], u["y_m"], *ORIGIN),
                               atol=1e-9, rtol=0)
    for name, pairs in [("emitters", [("x_m", "y_m", "lat_deg", "lon_deg")]),
                        ("tracks", [("x_m", "y_m", "lat_deg", "lon_deg")]),
                        ("detections", [("zx_m", "zy_m", "z_lat_deg", "z_lon_deg"),
                                        ("uav_x_m", "uav_y_m", "uav_lat_deg",
                                         "uav_lon_deg")])]:
        head, t = _csv(tmp_path / f"{name}.csv")
        assert len(t["t_s"]) > 0, name
        for x, y, lat, lon in pairs:
            assert head[head.index(y) + 1:head.index(y) + 3] == [lat, lon]
            e, n, _ = pymap3d.geodetic2enu(t[lat], t[lon], 0.0, *ORIGIN)
            np.testing.assert_allclose(e, t[x], atol=1e-3, rtol=0)
            np.testing.assert_allclose(n, t[y], atol=1e-3, rtol=0)


def test_csv_origin_must_agree(geo_dir: Path, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", str(geo_dir), "--format", "csv", "--origin", "50,-1.9",
                 "--out", str(tmp_path / "csv")]) == 2
    assert "disagrees with the scenario's origin" in capsys.readouterr().err
    assert not (tmp_path / "csv").exists()


def test_local_csv_with_origin_gets_lat_lon(run_dirs: dict[str, Path], tmp_path: Path) -> None:
    run = run_dirs["thesis-4.6.1"]
    assert main(["export", str(run), "--format", "csv", "--origin", "47.0,8.0",
                 "--out", str(tmp_path)]) == 0
    head, u = _csv(tmp_path / "uavs.csv")
    assert {"lat_deg", "lon_deg", "course_deg"} <= set(head)
    lat, lon = to_geodetic(u["x_m"], u["y_m"], 47.0, 8.0)
    np.testing.assert_allclose(u["lat_deg"], lat, atol=1e-12, rtol=0)


# -- Parquet of a geodetic run --------------------------------------------------------------

def test_geodetic_tables_gain_lat_lon_and_course(geo: Any) -> None:
    cols = {name: getattr(geo.recording, name) for name in TABLES}
    cols["tracks"] = geo.track_columns()
    for name, c in cols.items():
        plain = table(c)
        tab = table(c, name, geo.scenario.origin)
        for col in plain.column_names:  # every local column as it was
            assert _same(tab.column(col), plain.column(col)), (name, col)
        meta = tab.schema.metadata
        assert json.loads(meta[b"hmpc.origin"]) == {"lat_deg": 51.2, "lon_deg": -1.9,
                                                    "alt_m": 0.0}
        assert set(json.loads(meta[UNITS_KEY])) == set(tab.column_names)
        for x, y, lat, lon in LAT_LON[name]:
            names = tab.column_names
            assert names[names.index(y) + 1:names.index(y) + 3] == [lat, lon]
            want = to_geodetic(c[x], c[y], *ORIGIN)
            got = (tab.column(lat).to_numpy(), tab.column(lon).to_numpy())
            ok = np.isfinite(c[x])
            np.testing.assert_array_equal(got[0][ok], want[0][ok])
            np.testing.assert_array_equal(got[1][ok], want[1][ok])
            assert tab.schema.field(lat).metadata[b"unit"] == b"deg"
    uavs = table(cols["uavs"], "uavs", ORIGIN)
    assert uavs.column_names[uavs.column_names.index("heading") + 1] == "course_deg"
    # given once, a geodetic column is not added again (the CSV of such a run)
    again = table(cols["uavs"], "uavs", ORIGIN)
    from hmpc.io.columns import annotate
    assert annotate("uavs", again, ORIGIN).column_names == again.column_names


def test_geodetic_run_directory_has_lat_lon(geo_dir: Path) -> None:
    names = pq.read_schema(geo_dir / "uavs.parquet").names
    assert {"lat_deg", "lon_deg", "course_deg"} <= set(names)
    assert {"lat_deg", "lon_deg"} <= set(pq.read_schema(geo_dir / "tracks.parquet").names)


def test_geodetic_tables_import_no_pandas(tmp_path: Path) -> None:
    code = ("import sys, numpy as np\n"
            "from pathlib import Path\n"
            "from hmpc.io.outputs import table, write_tables\n"
            "t = table({'t': np.arange(4.0), 'uav': np.arange(4), 'x': np.arange(4.0) * 1e3,"
            " 'y': np.zeros(4), 'heading': np.zeros(4)}, 'uavs', (51.0, 0.0, 0.0))\n"
            f"write_tables(Path({str(tmp_path)!r}), {{'uavs': t}}, (51.0, 0.0, 0.0))\n"
            "print('pandas' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, env={"PYTHONPATH": SRC, "PATH": "/usr/bin:/bin"})
    assert done.stdout.strip() == "False"
    assert pq.read_schema(tmp_path / "uavs.parquet").names == [
        "t", "uav", "x", "y", "lat_deg", "lon_deg", "heading", "course_deg"]


# -- course from true north -----------------------------------------------------------------

def test_course_at_is_the_azimuth_of_the_ground_track() -> None:
    rng = np.random.default_rng(30)
    x, y = rng.uniform(-60e3, 60e3, 200), rng.uniform(-60e3, 60e3, 200)
    h = rng.uniform(-np.pi, np.pi, 200)
    c = course_at(h, x, y, *ORIGIN)
    assert np.all((c >= 0) & (c < 360))
    # independently: the azimuth, seen from the point, of the point 1 m further on the plane
    lat, lon = to_geodetic(x, y, *ORIGIN)
    lat2, lon2 = to_geodetic(x + np.cos(h), y + np.sin(h), *ORIGIN)
    az, _, _ = pymap3d.geodetic2aer(lat2, lon2, 0.0, lat, lon, 0.0)
    np.testing.assert_allclose((c - az + 180) % 360 - 180, 0.0, atol=1e-6)
    np.testing.assert_allclose(heading_at(c, x, y, *ORIGIN), h, atol=1e-12, rtol=0)
    # at the origin, the plane's conversion; 30 km east, north is turned by the convergence
    assert course_at(0.3, 0.0, 0.0, *ORIGIN) == pytest.approx(float(heading_to_course(0.3)),
                                                              abs=1e-12)
    conv = float(course_at(np.pi / 2, 30e3, 0.0, *ORIGIN))
    dlon = float(to_geodetic(30e3, 0.0, *ORIGIN)[1]) - ORIGIN[1]
    assert conv == pytest.approx(dlon * np.sin(np.radians(51.2)), rel=0.01)


def test_every_message_field_is_in_the_names_table() -> None:
    """The names table of docs/outputs.md lists every field ``hmpc serve`` reads or writes,
    and every table column it names exists."""
    import re

    import hmpc
    from hmpc.app.commands.serve import FIELDS
    from hmpc.sim.online import OnlineController

    text = (ROOT / "docs" / "outputs.md").read_text(encoding="utf-8")
    rows = text.split("<!-- names: begin -->\n", 1)[1].split("<!-- names: end -->", 1)[0]
    cells = [r.split("|")[1:-1] for r in rows.strip().splitlines()[2:]]

    def names(col: int) -> set[str]:
        return {n for c in cells for n in re.findall(r"`([a-z_]+)`", c[col])}

    inputs = set().union(*FIELDS.values()) | {"power_dbm"}
    assert inputs <= names(4), sorted(inputs - names(4))
    scn = hmpc.load_scenario("thesis-4.6.1")
    cmd = {"type": "command", "t": 0.0, "uavs": OnlineController(scn).command(0.0)}
    out = set(cmd) | set(cmd["uavs"][0]) | {"course_deg"}
    assert out <= names(5), sorted(out - names(5))
    columns = {c.name for cols in COLUMNS.values() for c in cols}
    assert names(2) <= columns, sorted(names(2) - columns)
