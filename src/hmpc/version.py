"""The version of hmpc, and the git commit of its source when it runs from a checkout."""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

from hmpc import __version__


@functools.cache
def git_commit() -> str | None:
    """Short commit of the source tree hmpc is imported from; None outside a git checkout.

    Never raises: no git, a timeout or any failure gives None.
    """
    here = Path(__file__).resolve().parent
    if not any((p / ".git").exists() for p in (here, *here.parents)):
        return None
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here,
                             capture_output=True, text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    sha = out.stdout.strip()
    return sha if out.returncode == 0 and sha else None


def version_info() -> dict[str, str | None]:
    """``{"hmpc_version": ..., "git_commit": ...}`` for summaries and records."""
    return {"hmpc_version": __version__, "git_commit": git_commit()}
