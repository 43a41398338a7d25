"""hmpc view: the replay page's data, its self-containment, and the page in headless Chromium."""

from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

import hmpc
from hmpc.app.cli import main
from hmpc.io.view import (
    MAX_STEPS,
    RunDirError,
    default_steps,
    replay_data,
    replay_html,
    sample_grid,
    write_replay,
)
from hmpc.metrics import metrics

DATA_RE = re.compile(r'<script type="application/json" id="hmpc-data">(.*?)</script>', re.S)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any]:
    """A 150 s run of thesis-4.6.1 (4 UAVs, 2 moving emitters, a zone): UAVs move ~4.5 km."""
    scn = hmpc.load_scenario("thesis-4.6.1").with_overrides(duration_s=150.0)
    res = hmpc.simulate(scn)
    out = tmp_path_factory.mktemp("view") / "run"
    res.write(out, plots=False)
    return out, res


def _uavs(folder: Path) -> dict[str, np.ndarray]:
    tab = pq.read_table(folder / "uavs.parquet")
    return {c: tab.column(c).to_numpy(zero_copy_only=False) for c in tab.column_names}


def _truth_position(u: dict[str, np.ndarray], uid: int, t: float) -> tuple[float, float]:
    """Recorded UAV position (m) at time t (s), linear between samples."""
    sel = u["uav"] == uid
    return (float(np.interp(t, u["t"][sel], u["x"][sel])),
            float(np.interp(t, u["t"][sel], u["y"][sel])))


# -- the grid --------------------------------------------------------------------------------

def test_sample_grid_keeps_all_or_thins_evenly() -> None:
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.1, 1.0, 5000))
    assert np.array_equal(sample_grid(t[:40], 40), np.arange(40))
    idx = sample_grid(t, 200)
    assert len(idx) <= 200 and idx[0] == 0 and idx[-1] == len(t) - 1
    assert np.all(np.diff(idx) > 0)
    gaps = np.diff(t[idx])
    step = (t[-1] - t[0]) / 199
    assert gaps.max() < step + 2.0 and gaps.min() > step - 2.0  # nearest of 0.1-1 s samples
    with pytest.raises(ValueError, match="max_steps"):
        sample_grid(t, 1)


def test_default_steps_shrink_for_large_teams() -> None:
    assert default_steps(4) == default_steps(16) == MAX_STEPS == 3000
    assert default_steps(64) == 750  # 48000 UAV samples
    assert default_steps(1000) == 500


# -- the embedded data -----------------------------------------------------------------------

def test_page_data_matches_the_tables(run_dir: tuple[Path, Any]) -> None:
    folder, res = run_dir
    data = replay_data(folder)
    u = _uavs(folder)
    times = np.unique(u["t"])
    assert len(data["t"]) == len(times)  # 150 s at ~1 s: nothing thinned
    np.testing.assert_allclose(data["t"], times, atol=5e-4)
    assert [d["id"] for d in data["uavs"]] == [1, 2, 3, 4]
    for d in data["uavs"]:
        sel = u["uav"] == d["id"]
        np.testing.assert_allclose(d["x"], u["x"][sel], atol=0.051)
        np.testing.assert_allclose(d["y"], u["y"][sel], atol=0.051)
        np.testing.assert_allclose(d["heading"], u["heading"][sel], atol=5.1e-4)
        recorded = [None if np.isnan(a) else int(a) for a in u["assigned_emitter"][sel]]
        assert d["assigned"] == recorded
    assert any(a is not None for d in data["uavs"] for a in d["assigned"])
    # position errors: those of metrics.error_curves, at the same sample times
    curves = metrics.error_curves(res.recording)
    trk = {c: np.asarray(v) for c, v in res.tables()["tracks"].to_pydict().items()}
    grid = times  # unrounded (the page's times are rounded to 1 ms)
    for e in data["emitters"]:
        c = curves[e["id"]]
        assert len(c.t) > 50
        np.testing.assert_allclose(e["error_t"], c.t, atol=5e-4)
        np.testing.assert_allclose(e["error"], c.error, rtol=6e-4)
        # the map's estimate: the latest track row (update or sample) at each grid time
        mine = np.flatnonzero(trk["emitter"] == e["id"])
        first = trk["t"][mine[0]]
        for j in range(0, len(grid), 7):
            if grid[j] < first - 1e-3:
                assert e["est"]["x"][j] is None
                continue
            row = mine[np.flatnonzero(trk["t"][mine] <= grid[j] + 1e-9)[-1]]
            assert e["est"]["x"][j] == pytest.approx(trk["x"][row], abs=0.051)
            for name in ("pxx", "pxy", "pyy"):
                assert e["est"][name][j] == pytest.approx(trk[name][row], rel=1e-5)
    assert data["zones"][0]["name"] and data["zones"][0]["circles"]
    assert data["meta"]["scenario"] == "thesis-4.6.1"
    assert data["meta"]["threshold_m"] == 500.0


def test_thinned_grid_holds_recorded_values(run_dir: tuple[Path, Any]) -> None:
    folder, _ = run_dir
    data = replay_data(folder, max_steps=20)
    u = _uavs(folder)
    assert 10 < len(data["t"]) <= 20
    assert data["meta"]["steps_recorded"] == len(np.unique(u["t"]))
    for d in data["uavs"]:
        sel = u["uav"] == d["id"]
        for t, x, y in zip(data["t"], d["x"], d["y"], strict=True):
            row = np.flatnonzero(sel & np.isclose(u["t"], t, atol=5e-4))
            assert len(row) == 1
            assert (x, y) == pytest.approx((u["x"][row[0]], u["y"][row[0]]), abs=0.051)


def test_html_is_self_contained(run_dir: tuple[Path, Any]) -> None:
    folder, _ = run_dir
    page = replay_html(replay_data(folder))
    assert not re.search(r"<script[^>]*\ssrc\s*=", page, re.I)
    assert not re.search(r"<link\b", page, re.I)
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", page, re.I)
    assert not re.search(r"https?://", page)  # no URL at all: nothing to fetch
    assert not re.search(r"@import|url\(", page)
    blob = DATA_RE.search(page)
    assert blob is not None
    assert json.loads(blob.group(1)) == json.loads(json.dumps(replay_data(folder)))


def test_data_cannot_close_its_script_element(run_dir: tuple[Path, Any]) -> None:
    folder, _ = run_dir
    data = replay_data(folder)
    data["meta"]["description"] = "a </script><script>alert(1)</script> zone"
    page = replay_html(data)
    blob = DATA_RE.search(page)
    assert blob is not None
    assert json.loads(blob.group(1))["meta"]["description"] == data["meta"]["description"]
    assert page.lower().count("</script") == 2


# -- the command -----------------------------------------------------------------------------

def test_cli_writes_default_and_out(run_dir: tuple[Path, Any], tmp_path: Path,
                                    capsys: pytest.CaptureFixture[str]) -> None:
    folder, _ = run_dir
    assert main(["view", str(folder)]) == 0
    assert (folder / "replay.html").is_file()
    assert "replay.html" in capsys.readouterr().out
    out = tmp_path / "r.html"
    assert main(["view", str(folder), "--out", str(out)]) == 0
    assert out.read_text(encoding="utf-8") == (folder / "replay.html").read_text("utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]  # no temporary left


def test_cli_bad_dir_exits_2_naming_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                       ) -> None:
    missing = tmp_path / "nope"
    assert main(["view", str(missing)]) == 2
    err = capsys.readouterr().err
    assert "DIR" in err and str(missing) in err and "Traceback" not in err
    (tmp_path / "scenario.json").write_text("{}")
    assert main(["view", str(tmp_path)]) == 2
    assert "summary.json is missing" in capsys.readouterr().err
    with pytest.raises(RunDirError, match="not a directory"):
        write_replay(tmp_path / "scenario.json")


def test_cli_bad_out_and_max_steps(run_dir: tuple[Path, Any], tmp_path: Path,
                                   capsys: pytest.CaptureFixture[str]) -> None:
    folder, _ = run_dir
    assert main(["view", str(folder), "--out", str(tmp_path / "no" / "r.html")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["view", str(folder), "--out", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert main(["view", str(folder), "--max-steps", "1"]) == 2
    assert "--max-steps" in capsys.readouterr().err


# -- the page in a real browser --------------------------------------------------------------

CHROME_ARGS = ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
               "--disable-background-networking", "--disable-component-update",
               "--disable-sync", "--no-first-run", "--window-size=1280,900"]


def _browser_paths() -> tuple[str, str]:
    """(chromium, chromedriver); skips when absent, unless HMPC_REQUIRE_BROWSER=1 (CI)."""
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium is None or driver is None:
        why = "chromium and chromedriver are needed (apt-get install chromium chromium-driver)"
        if os.environ.get("HMPC_REQUIRE_BROWSER") == "1":
            pytest.fail(why)
        pytest.skip(why)
    return chromium, driver


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Any:
    chromium, driver_path = _browser_paths()
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        if os.environ.get("HMPC_REQUIRE_BROWSER") == "1":
            pytest.fail("selenium is needed (pip install -e '.[test]')")
        pytest.skip("selenium is not installed")
    opts = webdriver.ChromeOptions()
    for arg in CHROME_ARGS:
        opts.add_argument(arg)
    opts.add_argument(f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}")
    opts.binary_location = chromium
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    # An explicit driver path: Selenium Manager (which could download) is never run.
    drv = webdriver.Chrome(service=Service(driver_path), options=opts)
    try:
        yield drv
    finally:
        drv.quit()


def _set_slider(drv: Any, t: float) -> None:
    drv.execute_script("var s = document.getElementById('slider'); s.value = arguments[0];"
                       "s.dispatchEvent(new Event('input', {bubbles: true}));", t)


@pytest.mark.slow
def test_page_in_headless_chromium(run_dir: tuple[Path, Any], browser: Any,
                                   tmp_path: Path) -> None:
    import matplotlib.image as mpimg
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    folder, _ = run_dir
    page = write_replay(folder, tmp_path / "replay.html")
    browser.get(page.resolve().as_uri())
    WebDriverWait(browser, 20).until(
        lambda d: d.execute_script("return !!(window.hmpcReplay && hmpcReplay.ready)"))

    # nothing fetched, nothing logged as an error
    assert browser.execute_script("return performance.getEntriesByType('resource').length") == 0
    severe = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert severe == []

    # the slider moves the UAVs, to where uavs.parquet has them
    u = _uavs(folder)
    seen = {}
    for t in (20.0, 101.37):  # a sample time and a time between two samples
        _set_slider(browser, t)
        assert browser.execute_script("return hmpcReplay.time()") == pytest.approx(t)
        assert f"t = {t:.1f} s" in browser.find_element(By.ID, "clock").text
        got = browser.execute_script("return hmpcReplay.uavPositions()")
        assert [g[0] for g in got] == [1, 2, 3, 4]
        for uid, x, y in got:
            # recorded rows are kept whole (150 s): only the 0.1 m rounding differs
            assert (x, y) == pytest.approx(_truth_position(u, uid, t), abs=0.2)
        seen[t] = np.array([g[1:] for g in got])
    moved = np.hypot(*(seen[101.37] - seen[20.0]).T)
    assert np.all(moved > 1000.0)  # 30 m/s for 81 s

    # a real click on the slider drives the same path
    slider = browser.find_element(By.ID, "slider")
    ActionChains(browser).move_to_element_with_offset(
        slider, int(slider.size["width"] * 0.25), 0).click().perform()
    t_click = browser.execute_script("return hmpcReplay.time()")
    assert 0.6 * 150 < t_click < 0.9 * 150
    got = browser.execute_script("return hmpcReplay.uavPositions()")
    assert (got[0][1], got[0][2]) == pytest.approx(_truth_position(u, 1, t_click), abs=0.2)

    # play advances the time; pause stops it (at 10x the 150 s run lasts 14 s)
    _set_slider(browser, 10.0)
    browser.execute_script("document.getElementById('speed').value = '10'")
    browser.find_element(By.ID, "play").click()
    WebDriverWait(browser, 10).until(lambda d: d.execute_script("return hmpcReplay.time()") > 12)
    browser.find_element(By.ID, "play").click()
    assert browser.execute_script("return hmpcReplay.playing()") is False
    t_paused = browser.execute_script("return hmpcReplay.time()")
    assert 12 < t_paused < 150

    # the screenshot shows the scene: a varied map, and UAV 1's colour where UAV 1 is
    _set_slider(browser, 120.0)
    shot = tmp_path / "replay.png"
    assert browser.save_screenshot(str(shot))
    img = mpimg.imread(shot)[..., :3]
    ratio = img.shape[1] / browser.execute_script("return window.innerWidth")
    rect = browser.execute_script(
        "var r = document.getElementById('map').getBoundingClientRect();"
        "return [r.left, r.top, r.width, r.height];")
    x0, y0, w, h = (int(round(v * ratio)) for v in rect)
    assert w > 300 and h > 200
    area = img[y0 + 2:y0 + h - 2, x0 + 2:x0 + w - 2]
    colours = np.unique((area * 255).astype(np.uint8).reshape(-1, 3), axis=0)
    assert len(colours) > 50
    assert np.mean(np.any(area < 0.9, axis=-1)) > 0.02  # not a blank canvas
    x, y = browser.execute_script("return hmpcReplay.uavPositions()")[0][1:]
    px, py = browser.execute_script("return hmpcReplay.toPage(arguments[0], arguments[1])", x, y)
    near = img[int(py * ratio) - 1:int(py * ratio) + 2, int(px * ratio) - 1:int(px * ratio) + 2]
    blue = np.array([0x1F, 0x77, 0xB4]) / 255  # UAV 1's colour
    assert np.min(np.linalg.norm(near - blue, axis=-1)) < 0.15
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


def test_run_without_detections(minimal: dict[str, Any], write_json: Any,
                                tmp_path: Path) -> None:
    minimal["emitters"][0]["y"] = 300_000.0  # far beyond the 40 km detection range
    minimal["duration_s"] = 20.0
    res = hmpc.simulate(hmpc.load_scenario(write_json(minimal)))
    folder = res.write(tmp_path / "run", plots=False)
    data = replay_data(folder)
    (e,) = data["emitters"]
    assert e["error"] == [] and e["error_t"] == []
    assert all(v is None for v in e["est"]["x"])
    assert e["x"][0] == 0.0 and e["y"][0] == 300_000.0
    json.loads(DATA_RE.search(replay_html(data)).group(1))  # type: ignore[union-attr]


# -- the run record's layers (issue 32): rays, plan, range, inspect, telemetry, follow --------

def _open(browser: Any, folder: Path, tmp_path: Path) -> None:
    from selenium.webdriver.support.ui import WebDriverWait

    page = write_replay(folder, tmp_path / f"{folder.name}.html")
    browser.get(page.resolve().as_uri())
    WebDriverWait(browser, 20).until(
        lambda d: d.execute_script("return !!(window.hmpcReplay && hmpcReplay.ready)"))


def _js(browser: Any, script: str, *args: Any) -> Any:
    return browser.execute_script("return " + script, *args)


def _click_map(browser: Any, left: float, top: float) -> None:
    """A real mouse click on the map canvas at (left, top), CSS px from its top left."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    canvas = browser.find_element(By.ID, "map")
    r = _js(browser, "document.getElementById('map').getBoundingClientRect().toJSON()")
    ActionChains(browser).move_to_element_with_offset(  # offsets from the centre
        canvas, int(round(left - r["width"] / 2)),
        int(round(top - r["height"] / 2))).click().perform()


def _click_world(browser: Any, x: float, y: float) -> None:
    """A real mouse click on the map at world point (x, y), m."""
    px, py = _js(browser, "hmpcReplay.toPage(arguments[0], arguments[1])", x, y)
    r = _js(browser, "document.getElementById('map').getBoundingClientRect().toJSON()")
    _click_map(browser, px - r["left"], py - r["top"])


def _table(folder: Path, name: str) -> dict[str, Any]:
    return pq.read_table(folder / f"{name}.parquet").to_pydict()


@pytest.mark.slow
def test_rays_plan_and_range_layers(run_dir: tuple[Path, Any], browser: Any,
                                    tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    folder, res = run_dir
    _open(browser, folder, tmp_path)
    t = 100.0
    _js(browser, "hmpcReplay.setTime(arguments[0])", t)

    # bearing rays: the detections of the last 10 s, each from its UAV along its bearing
    det = _table(folder, "detections")
    want = sorted((u, e, round(b, 4)) for tt, u, e, b in zip(
        det["t"], det["uav"], det["emitter"], det["bearing"], strict=True) if t - 10 < tt <= t)
    rays = _js(browser, "hmpcReplay.drawn().rays")
    assert len(want) > 4
    assert sorted((r[0], r[1], round(r[3], 4)) for r in rays) == want
    _js(browser, "hmpcReplay.setLayer('rays', false)")
    assert _js(browser, "hmpcReplay.drawn().rays") == []
    _js(browser, "hmpcReplay.setLayer('rays', true)")

    # the plan in effect: plans.parquet's last step at or before t, each UAV's path
    plans = _table(folder, "plans")
    step = max(p for p, tt in zip(plans["plan"], plans["t"], strict=True) if tt <= t)
    want_plan = sorted((u, len(x), g) for p, u, x, g in zip(
        plans["plan"], plans["uav"], plans["path_x"], plans["target"], strict=True)
        if p == step and x is not None and len(x) >= 2)
    assert want_plan
    assert sorted(tuple(p) for p in _js(browser, "hmpcReplay.drawn().plan")) == want_plan

    # the sensor range: a circle of 40 km about each UAV; what it adds to the screen lies on
    # those circles
    def shot(name: str) -> np.ndarray:
        path = tmp_path / name
        assert browser.save_screenshot(str(path))
        return np.asarray(mpimg.imread(path)[..., :3])

    assert _js(browser, "hmpcReplay.drawn().ranges") == 0  # off by default
    _js(browser, "hmpcReplay.zoom(0.5)")  # the circles inside the map
    off = shot("off.png")
    _js(browser, "hmpcReplay.setLayer('range', true)")
    assert _js(browser, "hmpcReplay.drawn().ranges") == 4
    on = shot("on.png")
    ratio = on.shape[1] / _js(browser, "window.innerWidth")
    changed = np.argwhere(np.any(np.abs(on - off) > 0.02, axis=-1))
    assert len(changed) > 200
    scale = _js(browser, "hmpcReplay.view().scale") * ratio
    centres = np.array([
        _js(browser, "hmpcReplay.toPage(arguments[0], arguments[1])", x, y)
        for _, x, y in _js(browser, "hmpcReplay.uavPositions()")]) * ratio
    r_px = 40_000.0 * scale
    dist = np.hypot(changed[:, 1, None] - centres[None, :, 0],
                    changed[:, 0, None] - centres[None, :, 1])
    off_circle = np.min(np.abs(dist - r_px), axis=1)
    assert np.mean(off_circle < 3 * ratio) > 0.97
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


@pytest.mark.slow
def test_inspect_telemetry_and_follow(run_dir: tuple[Path, Any], browser: Any,
                                      tmp_path: Path) -> None:
    folder, res = run_dir
    _open(browser, folder, tmp_path)
    t = 120.0
    _js(browser, "hmpcReplay.setTime(arguments[0])", t)

    # a click on UAV 1 selects it; the telemetry panel shows its last command
    _, x, y = _js(browser, "hmpcReplay.uavPositions()")[0]
    _click_world(browser, x, y)
    assert _js(browser, "hmpcReplay.selected()") == {"kind": "uav", "k": 0}
    assert _js(browser, "hmpcReplay.inspectText()").startswith("UAV 1\n")
    cmd = _table(folder, "commands")
    data = replay_data(folder)
    grid_t = max(g for g in data["t"] if g <= t)
    # the latest command at or before t (the last row of that tick)
    row = max((k for k, (tt, u) in enumerate(zip(cmd["t"], cmd["uav"], strict=True))
               if u == 1 and tt <= t + 1e-9), key=lambda k: (cmd["t"][k], k))
    text = _js(browser, "hmpcReplay.telemetryText()")
    assert f"t = {cmd['t'][row]:.1f} s" in text
    assert f"option {cmd['choice'][row]}, {cmd['status'][row]}" in text
    c_e = float(f"{cmd['C_E'][row]:.4g}")
    assert f"C_E {c_e}" in text
    # the terms shown add up to the cost shown (4 significant digits each)
    nums = re.findall(r"(cost|C_E|C_d|C_v|C_R) ([-0-9.e+]+)", text)
    vals = {k: float(v) for k, v in nums}
    assert vals["cost"] == pytest.approx(vals["C_E"] + vals["C_d"] + vals["C_v"] + vals["C_R"],
                                         rel=2e-3)

    # an emitter (its truth marker) and a zone (its first circle's centre)
    e1 = data["emitters"][0]
    k = data["t"].index(grid_t)
    _click_world(browser, e1["x"][k], e1["y"][k])
    assert _js(browser, "hmpcReplay.selected()") == {"kind": "emitter", "k": 0}
    text = _js(browser, "hmpcReplay.inspectText()")
    assert text.startswith("emitter E1") and "time to localize" in text
    assert "95 % ellipse" in text
    zone = data["zones"][0]
    _click_world(browser, zone["circles"][0][0], zone["circles"][0][1])
    assert _js(browser, "hmpcReplay.selected()") == {"kind": "zone", "k": 0}
    assert _js(browser, "hmpcReplay.inspectText()").startswith("no-fly zone " + zone["name"])
    # nothing there (the map's top right corner): the selection is cleared
    width = _js(browser, "document.getElementById('map').getBoundingClientRect().width")
    _click_map(browser, width - 20, 20)
    assert _js(browser, "hmpcReplay.selected()") is None

    # follow: the view stays centred on the selected UAV as time runs
    _js(browser, "hmpcReplay.select('uav', 1)")
    _js(browser, "hmpcReplay.setLayer('follow', true)")
    for tt in (40.0, 130.0):
        _js(browser, "hmpcReplay.setTime(arguments[0])", tt)
        _, x, y = _js(browser, "hmpcReplay.uavPositions()")[1]
        v = _js(browser, "hmpcReplay.view()")
        assert (v["cx"], v["cy"]) == pytest.approx((x, y), abs=1e-6)
    _js(browser, "hmpcReplay.setLayer('follow', false)")
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


@pytest.mark.slow
def test_ellipses_keep_a_minimum_size_and_their_true_one(
        run_dir: tuple[Path, Any], browser: Any, tmp_path: Path) -> None:
    folder, _ = run_dir
    _open(browser, folder, tmp_path)
    _js(browser, "hmpcReplay.setTime(140)")
    before = _js(browser, "hmpcReplay.drawn().ellipses")
    assert before and not any(e["enlarged"] for e in before)
    _js(browser, "hmpcReplay.zoom(0.001)")  # the run in a few pixels
    after = _js(browser, "hmpcReplay.drawn().ellipses")
    assert [e["id"] for e in after] == [e["id"] for e in before]
    for a, b in zip(after, before, strict=True):
        assert a["enlarged"] and a["a_px"] == 6
        assert (a["a_m"], a["b_m"]) == pytest.approx((b["a_m"], b["b_m"]), rel=1e-12)
    # the true size is the 95 % ellipse of the track's covariance
    data = replay_data(folder)
    k = max(j for j, g in enumerate(data["t"]) if g <= 140)
    est = data["emitters"][0]["est"]
    p = np.array([[est["pxx"][k], est["pxy"][k]], [est["pxy"][k], est["pyy"][k]]])
    a_true = np.sqrt(5.991 * np.max(np.linalg.eigvalsh(p)))
    assert after[0]["a_m"] == pytest.approx(a_true, rel=1e-9)


@pytest.mark.slow
def test_geodetic_graticule_and_scale_bar(browser: Any, tmp_path: Path,
                                          run_dir: tuple[Path, Any]) -> None:
    from hmpc.core.geodesy import to_local

    scn = hmpc.load_scenario(str(Path(__file__).resolve().parents[1] / "examples"
                                 / "geodetic" / "scenario.toml"))
    scn = scn.with_overrides(duration_s=60.0)
    geo = hmpc.simulate(scn).write(tmp_path / "geo", plots=False)
    _open(browser, geo, tmp_path)
    g = _js(browser, "hmpcReplay.drawn().graticule")
    assert len(g["lat"]) >= 1 and len(g["lon"]) >= 2
    o = scn.origin
    assert o is not None
    # the page's projection is hmpc.core.geodesy's (WGS84 ENU at height 0)
    for lat, lon in ((o.lat_deg, o.lon_deg), (o.lat_deg + 0.2, o.lon_deg - 0.3),
                     (g["lat"][0], g["lon"][-1])):
        x, y = to_local(lat, lon, o.lat_deg, o.lon_deg, o.alt_m)
        assert _js(browser, "hmpcReplay.toLocal(arguments[0], arguments[1])", lat, lon) == \
            pytest.approx([float(x), float(y)], abs=1e-6)
    # the scale bar: a round length, drawn at the view's scale
    for zoom in (1.0, 7.0):
        _js(browser, "hmpcReplay.zoom(arguments[0])", zoom)
        bar = _js(browser, "hmpcReplay.drawn().scale")
        scale = _js(browser, "hmpcReplay.view().scale")
        assert bar["pixels"] == pytest.approx(bar["metres"] * scale, rel=1e-12)
        assert 40 <= bar["pixels"] <= 150
        mantissa = bar["metres"] / 10 ** np.floor(np.log10(bar["metres"]))
        assert round(mantissa, 9) in (1.0, 2.0, 5.0)
    # a local-plane run has the km grid, no graticule
    _open(browser, run_dir[0], tmp_path)
    assert _js(browser, "hmpcReplay.drawn().graticule") == {"lat": [], "lon": []}
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


# -- a mixed team (issue 33): platforms, looks and the threat's lethal range ------------------

PLATFORM_KEYS = {"platforms", "looks", "mixed"}


def test_plain_run_embeds_no_platform_keys(run_dir: tuple[Path, Any]) -> None:
    folder, _ = run_dir
    assert not any((folder / f"{name}.parquet").exists() for name in ("platforms", "looks"))
    data = replay_data(folder)
    assert set(data) == {"meta", "t", "uavs", "emitters", "zones", "detections", "plans"}
    assert not PLATFORM_KEYS & set(data["meta"])
    blob = DATA_RE.search(replay_html(data))
    assert blob is not None
    assert not PLATFORM_KEYS & set(json.loads(blob.group(1)))


def _js_number(v: float, digits: int | None = None) -> str:
    """``v`` (to ``digits`` significant digits) as the page's String(number) writes it, for
    numbers of moderate size.
    """
    if digits is not None:
        v = float(f"{v:.{digits}g}")
    text = repr(float(v))
    return text[:-2] if text.endswith(".0") else text


@pytest.fixture(scope="module")
def mixed_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 900 s run of mixed-platforms: the aircraft's radar fixes, then (from ~762 s) the
    jammer radiating, the aircraft's ingress and the optical UAV's bearings.
    """
    scn = hmpc.load_scenario("mixed-platforms").with_overrides(duration_s=900.0)
    return hmpc.simulate(scn).write(tmp_path_factory.mktemp("view") / "mixed", plots=False)


@pytest.mark.slow
def test_mixed_team_platforms_lethal_range_and_inspect(
        mixed_dir: Path, browser: Any, tmp_path: Path) -> None:
    import matplotlib.image as mpimg

    folder = mixed_dir
    plat = {c: np.asarray(v) for c, v in _table(folder, "platforms").items()}
    looks = _table(folder, "looks")
    scenario = json.loads((folder / "scenario.json").read_text(encoding="utf-8"))
    lethal_m = scenario["mixed"]["lethal_range_m"]
    threat = next(e for e in scenario["emitters"]
                  if e["id"] == scenario["mixed"]["threat_emitter"])
    _open(browser, folder, tmp_path)
    assert _js(browser, "performance.getEntriesByType('resource').length") == 0
    rect = _js(browser, "document.getElementById('map').getBoundingClientRect().toJSON()")
    colours = {0: (0x00, 0xA3, 0xA3), 1: (0xC0, 0x00, 0xC0), 2: (0x0B, 0x3D, 0x91)}

    # at a step and between two (every platform is recorded at every platform step):
    # per kind one symbol per platform with a row at or before t, at that row's x, y
    for t in (300.0, 850.5):
        _js(browser, "hmpcReplay.setTime(arguments[0])", t)
        drawn = _js(browser, "hmpcReplay.drawn().platforms")
        for kind in (0, 1, 2):
            have = np.unique(plat["platform"][(plat["kind"] == kind) & (plat["t"] <= t + 1e-9)])
            assert sorted(d["id"] for d in drawn if d["kind"] == kind) == have.tolist()
            assert len(have) == 1
        for d in drawn:
            mine = np.flatnonzero((plat["platform"] == d["id"]) & (plat["t"] <= t + 1e-9))
            row = mine[np.argmax(plat["t"][mine])]
            assert d["t"] == pytest.approx(plat["t"][row], abs=1e-3)
            assert d["jamming"] == (d["kind"] == 1 and bool(plat["jamming"][row]))
            want = _js(browser, "hmpcReplay.toPage(arguments[0], arguments[1])",
                       float(plat["x"][row]), float(plat["y"][row]))
            got = (rect["left"] + d["px"], rect["top"] + d["py"])
            assert np.hypot(got[0] - want[0], got[1] - want[1]) < 1.0
        if t == 850.5:  # between two steps: each kind's latest row, 850 s
            latest = {k: float(plat["t"][(plat["kind"] == k) & (plat["t"] <= t)].max())
                      for k in (0, 1, 2)}
            assert {d["kind"]: d["t"] for d in drawn} == latest == {0: 850.0, 1: 850.0,
                                                                     2: 850.0}
            assert [d["jamming"] for d in drawn if d["kind"] == 1] == [True]
        # the looks of the last 10 s: the aircraft's radar fixes, later optical bearings
        want_looks = sorted((p, k, tt, b) for tt, p, k, b in zip(
            looks["t"], looks["platform"], looks["kind"], looks["bearing"], strict=True)
            if t - 10 < tt <= t)
        assert want_looks
        got_looks = sorted(tuple(g) for g in _js(browser, "hmpcReplay.drawn().looks"))
        assert [g[:2] for g in got_looks] == [w[:2] for w in want_looks]
        np.testing.assert_allclose([g[2] for g in got_looks], [w[2] for w in want_looks],
                                   atol=5e-4)  # times to 1 ms
        np.testing.assert_allclose([g[3] for g in got_looks], [w[3] for w in want_looks],
                                   atol=6e-6)  # bearings to 0.01 mrad

    # the screenshot: each symbol in its kind's colour where it is drawn
    shot = tmp_path / "mixed.png"
    assert browser.save_screenshot(str(shot))
    img = np.asarray(mpimg.imread(shot)[..., :3])
    ratio = img.shape[1] / _js(browser, "window.innerWidth")
    for d in _js(browser, "hmpcReplay.drawn().platforms"):
        cx, cy = (int(round((rect["left"] + d["px"]) * ratio)),
                  int(round((rect["top"] + d["py"]) * ratio)))
        near = img[cy - 1:cy + 2, cx - 1:cx + 2]
        colour = np.array(colours[d["kind"]]) / 255
        assert np.min(np.linalg.norm(near - colour, axis=-1)) < 0.15

    # the lethal range: a circle of lethal_range_m about the threat, in screen units; the
    # pure red pixels of the map lie on it
    lethal = _js(browser, "hmpcReplay.drawn().lethal")
    scale = _js(browser, "hmpcReplay.view().scale")
    assert lethal["r_m"] == lethal_m
    assert lethal["r_px"] == pytest.approx(lethal_m * scale, rel=1e-12)
    centre = _js(browser, "hmpcReplay.toPage(arguments[0], arguments[1])",
                 threat["x"], threat["y"])
    assert (rect["left"] + lethal["cx_px"], rect["top"] + lethal["cy_px"]) == \
        pytest.approx(centre, abs=1.0)
    x0, y0, w, h = (int(round(rect[k] * ratio)) for k in ("left", "top", "width", "height"))
    area = img[y0 + 2:y0 + h - 2, x0 + 2:x0 + w - 2]
    red = np.argwhere((area[..., 0] > 0.93) & (area[..., 1] < 0.2) & (area[..., 2] < 0.2))
    assert len(red) > 100
    dist = np.hypot(red[:, 1] + x0 + 2 - centre[0] * ratio, red[:, 0] + y0 + 2 - centre[1] * ratio)
    assert np.mean(np.abs(dist - lethal["r_px"] * ratio) < 2.5 * ratio) > 0.97

    # a click on the aircraft selects it; the inspector shows its row
    air = next(d for d in _js(browser, "hmpcReplay.drawn().platforms") if d["kind"] == 2)
    _click_map(browser, air["px"], air["py"])
    k = [p[0] for p in _js(browser, "hmpcReplay.platformPositions()")].index(air["id"])
    assert _js(browser, "hmpcReplay.selected()") == {"kind": "platform", "k": k}
    text = _js(browser, "hmpcReplay.inspectText()")
    row = np.flatnonzero((plat["platform"] == air["id"]) & np.isclose(plat["t"], air["t"]))[0]
    assert text.startswith(f"manned aircraft {air['id']}\n")
    assert "phase: ingress" in text and int(plat["phase"][row]) == 1
    assert f"exposure {_js_number(float(plat['exposure'][row]), 4)}," in text
    assert f"J/S {_js_number(float(plat['js_db'][row]), 4)} dB" in text
    assert f"speed {_js_number(round(float(plat['speed'][row]), 2))} m/s" in text
    assert [e for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []
