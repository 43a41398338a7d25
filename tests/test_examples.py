"""The examples/ scripts run as a user runs them (short durations) and say what they should."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _run(name: str, *args: str, cwd: Path) -> str:
    done = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_every_example_is_tested() -> None:
    here = Path(__file__).read_text()
    for f in EXAMPLES.glob("*.py"):
        assert f'"{f.name}"' in here, f"{f.name} has no test"


@pytest.mark.slow
def test_run_scenario(tmp_path: Path) -> None:
    out = _run("run_scenario.py", "--duration", "120", "--out", str(tmp_path / "r"),
               cwd=tmp_path)
    assert "0 no-fly-zone intrusions" in out
    assert int(re.search(r"detections: (\d+)", out).group(1)) > 50  # type: ignore[union-attr]
    names = {p.name for p in (tmp_path / "r").iterdir()}
    assert {"summary.json", "uavs.parquet", "trajectories.png"} <= names


@pytest.mark.slow
def test_compare_controllers(tmp_path: Path) -> None:
    out = _run("compare_controllers.py", "--duration", "200", cwd=tmp_path)
    rows = [line.split() for line in out.splitlines()[1:]]
    assert sorted({r[0] for r in rows}) == ["hierarchical", "myopic"]
    assert len(rows) == 4


@pytest.mark.slow
def test_custom_controller(tmp_path: Path) -> None:
    out = _run("custom_controller.py", "--duration", "200", cwd=tmp_path)
    assert "custom pursuit" in out
    assert out.count(", 0 zone intrusions") == 2


@pytest.mark.slow
def test_online_controller(tmp_path: Path) -> None:
    out = _run("online_controller.py", "--duration", "60", cwd=tmp_path)
    m = re.search(r"(\d+) of (\d+) commands identical", out)
    assert m is not None and m.group(1) == m.group(2) and int(m.group(2)) > 20


@pytest.mark.slow
def test_pandas_tables(tmp_path: Path) -> None:
    out = _run("pandas_tables.py", "--duration", "120", "--out", str(tmp_path / "r"),
               cwd=tmp_path)
    flown = re.findall(r"UAV (\d+): (\d+) m flown, (\d+) detections", out)
    # thesis-4.6.1: four UAVs at 30 m/s for 120 s.
    assert [f[0] for f in flown] == ["1", "2", "3", "4"]
    assert all(abs(int(f[1]) - 30 * 120) <= 30 for f in flown)
    assert all(int(f[2]) > 0 for f in flown)
    assert "same uavs table in memory: True" in out


@pytest.mark.slow
def test_custom_sensor(tmp_path: Path) -> None:
    """A sensor kind registered from user code flies thesis-4.6.1 (hmpc unedited)."""
    out = _run("custom_sensor.py", "--duration", "300", cwd=tmp_path)
    assert "sensor.model = ranging-bearing, tracker.model = ranging-bearing-ekf" in out
    assert "no-fly-zone intrusions: 0" in out
    assert int(re.search(r"detections: (\d+)", out).group(1)) > 200  # type: ignore[union-attr]
    assert len(re.findall(r"emitter \d+: final error \d+ m", out)) == 2


@pytest.mark.slow
def test_rl_baseline(tmp_path: Path) -> None:
    """"rl_baseline.py": both policies on one seed; the thesis's controller gains more
    information than random options over 300 s, and the figure is written."""
    pytest.importorskip("pettingzoo")
    out = _run("rl_baseline.py", "--duration", "300", "--seeds", "1", "--out",
               str(tmp_path / "rl.png"), cwd=tmp_path)
    rows = {r.split()[0]: r.split() for r in out.splitlines()[1:3]}
    assert set(rows) == {"baseline", "random"}
    assert float(rows["baseline"][2]) > float(rows["random"][2])
    assert (tmp_path / "rl.png").stat().st_size > 10_000


@pytest.mark.slow
def test_replay_screenshot(tmp_path: Path) -> None:
    import os
    import shutil

    import matplotlib.image as mpimg
    import numpy as np

    if shutil.which("chromium") is None or shutil.which("chromedriver") is None:
        if os.environ.get("HMPC_REQUIRE_BROWSER") == "1":
            pytest.fail("chromium and chromedriver are needed")
        pytest.skip("chromium and chromedriver are needed")
    out = _run("replay_screenshot.py", "--duration", "120", "--time", "100", "--out",
               str(tmp_path / "r.png"), cwd=tmp_path)
    assert "UAV 1, command of the tick at t = 99.0 s" in out  # thesis-5.5 ticks every 3 s
    assert re.search(r"cost [0-9.e+-]+ = C_E", out)
    img = mpimg.imread(tmp_path / "r.png")
    assert img.shape[:2] == (900, 1280) or img.shape[1] >= 1280
    assert len(np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 50
