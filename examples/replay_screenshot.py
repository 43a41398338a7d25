"""A screenshot of a run's replay page, driven through its script API in headless Chromium.

    python examples/replay_screenshot.py [--scenario thesis-5.5] [--time 900]
                                         [--select 1] [--out replay.png]

It runs the scenario, writes the run directory and its replay page (``hmpc view``), opens
the page in Debian's headless Chromium (``chromium`` and ``chromium-driver``; Selenium from
the ``test`` extra), moves to ``--time``, selects a UAV (its telemetry panel then shows its
last command and that option's cost terms), shows the sensor ranges and saves the
window.  docs/replay.png is made this way.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import hmpc
from hmpc.io.view import write_replay

p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
p.add_argument("--scenario", default="thesis-5.5")
p.add_argument("--duration", type=float, default=None, help="simulated time, s")
p.add_argument("--time", type=float, default=900.0, help="replay time shown, s")
p.add_argument("--select", type=int, default=1, help="UAV id selected (0: none)")
p.add_argument("--range", action="store_true", help="show the sensor ranges")
p.add_argument("--out", default="replay.png")
args = p.parse_args()

from selenium import webdriver  # noqa: E402
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

scn = hmpc.load_scenario(args.scenario)
if args.duration is not None:
    scn = scn.with_overrides(duration_s=args.duration)
work = Path(tempfile.mkdtemp(prefix="hmpc-replay-"))
try:
    run = hmpc.simulate(scn).write(work / "run", plots=False)
    page = write_replay(run)
    opts = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--window-size=1280,900", f"--user-data-dir={work / 'profile'}"):
        opts.add_argument(arg)
    chromium, driver = shutil.which("chromium"), shutil.which("chromedriver")
    if chromium is None or driver is None:
        raise SystemExit("needs chromium and chromedriver (apt-get install chromium "
                         "chromium-driver)")
    opts.binary_location = chromium
    drv = webdriver.Chrome(service=Service(driver), options=opts)
    try:
        drv.get(page.resolve().as_uri())
        WebDriverWait(drv, 20).until(
            lambda d: d.execute_script("return !!(window.hmpcReplay && hmpcReplay.ready)"))
        drv.execute_script("hmpcReplay.setTime(arguments[0])", args.time)
        if args.range:
            drv.execute_script("hmpcReplay.setLayer('range', true)")
        if args.select:
            ids = [u[0] for u in drv.execute_script("return hmpcReplay.uavPositions()")]
            drv.execute_script("hmpcReplay.select('uav', arguments[0])", ids.index(args.select))
        drv.save_screenshot(args.out)
        print(f"{args.out}: {args.scenario} at t = {args.time:.0f} s")
        print(drv.execute_script("return hmpcReplay.telemetryText()"))
    finally:
        drv.quit()
finally:
    shutil.rmtree(work, ignore_errors=True)
