"""The check shared by the sensor kinds' end-to-end tests: ``hmpc serve`` fed a simulation's
own input messages answers with its commands, bit for bit.

Imported by test modules (pytest puts tests/ on sys.path); not a test module itself.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any


def assert_serve_reproduces(scenario: Any, messages: list[dict[str, Any]],
                            folder: Path) -> list[dict[str, Any]]:
    """Write ``scenario`` (a Scenario) to ``folder/scenario.json``, replay the non-command
    ``messages`` of its run through ``hmpc serve`` in a subprocess and assert that the
    answers are the run's commands; returns those commands.
    """
    path = folder / "scenario.json"
    path.write_text(json.dumps(scenario.model_dump(mode="json")))
    inputs = [json.dumps(m) for m in messages if m["type"] != "command"]
    done = subprocess.run([sys.executable, "-m", "hmpc", "serve", str(path)],
                          input="\n".join(inputs) + "\n", capture_output=True, text=True,
                          timeout=600, check=False)
    assert done.returncode == 0, done.stderr
    got = [json.loads(line) for line in done.stdout.splitlines()]
    want = [m for m in messages if m["type"] == "command"]
    assert got == json.loads(json.dumps(want))
    return want
