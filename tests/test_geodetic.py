"""Geodetic scenarios: lat/lon positions and GeoJSON zones on the tangent plane (pymap3d)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pymap3d
import pytest

from hmpc.config.load import builtin_names, load_scenario
from hmpc.config.scenario import parse_scenario
from hmpc.core.geodesy import to_geodetic, to_local
from hmpc.core.schema import ScenarioError

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "geodetic"
ORIGIN = {"lat_deg": 51.2, "lon_deg": -1.9}


def _err(data: dict[str, Any], base_dir: Path | None = None) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(data, "scn", base_dir=base_dir)
    return str(info.value)


def _geo(minimal: dict[str, Any]) -> dict[str, Any]:
    """The minimal scenario near the example's origin, UAV 1 given by lat/lon."""
    minimal["origin"] = dict(ORIGIN)
    u = minimal["uavs"][0]
    del u["x"], u["y"]
    u["lat_deg"], u["lon_deg"] = 51.19, -1.9
    return minimal


def test_example_zones_at_their_local_coordinates() -> None:
    scn = load_scenario(EXAMPLE / "scenario.toml")
    doc = json.loads((EXAMPLE / "zones.geojson").read_text())
    by_name = {z.name: z for z in scn.no_fly_zones}
    assert sorted(by_name) == ["mast", "range danger area"]
    ring = doc["features"][0]["geometry"]["coordinates"][0][:-1]
    e, n, _ = pymap3d.geodetic2enu([p[1] for p in ring], [p[0] for p in ring], 0.0,
                                   51.2, -1.9, 0.0)
    np.testing.assert_allclose(by_name["range danger area"].polygons[0],
                               np.column_stack([e, n]), rtol=0, atol=1e-9)
    # (-1.93, 51.28) to (-1.93, 51.30): 0.02 deg of latitude, about 2 x 1111 m (WGS84 at 51 N:
    # 1112.6 m per 0.01 deg).
    poly = np.array(by_name["range danger area"].polygons[0])
    assert np.hypot(*(poly[4] - poly[0])) == pytest.approx(2 * 1111.0, rel=5e-3)
    lon, lat = doc["features"][1]["geometry"]["coordinates"]
    c = by_name["mast"].circles[0]
    ce, cn, _ = pymap3d.geodetic2enu(lat, lon, 0.0, 51.2, -1.9, 0.0)
    assert (c.x, c.y, c.radius) == (pytest.approx(ce, abs=1e-9), pytest.approx(cn, abs=1e-9),
                                    2000.0)
    assert all(z.source and z.source.startswith("geojson:zones.geojson#")
               for z in scn.no_fly_zones)
    # UAV 1 at (51.2 N, 1.92 W): 0.02 deg of longitude west, 0.02 * 111.32 km * cos(51.2 deg).
    u = scn.uavs[0]
    assert u.x == pytest.approx(-0.02 * 111_320 * np.cos(np.radians(51.2)), rel=5e-3)
    assert abs(u.y) < 1.0  # the tangent plane: a parallel curves away from the east axis
    assert (u.lat_deg, u.lon_deg) == (51.2, -1.92)


def test_to_geodetic_inverts_to_local() -> None:
    x = np.array([0.0, 1500.0, -30_000.0, 45_000.0])
    y = np.array([0.0, -800.0, 40_000.0, 45_000.0])
    lat, lon = to_geodetic(x, y, 51.2, -1.9, 120.0)
    back_x, back_y = to_local(lat, lon, 51.2, -1.9, 120.0)
    np.testing.assert_allclose(back_x, x, rtol=0, atol=1e-6)
    np.testing.assert_allclose(back_y, y, rtol=0, atol=1e-6)
    _, _, h = pymap3d.geodetic2enu(lat, lon, 0.0, 51.2, -1.9, 120.0)
    assert h[3] < -200  # 64 km out the ellipsoid is ~300 m below the tangent plane


def test_lat_lon_resolved_and_dump_keeps_both(minimal: dict[str, Any]) -> None:
    scn = parse_scenario(_geo(minimal))
    e, n, _ = pymap3d.geodetic2enu(51.19, -1.9, 0.0, 51.2, -1.9, 0.0)
    assert (scn.uavs[0].x, scn.uavs[0].y) == (e, n)
    assert scn.uavs[0].y == pytest.approx(-1111.0, rel=5e-3)
    dump = scn.model_dump(mode="json")
    assert dump["origin"] == {"lat_deg": 51.2, "lon_deg": -1.9, "alt_m": 0.0}
    assert {"lat_deg", "lon_deg", "x", "y"} <= set(dump["uavs"][0])
    assert "lat_deg" not in dump["uavs"][1] and "no_fly_zones_geojson" not in dump
    assert parse_scenario(json.loads(json.dumps(dump))) == scn


def test_builtin_dumps_gain_no_field() -> None:
    for name in builtin_names():
        dump = load_scenario(name).model_dump(mode="json")
        assert "origin" not in dump and "no_fly_zones_geojson" not in dump
        assert not any({"lat_deg", "lon_deg"} & set(it) for it in dump["uavs"] +
                       dump["emitters"])
        assert not any("source" in z for z in dump["no_fly_zones"])


@pytest.mark.parametrize(("change", "message"), [
    (lambda d: d.pop("origin"), "uavs[0].lat_deg: a geodetic position needs origin"),
    (lambda d: d["uavs"][0].update(lat_deg=91.0), "uavs[0].lat_deg: 91.0 outside [-90, 90]"),
    (lambda d: d["uavs"][0].update(lon_deg=-180.5),
     "uavs[0].lon_deg: -180.5 outside [-180, 180]"),
    (lambda d: d["uavs"][0].pop("lon_deg"), "uavs[0].lon_deg: required with lat_deg"),
    (lambda d: d["uavs"][0].update(x=5.0), "uavs[0].x: 5.0 m disagrees with lat_deg/lon_deg"),
    (lambda d: d["emitters"][0].update(lat_deg="north"),
     "emitters[0].lat_deg: must be a finite number of degrees"),
    (lambda d: d["origin"].update(lat_deg=-95), "origin.lat_deg: -95 outside [-90, 90]"),
    (lambda d: d["origin"].pop("lon_deg"), "origin.lon_deg: required"),
])
def test_geodetic_errors_name_the_field(minimal: dict[str, Any], change: Any,
                                        message: str) -> None:
    data = _geo(minimal)
    data["emitters"][0].update(lat_deg=51.45, lon_deg=-1.9)
    change(data)
    assert message in _err(data)


def test_agreeing_x_y_kept(minimal: dict[str, Any]) -> None:
    data = _geo(minimal)
    e, n, _ = pymap3d.geodetic2enu(51.19, -1.9, 0.0, 51.2, -1.9, 0.0)
    data["uavs"][0].update(x=float(e) + 4e-4, y=float(n) - 4e-4)  # within 1 mm: kept as given
    scn = parse_scenario(data)
    assert (scn.uavs[0].x, scn.uavs[0].y) == (float(e) + 4e-4, float(n) - 4e-4)


def _feature(geometry: dict[str, Any], **props: Any) -> dict[str, Any]:
    return {"type": "Feature", "properties": props, "geometry": geometry}


def _square(lon: float, lat: float, d: float = 0.01) -> list[list[float]]:
    return [[lon, lat], [lon + d, lat], [lon + d, lat + d], [lon, lat + d], [lon, lat]]


def _with_zones(tmp_path: Path, data: dict[str, Any], features: list[Any],
                name: str = "z.geojson") -> dict[str, Any]:
    (tmp_path / name).write_text(json.dumps({"type": "FeatureCollection",
                                             "features": features}))
    data["no_fly_zones_geojson"] = name
    return data


def test_geojson_names_multipolygons_and_lists(tmp_path: Path, minimal: dict[str, Any]) -> None:
    data = _with_zones(tmp_path, _geo(minimal), [
        _feature({"type": "Polygon", "coordinates": [_square(-1.95, 51.25)]}, name="A"),
        _feature({"type": "Point", "coordinates": [-1.8, 51.3]}, radius_m=500),
        _feature({"type": "MultiPolygon", "coordinates": [[_square(-1.95, 51.28)],
                                                          [_square(-1.92, 51.28)]]}, name="A"),
    ])
    scn = parse_scenario(data, base_dir=tmp_path)
    zones = {z.name: z for z in scn.no_fly_zones}
    assert [z.name for z in scn.no_fly_zones] == ["Z", "A", "geojson-1"]
    assert len(zones["A"].polygons) == 3 and zones["A"].source == "geojson:z.geojson#0,z.geojson#2"
    assert zones["geojson-1"].circles[0].radius == 500.0
    # a list of files: the second one's unnamed feature is geojson-1-0
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "y.geojson").write_text(json.dumps(_feature(
        {"type": "Point", "coordinates": [-1.7, 51.3]}, radius_m=100)))
    data["no_fly_zones_geojson"] = ["z.geojson", "sub/y.geojson"]
    names = [z.name for z in parse_scenario(data, base_dir=tmp_path).no_fly_zones]
    assert names == ["Z", "A", "geojson-0-1", "geojson-1-0"]


@pytest.mark.parametrize(("content", "message"), [
    (None, "no_fly_zones_geojson: z.geojson: no such file"),
    ("{not json", "no_fly_zones_geojson: z.geojson: invalid JSON"),
    ([_feature({"type": "LineString", "coordinates": [[-1.9, 51.3], [-1.8, 51.3]]})],
     "z.geojson: feature 0: geometry type 'LineString' is not a zone"),
    ([_feature({"type": "Point", "coordinates": [-1.8, 51.3]}, radius_m=500),
      _feature({"type": "Point", "coordinates": [-1.8, 51.3]}, name="P")],
     "z.geojson: feature 1: a Point needs a positive radius_m property"),
    ([_feature({"type": "Polygon", "coordinates": [_square(-1.95, 51.25, 0.05),
                                                   _square(-1.94, 51.26)]})],
     "z.geojson: feature 0: polygons with holes are not supported"),
    ([_feature({"type": "Point", "coordinates": [51.3, -91.0]}, radius_m=5)],
     "z.geojson: feature 0: latitude -91.0 outside [-90, 90] (positions are [lon, lat])"),
    ([], "z.geojson: no features"),
])
def test_geojson_errors_name_file_and_feature(tmp_path: Path, minimal: dict[str, Any],
                                              content: Any, message: str) -> None:
    data = _geo(minimal)
    data["no_fly_zones_geojson"] = "z.geojson"
    if isinstance(content, str):
        (tmp_path / "z.geojson").write_text(content)
    elif content is not None:
        _with_zones(tmp_path, data, content)
    msg = _err(data, base_dir=tmp_path)
    assert message in msg
    assert "\n" not in msg


def test_geojson_needs_origin(tmp_path: Path, minimal: dict[str, Any]) -> None:
    data = _with_zones(tmp_path, minimal, [
        _feature({"type": "Point", "coordinates": [-1.8, 51.3]}, radius_m=500)])
    assert "no_fly_zones_geojson: needs origin" in _err(data, base_dir=tmp_path)


def test_resolved_zones_do_not_read_the_file_again(tmp_path: Path,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    copy = tmp_path / "geo"
    shutil.copytree(EXAMPLE, copy)
    scn = load_scenario(copy / "scenario.toml")
    (copy / "zones.geojson").unlink()
    monkeypatch.chdir(tmp_path)
    again = parse_scenario(json.loads(json.dumps(scn.model_dump(mode="json"))))
    assert again == scn
    assert again.no_fly_zones_geojson == "zones.geojson"
    assert again.with_overrides(duration_s=60).no_fly_zones == scn.no_fly_zones
    with pytest.raises(ScenarioError, match="zones.geojson: no such file"):
        load_scenario(copy / "scenario.toml")


@pytest.mark.slow
def test_example_runs_and_its_scenario_json_reproduces_it_elsewhere(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    from hmpc.app.cli import main

    copy = tmp_path / "geo"
    shutil.copytree(EXAMPLE, copy)
    run = tmp_path / "run"
    assert main(["run", str(copy / "scenario.toml"), "--out", str(run), "--no-plots",
                 "--quiet"]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["nfz_intrusions"] == 0
    assert all(e["first_detection_s"] is not None for e in summary["emitters"])
    resolved = json.loads((run / "scenario.json").read_text())
    assert resolved["origin"]["lat_deg"] == 51.2
    assert resolved["no_fly_zones_geojson"] == "zones.geojson"
    assert resolved["uavs"][0]["lat_deg"] == 51.2 and "x" in resolved["uavs"][0]
    # Move the run directory away and delete the GeoJSON: scenario.json alone reproduces it.
    moved = tmp_path / "elsewhere" / "run"
    moved.parent.mkdir()
    run.rename(moved)
    shutil.rmtree(copy)
    again = tmp_path / "again"
    assert main(["run", str(moved / "scenario.json"), "--out", str(again), "--no-plots",
                 "--quiet"]) == 0
    second = json.loads((again / "summary.json").read_text())
    for s in (summary, second):
        s.pop("wall_time_s")
    assert second == summary
    for name in ("uavs", "emitters", "tracks", "detections"):
        assert pq.read_table(moved / f"{name}.parquet").equals(
            pq.read_table(again / f"{name}.parquet")), name


def test_a_uav_start_may_be_a_course_from_true_north() -> None:
    """``course_deg`` (deg from true north at the start, clockwise) resolves the model's
    ``heading_deg`` (from +x, east, counter-clockwise): course 0 is heading 90 at the
    origin, turned by the meridian convergence elsewhere; scenario.json keeps both, and a
    local scenario or a disagreeing heading is refused, naming the field."""
    import math

    from hmpc.core.geodesy import course_at

    base = {"name": "c", "duration_s": 60.0, "origin": {"lat_deg": 51.2, "lon_deg": -1.9},
            "emitters": [{"id": 1, "x": 0.0, "y": 30000.0}]}
    uavs = [{"id": 1, "x": 0.0, "y": 0.0, "course_deg": 0.0},
            {"id": 2, "x": 30000.0, "y": 0.0, "course_deg": 90.0}]
    scn = parse_scenario({**base, "uavs": uavs})
    assert math.isclose(scn.uavs[0].heading_deg, 90.0, abs_tol=1e-9)
    h2 = scn.uavs[1].heading_deg
    assert 0.3 < h2 < 0.4  # east at 30 km east of the origin: the plane's +x turned
    assert math.isclose(float(course_at(math.radians(h2), 30000.0, 0.0, 51.2, -1.9)), 90.0,
                        abs_tol=1e-9)
    again = parse_scenario(scn.model_dump(mode="json"))
    assert again == scn and again.uavs[1].course_deg == 90.0
    with pytest.raises(ScenarioError, match=r"uavs\[0\].course_deg: a course from true north "
                                            "needs origin"):
        parse_scenario({**{k: v for k, v in base.items() if k != "origin"}, "uavs": uavs})
    with pytest.raises(ScenarioError, match=r"uavs\[1\].heading_deg: 45.0 deg disagrees"):
        parse_scenario({**base, "uavs": [uavs[0], {**uavs[1], "heading_deg": 45.0}]})
