"""``hmpc export``: GeoJSON in [lon, lat] that converts back to the run, CZML, CSV."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pymap3d
import pytest
from shapely.geometry import Polygon, shape

import hmpc
from hmpc.app.cli import main
from hmpc.config.load import load_scenario, parse_scenario
from hmpc.io.columns import header
from hmpc.io.export import CHI2_95_2DOF, RING_VERTICES, circle_ring, ellipse_ring

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "geodetic" / "scenario.toml"
ORIGIN = (51.2, -1.9, 0.0)
#: GeoJSON rounds to 1e-6 deg: at most 0.5e-6 deg of latitude (0.056 m) and of longitude
#: (0.035 m at 51 deg) from the point, so 0.07 m in all; the tolerance of a round trip.
ROUNDED_M = 0.07


@pytest.fixture(scope="module")
def geo_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The geodetic example, 60 s, exact planner (fast; its scenario has an origin)."""
    out = tmp_path_factory.mktemp("geo") / "run"
    scn = load_scenario(EXAMPLE).with_overrides(duration_s=60, **{"planner.name": "exact"})
    hmpc.simulate(scn).write(out, plots=False)
    return out


@pytest.fixture(scope="module")
def local_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """thesis-4.4.4, 120 s: local metres only."""
    out = tmp_path_factory.mktemp("local") / "run"
    scn = load_scenario("thesis-4.4.4").with_overrides(duration_s=120)
    hmpc.simulate(scn).write(out, plots=False)
    return out


def _export(run: Path, *args: str) -> int:
    return main(["export", str(run), *args])


def _local(lon_lat: Any, origin: tuple[float, float, float] = ORIGIN) -> np.ndarray:
    a = np.asarray(lon_lat, float).reshape(-1, 2)
    e, n, _ = pymap3d.geodetic2enu(a[:, 1], a[:, 0], 0.0, *origin)
    return np.column_stack([e, n])


def _signed_area(ring: np.ndarray) -> float:
    x, y = ring[:, 0], ring[:, 1]
    return float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]) / 2)


def test_rings_closed_ccw_and_the_ellipse_is_the_95_percent_contour() -> None:
    c = circle_ring(100.0, -50.0, 2000.0)
    assert len(c) == RING_VERTICES + 1 and np.array_equal(c[0], c[-1])
    np.testing.assert_allclose(np.hypot(c[:, 0] - 100, c[:, 1] + 50), 2000.0, rtol=1e-12)
    assert _signed_area(c) > 0
    rot = np.radians(30.0)
    r = np.array([[np.cos(rot), -np.sin(rot)], [np.sin(rot), np.cos(rot)]])
    p = r @ np.diag([400.0**2, 100.0**2]) @ r.T
    ring = ellipse_ring(10.0, 20.0, p[0, 0], p[0, 1], p[1, 1])
    d = ring - [10.0, 20.0]
    np.testing.assert_allclose(np.einsum("ij,jk,ik->i", d, np.linalg.inv(p), d), 5.991,
                               rtol=1e-3)
    assert np.hypot(*d.T).max() == pytest.approx(np.sqrt(CHI2_95_2DOF) * 400.0, rel=1e-9)
    assert np.hypot(*d.T).min() == pytest.approx(np.sqrt(CHI2_95_2DOF) * 100.0, rel=1e-9)
    assert np.array_equal(ring[0], ring[-1]) and _signed_area(ring) > 0
    flipped = ellipse_ring(0.0, 0.0, p[0, 0], -p[0, 1], p[1, 1])
    assert _signed_area(flipped) > 0


def test_geojson_is_rfc7946_and_converts_back_to_the_run(geo_run: Path) -> None:
    out = geo_run.parent / "run.geojson"
    assert _export(geo_run, "--format", "geojson", "--out", str(out)) == 0
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection"
    feats = doc["features"]
    kinds = [f["properties"]["kind"] for f in feats]
    assert kinds.count("uav-track") == 4 and kinds.count("zone") == 2
    assert kinds.count("emitter-truth") == 2
    assert kinds.count("emitter-estimate") == kinds.count("error-ellipse-95") >= 1
    assert kinds.count("estimate-track") == kinds.count("emitter-estimate")
    for f in feats:
        g = f["geometry"]
        pts = np.asarray(g["coordinates"], float).reshape(-1, 2)
        assert np.all(np.abs(pts[:, 0]) <= 180) and np.all(np.abs(pts[:, 1]) <= 90)
        # [lon, lat]: the example lies within 0.3 deg of (51.2 N, 1.9 W) (a track's first
        # estimates, at the range prior, within 0.5 deg)
        box = 0.5 if f["properties"]["kind"] == "estimate-track" else 0.3
        assert np.all(np.abs(pts[:, 0] + 1.9) < box) and np.all(np.abs(pts[:, 1] - 51.2) < box)
        assert np.all(np.round(pts, 6) == pts)  # 1e-6 deg
        if g["type"] == "Polygon":
            ring = np.asarray(g["coordinates"][0])
            assert np.array_equal(ring[0], ring[-1]) and len(ring) >= 4
            assert _signed_area(ring) > 0  # counter-clockwise (right-hand rule)
            assert shape(g).is_valid
    uavs = pq.read_table(geo_run / "uavs.parquet").to_pydict()
    rows = [k for k, u in enumerate(uavs["uav"]) if u == 1]
    track = next(f for f in feats if f["properties"].get("uav") == 1)
    assert track["geometry"]["type"] == "LineString"
    assert track["properties"]["times_s"] == [uavs["t"][k] for k in rows]
    back = _local(track["geometry"]["coordinates"])
    np.testing.assert_allclose(back[0], [uavs["x"][rows[0]], uavs["y"][rows[0]]],
                               atol=ROUNDED_M, rtol=0)
    np.testing.assert_allclose(back, np.column_stack([[uavs["x"][k] for k in rows],
                                                      [uavs["y"][k] for k in rows]]),
                               atol=ROUNDED_M, rtol=0)
    scn = json.loads((geo_run / "scenario.json").read_text())
    zones = {f["properties"]["name"]: f for f in feats if f["properties"]["kind"] == "zone"}
    poly = _local(zones["range danger area"]["geometry"]["coordinates"])
    local = np.asarray(scn["no_fly_zones"][0]["polygons"][0])
    assert _signed_area(np.vstack([local, local[:1]])) > 0  # given counter-clockwise: kept
    # the same polygon (the union may start its ring at another vertex)
    assert Polygon(poly).symmetric_difference(Polygon(local)).area < ROUNDED_M * Polygon(
        local).length
    circ = scn["no_fly_zones"][1]["circles"][0]
    mast = _local(zones["mast"]["geometry"]["coordinates"])
    np.testing.assert_allclose(np.hypot(mast[:, 0] - circ["x"], mast[:, 1] - circ["y"]),
                               circ["radius"], atol=ROUNDED_M, rtol=0)


def test_geojson_ellipses_match_the_final_covariance(geo_run: Path) -> None:
    out = geo_run.parent / "e.geojson"
    assert _export(geo_run, "--out", str(out)) == 0  # geojson is the default format
    feats = json.loads(out.read_text())["features"]
    trk = pq.read_table(geo_run / "tracks.parquet").to_pydict()
    for ell in (f for f in feats if f["properties"]["kind"] == "error-ellipse-95"):
        e = ell["properties"]["emitter"]
        k = max((j for j, v in enumerate(trk["emitter"]) if v == e), key=lambda j: trk["t"][j])
        p = np.array([[trk["pxx"][k], trk["pxy"][k]], [trk["pxy"][k], trk["pyy"][k]]])
        semi = np.sqrt(5.991 * np.linalg.eigvalsh(p))
        d = np.hypot(*(_local(ell["geometry"]["coordinates"]) - [trk["x"][k], trk["y"][k]]).T)
        assert d.max() == pytest.approx(semi[1], rel=1e-3)
        assert d.min() == pytest.approx(semi[0], rel=1e-3)
        est = next(f for f in feats if f["properties"]["kind"] == "emitter-estimate"
                   and f["properties"]["emitter"] == e)
        np.testing.assert_allclose(_local(est["geometry"]["coordinates"])[0],
                                   [trk["x"][k], trk["y"][k]], atol=ROUNDED_M, rtol=0)


def test_geojson_zone_is_one_valid_union_with_rfc7946_winding(tmp_path: Path) -> None:
    """Issue 32: a zone of three overlapping circles is one Polygon (not three overlapping
    ones), a zone of two disjoint circles one MultiPolygon, and a frame of four bars one
    Polygon with a clockwise hole; every geometry valid for shapely, exterior rings
    counter-clockwise (RFC 7946), areas as the local union's."""
    from shapely.ops import unary_union

    from hmpc.io.export import circle_ring, read_run_dir, to_geojson

    scn = load_scenario("thesis-5.5").model_dump(mode="json")
    scn["no_fly_zones"].append({"name": "pair", "circles": [
        {"x": 60000.0, "y": 0.0, "radius": 1000.0}, {"x": 70000.0, "y": 0.0, "radius": 1000.0}],
        "polygons": []})
    bars = [[[0.0, 50000.0], [4000.0, 50000.0], [4000.0, 51000.0], [0.0, 51000.0]],
            [[3000.0, 50000.0], [4000.0, 50000.0], [4000.0, 54000.0], [3000.0, 54000.0]],
            [[0.0, 53000.0], [4000.0, 53000.0], [4000.0, 54000.0], [0.0, 54000.0]],
            [[0.0, 50000.0], [1000.0, 50000.0], [1000.0, 54000.0], [0.0, 54000.0]]]
    scn["no_fly_zones"].append({"name": "frame", "circles": [], "polygons": bars})
    hmpc.simulate(parse_scenario(scn).with_overrides(duration_s=20.0)).write(
        tmp_path / "r", plots=False)
    doc = to_geojson(read_run_dir(tmp_path / "r"), ORIGIN)
    zones = {f["properties"]["name"]: f for f in doc["features"]
             if f["properties"]["kind"] == "zone"}
    assert zones["NFZ1"]["geometry"]["type"] == "Polygon"
    assert zones["NFZ1"]["properties"]["parts"] == 3
    assert zones["pair"]["geometry"]["type"] == "MultiPolygon"
    assert len(zones["pair"]["geometry"]["coordinates"]) == 2
    frame = zones["frame"]["geometry"]
    assert frame["type"] == "Polygon" and len(frame["coordinates"]) == 2  # a hole
    for f in zones.values():
        g = f["geometry"]
        assert shape(g).is_valid
        polys = [g["coordinates"]] if g["type"] == "Polygon" else g["coordinates"]
        for rings in polys:
            assert _signed_area(np.asarray(rings[0])) > 0
            assert all(_signed_area(np.asarray(h)) < 0 for h in rings[1:])
    local = Polygon(_local(np.asarray(frame["coordinates"][0])),
                    [_local(np.asarray(frame["coordinates"][1]))])
    assert local.area == pytest.approx(16e6 - 4e6, rel=1e-4)  # 4 x 4 km less the 2 x 2 km
    nfz1 = [c for z in scn["no_fly_zones"] if z["name"] == "NFZ1" for c in z["circles"]]
    union = unary_union([Polygon(circle_ring(c["x"], c["y"], c["radius"])) for c in nfz1])
    back = Polygon(_local(np.asarray(zones["NFZ1"]["geometry"]["coordinates"][0])))
    assert back.area == pytest.approx(union.area, rel=1e-4)


def test_geojson_estimate_track_is_every_recorded_estimate(geo_run: Path) -> None:
    out = geo_run.parent / "est.geojson"
    assert _export(geo_run, "--out", str(out)) == 0
    feats = json.loads(out.read_text())["features"]
    trk = pq.read_table(geo_run / "tracks.parquet").to_pydict()
    for f in (f for f in feats if f["properties"]["kind"] == "estimate-track"):
        e = f["properties"]["emitter"]
        rows = sorted((j for j, v in enumerate(trk["emitter"]) if v == e),
                      key=lambda j: trk["t"][j])
        assert f["properties"]["times_s"] == [trk["t"][j] for j in rows]
        assert f["properties"]["pxx_m2"] == [trk["pxx"][j] for j in rows]
        np.testing.assert_allclose(_local(f["geometry"]["coordinates"]),
                                   [[trk["x"][j], trk["y"][j]] for j in rows],
                                   atol=ROUNDED_M, rtol=0)


def test_czml_document_first_and_positions_are_quadruples(geo_run: Path) -> None:
    out = geo_run.parent / "run.czml"
    assert _export(geo_run, "--format", "czml", "--out", str(out),
                   "--epoch", "2025-06-01T12:00:00Z") == 0
    packets = json.loads(out.read_text())
    doc = packets[0]
    assert doc["id"] == "document" and doc["version"] == "1.0"
    assert doc["clock"]["interval"] == "2025-06-01T12:00:00Z/2025-06-01T12:01:00Z"
    ids = [p["id"] for p in packets]
    assert len(ids) == len(set(ids))
    assert {"uav-1", "uav-4", "emitter-1-truth", "emitter-2-truth"} <= set(ids)
    zones = [p for p in packets if "polygon" in p and p["properties"]["kind"] == "zone"]
    assert len(zones) == 2 and all(z["polygon"]["extrudedHeight"] == 2000.0 for z in zones)
    assert "description" not in doc  # the epoch was given
    uavs = pq.read_table(geo_run / "uavs.parquet").to_pydict()
    uav1 = next(p for p in packets if p["id"] == "uav-1")
    assert uav1["position"]["epoch"] == "2025-06-01T12:00:00Z"
    q = np.asarray(uav1["position"]["cartographicDegrees"]).reshape(-1, 4)
    assert len(q) == uavs["uav"].count(1) and np.all(np.diff(q[:, 0]) > 0)
    assert np.all(q[:, 3] == 1000.0) and np.all(np.abs(q[:, 2] - 51.2) < 0.3)  # the default
    k = uavs["uav"].index(1)
    assert q[0, 0] == uavs["t"][k]
    np.testing.assert_allclose(_local(q[0, 1:3])[0], [uavs["x"][k], uavs["y"][k]], atol=1e-3,
                               rtol=0)


def test_czml_as_cesium_expects_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 32: UAVs at their altitude_m (1000 m by default) in a colour each, oriented
    along their velocity; zones extruded; the error ellipse as contiguous, ordered
    intervals each matching the covariance at its start; the scenario's epoch, and a note
    (stderr and the document's description) where there is none."""
    scn = load_scenario(EXAMPLE).with_overrides(duration_s=120, **{"planner.name": "exact"})
    data = scn.model_dump(mode="json")
    data["uavs"][0]["altitude_m"] = 500.0
    data["epoch"] = "2025-06-01T12:00:00Z"
    run = tmp_path / "r"
    hmpc.simulate(parse_scenario(data)).write(run, plots=False)
    out = tmp_path / "r.czml"
    assert _export(run, "--format", "czml", "--out", str(out)) == 0
    assert "placeholder" not in capsys.readouterr().err
    packets = json.loads(out.read_text())
    doc = packets[0]
    assert doc["id"] == "document" and doc["clock"]["currentTime"] == "2025-06-01T12:00:00Z"
    uavs = [p for p in packets if p.get("properties", {}).get("kind") == "uav-track"]
    heights = {p["properties"]["uav"]: np.asarray(
        p["position"]["cartographicDegrees"]).reshape(-1, 4)[:, 3] for p in uavs}
    first = data["uavs"][0]["id"]
    assert np.all(heights[first] == 500.0)
    assert all(np.all(h == 1000.0) for u, h in heights.items() if u != first)
    colours = [tuple(p["point"]["color"]["rgba"]) for p in uavs]
    assert len(set(colours)) == len(colours)
    assert all(p["orientation"]["velocityReference"] == f"{p['id']}#position" for p in uavs)
    zones = [p for p in packets if p.get("properties", {}).get("kind") == "zone"]
    assert zones and all(z["polygon"]["extrudedHeight"] == 2000.0 for z in zones)
    trk = pq.read_table(run / "tracks.parquet").to_pydict()
    for ell in (p for p in packets if p.get("properties", {}).get("kind") == "error-ellipse-95"):
        shapes = ell["polygon"]["positions"]
        starts = [s_["interval"].split("/")[0] for s_ in shapes]
        stops = [s_["interval"].split("/")[1] for s_ in shapes]
        assert starts == sorted(starts) and stops[:-1] == starts[1:]  # contiguous, ordered
        assert ell["availability"].split("/")[0] == starts[0]
        # the first ellipse is the first estimate's 95 % contour
        e = ell["properties"]["emitter"]
        k = min((j for j, v in enumerate(trk["emitter"]) if v == e), key=lambda j: trk["t"][j])
        p = np.array([[trk["pxx"][k], trk["pxy"][k]], [trk["pxy"][k], trk["pyy"][k]]])
        pts = _local(np.asarray(shapes[0]["cartographicDegrees"]).reshape(-1, 3)[:, :2])
        d = pts - [trk["x"][k], trk["y"][k]]
        np.testing.assert_allclose(np.einsum("ij,jk,ik->i", d, np.linalg.inv(p), d),
                                   CHI2_95_2DOF, rtol=1e-4)
    del data["epoch"]
    hmpc.simulate(parse_scenario(data).with_overrides(duration_s=20)).write(
        tmp_path / "n", plots=False)
    assert _export(tmp_path / "n", "--format", "czml", "--out", str(tmp_path / "n.czml")) == 0
    assert "placeholder" in capsys.readouterr().err
    assert "placeholder" in json.loads((tmp_path / "n.czml").read_text())[0]["description"]


def test_scenario_epoch_must_be_iso_with_a_zone() -> None:
    base = load_scenario("thesis-4.6.1")
    with pytest.raises(hmpc.ScenarioError, match="epoch: not an ISO 8601 time"):
        base.with_overrides(epoch="noon")
    with pytest.raises(hmpc.ScenarioError, match="has no time zone"):
        base.with_overrides(epoch="2026-06-01T12:00:00")


def test_csv_has_every_row(local_run: Path, tmp_path: Path) -> None:
    assert _export(local_run, "--format", "csv", "--out", str(tmp_path / "csv")) == 0
    for name in ("uavs", "emitters", "tracks", "detections", "commands"):
        table = pq.read_table(local_run / f"{name}.parquet")
        with (tmp_path / "csv" / f"{name}.csv").open() as f:
            rows = list(csv.reader(f))
        assert rows[0] == header(name, table.column_names)  # with units: t_s, x_m, ...
        assert len(rows) - 1 == table.num_rows > 0
    assert _export(local_run, "--format", "csv") == 0  # default: DIR/export/
    assert (local_run / "export" / "tracks.csv").stat().st_size > 1000


def test_a_local_run_needs_an_origin(local_run: Path, tmp_path: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "x.geojson"
    assert _export(local_run, "--out", str(out)) == 2
    assert "needs --origin LAT,LON" in capsys.readouterr().err
    assert not out.exists()
    assert _export(local_run, "--format", "czml", "--out", str(tmp_path / "x.czml")) == 2
    assert _export(local_run, "--out", str(out), "--origin", "47.0,8.0") == 0
    feats = json.loads(out.read_text())["features"]
    uavs = pq.read_table(local_run / "uavs.parquet").to_pydict()
    track = next(f for f in feats if f["properties"].get("uav") == uavs["uav"][0])
    np.testing.assert_allclose(_local(track["geometry"]["coordinates"][0], (47.0, 8.0, 0.0))[0],
                               [uavs["x"][0], uavs["y"][0]], atol=ROUNDED_M, rtol=0)


@pytest.mark.parametrize(("args", "message"), [
    (["--origin", "north"], "--origin: expected LAT,LON"),
    (["--origin", "95,0"], "--origin: latitude 95.0 outside [-90, 90]"),
    (["--origin", "50,-1.9"], "disagrees with the scenario's origin"),
    (["--format", "czml", "--epoch", "yesterday"], "--epoch: not an ISO 8601 time"),
])
def test_bad_arguments_exit_2(geo_run: Path, args: list[str], message: str,
                              capsys: pytest.CaptureFixture[str]) -> None:
    assert _export(geo_run, *args) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_bad_dir_exits_2(tmp_path: Path, geo_run: Path,
                         capsys: pytest.CaptureFixture[str]) -> None:
    assert _export(tmp_path / "missing") == 2
    assert "no such directory" in capsys.readouterr().err
    assert _export(tmp_path) == 2
    assert "not a run directory" in capsys.readouterr().err
    assert _export(geo_run, "--out", str(tmp_path)) == 2
    assert "is a directory" in capsys.readouterr().err


def test_geojson_bearing_lines_are_the_detections(geo_run: Path) -> None:
    """Issue 32: ``--bearing-lines`` adds each detection's line of bearing, from the UAV's
    true position along the measured bearing to the detection range; without it none."""
    plain = geo_run.parent / "plain.geojson"
    assert _export(geo_run, "--out", str(plain)) == 0
    assert not any(f["properties"]["kind"] == "bearing-line"
                   for f in json.loads(plain.read_text())["features"])
    out = geo_run.parent / "lines.geojson"
    assert _export(geo_run, "--bearing-lines", "--out", str(out)) == 0
    lines = [f for f in json.loads(out.read_text())["features"]
             if f["properties"]["kind"] == "bearing-line"]
    det = pq.read_table(geo_run / "detections.parquet").to_pydict()
    assert len(lines) == len(det["t"]) > 20
    length = load_scenario(EXAMPLE).sensor.detection_range_m
    for k, f in enumerate(lines):
        p = f["properties"]
        assert (p["uav"], p["emitter"], p["t_s"]) == (det["uav"][k], det["emitter"][k],
                                                     det["t"][k])
        assert shape(f["geometry"]).is_valid
        a, b = _local(f["geometry"]["coordinates"])
        assert np.hypot(*(a - [det["uav_x"][k], det["uav_y"][k]])) < ROUNDED_M
        assert np.hypot(*(b - a)) == pytest.approx(length, abs=2 * ROUNDED_M)
        # the direction to rounding: 2 x 0.07 m across the detection range
        d = np.arctan2(b[1] - a[1], b[0] - a[0]) - det["bearing"][k]
        assert abs(np.angle(np.exp(1j * d))) < 2 * ROUNDED_M / length
