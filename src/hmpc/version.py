"""The version of hmpc and, when it runs from a git checkout, the commit.

:func:`version_info` is what ``summary.json`` records (``hmpc_version``, ``git_commit``).
The commit is asked of git once per process (``git rev-parse --short HEAD`` in the
package's own folder, 2 s at most) and only when that folder lies in a git checkout and
not in an installed ``site-packages``; any failure gives None, never an error.
"""

from __future__ import annotations

import functools
import os
import re
import subprocess
from pathlib import Path
from typing import Any

from hmpc import __version__

_SOURCE = Path(__file__).resolve().parent
_SHA = re.compile(r"^[0-9a-f]{4,40}$")


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """Short SHA of the checkout hmpc is imported from, or None (not a checkout, no git,
    any error).
    """
    if any(part in ("site-packages", "dist-packages") for part in _SOURCE.parts):
        return None
    if not any((d / ".git").exists() for d in (_SOURCE, *_SOURCE.parents)):
        return None
    # Without the caller's GIT_* variables git looks at this folder, not at GIT_DIR.
    env = {k: v for k, v in os.environ.items() if not k.startswith("GIT_")}
    try:
        done = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=_SOURCE, env=env,
            stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=2.0, check=False,
        )
    except (OSError, subprocess.SubprocessError, ValueError):
        return None
    sha = done.stdout.strip()
    return sha if done.returncode == 0 and _SHA.match(sha) else None


def version_info() -> dict[str, Any]:
    """``{"hmpc_version": "0.1.0", "git_commit": "a2c505e" or None}``."""
    return {"hmpc_version": __version__, "git_commit": git_commit()}
