"""SIGTERM stops a run like Ctrl-C does, and a run started with SIGINT ignored still stops.

Each test starts ``hmpc run`` on a long scenario in a subprocess, waits until the progress
bar shows simulated time, sends the signal and checks the exit code and the outputs.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

CONTRACT = ["commands.parquet", "detections.parquet", "emitters.parquet", "plans.parquet",
            "plots",
            "scenario.json", "summary.json", "tracks.parquet", "uavs.parquet"]


def _start(tmp_path: Path, minimal: dict[str, Any], extra: list[str],
           preexec: Callable[[], None] | None = None) -> tuple[subprocess.Popen[bytes], Path,
                                                              list[bytes]]:
    src = tmp_path / "long.json"
    src.write_text(json.dumps({**minimal, "duration_s": 100_000.0}))
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hmpc.app.cli", "run", str(src), "--out", str(out), *extra],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=preexec,
    )
    err: list[bytes] = []
    assert proc.stderr is not None
    stream = proc.stderr

    def read() -> None:
        while chunk := os.read(stream.fileno(), 4096):
            err.append(chunk)

    threading.Thread(target=read, daemon=True).start()
    return proc, out, err


def _wait_for_progress(proc: subprocess.Popen[bytes], err: list[bytes], sim_s: float,
                       timeout: float = 60.0) -> None:
    """Until the progress bar shows at least ``sim_s`` simulated seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        done = [float(m) for m in re.findall(rb"\| (\d+)/100000 sim s", b"".join(err))]
        if done and max(done) >= sim_s:
            return
        assert proc.poll() is None, b"".join(err).decode(errors="replace")
        time.sleep(0.05)
    proc.kill()
    pytest.fail("the run showed no progress")


def _check_outputs(out: Path) -> dict[str, Any]:
    # Figures are skipped (--no-plots) to keep the tests short; an interrupted run draws
    # them on the same path as a finished one (test_cli checks them).
    assert sorted(p.name for p in out.iterdir()) == CONTRACT
    assert [p.name for p in out.parent.iterdir() if p.name.startswith(".")] == []
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert 20.0 <= summary["sim_time_s"] < 100_000.0
    t = pq.read_table(out / "uavs.parquet").column("t").to_numpy()
    assert t.max() == summary["sim_time_s"]  # recorded up to the stop
    return summary


@pytest.mark.slow
def test_sigterm_writes_outputs_and_exits_143(tmp_path: Path, minimal: dict[str, Any]) -> None:
    proc, out, err = _start(tmp_path, minimal, ["--no-plots"])
    _wait_for_progress(proc, err, 20.0)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143, b"".join(err).decode(errors="replace")[-3000:]
    _check_outputs(out)
    text = b"".join(err).decode()
    assert "interrupted at" in text and "Traceback" not in text


@pytest.mark.slow
@pytest.mark.parametrize("gap_s", [0.0, 0.05])
def test_a_second_sigterm_still_writes_outputs_and_exits_143(
        tmp_path: Path, minimal: dict[str, Any], gap_s: float) -> None:
    """Issue 30: the second signal cut the writing of the outputs short.  Once the run
    stops, later stop signals are ignored."""
    proc, out, err = _start(tmp_path, minimal, ["--no-plots"])
    _wait_for_progress(proc, err, 20.0)
    proc.send_signal(signal.SIGTERM)
    time.sleep(gap_s)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=60) == 143, b"".join(err).decode(errors="replace")[-3000:]
    _check_outputs(out)


@pytest.mark.slow
def test_sigint_stops_a_run_started_with_sigint_ignored(tmp_path: Path,
                                                        minimal: dict[str, Any]) -> None:
    """A shell starts background jobs with SIGINT ignored; the run still stops on SIGINT."""
    proc, out, err = _start(tmp_path, minimal, ["--no-plots"],
                            preexec=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    _wait_for_progress(proc, err, 20.0)
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=60) == 130
    _check_outputs(out)


#: A run whose first LLVM object notification (inside a ctypes callback, while numba
#: compiles a kernel) sends the process SIGTERM: a signal that lands exactly there.
_SIGNAL_IN_LLVM = """
import os, signal, sys
from llvmlite.binding import executionengine as ee
real = ee.ExecutionEngine._raw_object_cache_notify
sent = []
def notify(self, data):
    if not sent:
        sent.append(1)
        os.kill(os.getpid(), signal.SIGTERM)
    return real(self, data)
# the C hook is made at import and read when numba creates its engine (its first compile)
ee._notify_c_hook = ee._ObjectCacheNotifyFunc(notify)
from hmpc.app.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
def test_sigterm_while_numba_compiles_still_stops_cleanly(tmp_path: Path) -> None:
    """A signal inside numba's compiler is held until the run is back in hmpc's code.
    Raised inside LLVM's callback, Python printed "Exception ignored", the run went on to
    its end and exited 0; held, it stops the run (143) with its outputs written."""
    out = tmp_path / "o"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}  # empty: it compiles
    done = subprocess.run(
        [sys.executable, "-c", _SIGNAL_IN_LLVM, "run", "thesis-fig4.1", "--no-plots",
         "--quiet", "--out", str(out)], capture_output=True, text=True, env=env, timeout=600)
    assert done.returncode == 143, done.stderr[-3000:]
    assert "Exception ignored" not in done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
