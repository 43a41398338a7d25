"""Compare the installed distributions of this interpreter with a lock file.

    python requirements/check_lock.py requirements/dev.txt            # exit 1 on any mismatch
    python requirements/check_lock.py requirements/dev.txt --report   # print the drift, exit 0

A lock entry counts where its environment marker holds for this interpreter (the lock is
universal: ``numpy==2.4.6 ; python_full_version < '3.15'``).  The check is the one `pip freeze`
would give: every such entry installed at exactly its version.  ``make run`` and ``make test``
run it after installing; ``make test-latest`` runs it with ``--report`` to show what the newest
releases the ranges admit would change.
"""

from __future__ import annotations

import argparse
import re
import sys
from importlib import metadata
from pathlib import Path

from packaging.markers import Marker
from packaging.utils import canonicalize_name

_ENTRY = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)\s*(?:;\s*([^\\]+?))?\s*\\?$")
_HASH = re.compile(r"--hash=sha256:([0-9a-f]{64})")


def entries(path: Path) -> list[tuple[str, str, str | None, list[str]]]:
    """Every entry of the lock file ``path``: (canonical name, version, marker or None,
    sha256 hashes).  An entry is a ``name==version [; marker]`` line, continued, and the
    ``--hash`` lines under it; a first line of any other form is a ``ValueError``.
    """
    out: list[tuple[str, str, str | None, list[str]]] = []
    for block in re.split(r"\n(?=\S)", path.read_text()):
        head = block.splitlines()[0] if block.strip() else ""
        if not head.strip() or head.startswith("#"):
            continue
        m = _ENTRY.match(head)
        if m is None:
            raise ValueError(f"{path}: not an exact pin: {head!r}")
        out.append((canonicalize_name(m.group(1)), m.group(2), m.group(3),
                    _HASH.findall(block)))
    return out


def locked(path: Path) -> dict[str, str]:
    """Canonical name -> version of the entries of ``path`` whose marker holds here."""
    return {name: version for name, version, marker, _ in entries(path)
            if marker is None or Marker(marker).evaluate()}


def installed() -> dict[str, str]:
    """Canonical name -> version of every distribution importable by this interpreter."""
    return {canonicalize_name(d.metadata["Name"]): d.version for d in metadata.distributions()}


def main(argv: list[str] | None = None) -> int:
    """Check (or with ``--report`` describe) the installed versions against the lock."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("lock", type=Path)
    p.add_argument("--report", action="store_true", help="print the differences, exit 0")
    a = p.parse_args(argv)
    try:
        want, have = locked(a.lock), installed()
    except (OSError, ValueError) as err:
        print(f"check_lock: {err}", file=sys.stderr)
        return 2
    diff = [f"{name}: locked {v}, installed {have.get(name, 'nothing')}"
            for name, v in sorted(want.items()) if have.get(name) != v]
    extra = sorted(set(have) - set(want) - {"hmpc"})
    if a.report:
        print(f"{len(want) - len(diff)} of {len(want)} locked packages at the locked version")
        for line in diff:
            print(f"  {line}")
        if extra:
            print(f"  not in the lock: {', '.join(f'{n} {have[n]}' for n in extra)}")
        return 0
    if diff:
        print(f"{a.lock}: {len(diff)} installed versions differ from the lock:", file=sys.stderr)
        for line in diff:
            print(f"  {line}", file=sys.stderr)
        return 1
    print(f"{a.lock}: all {len(want)} locked packages installed at the locked version")
    return 0


if __name__ == "__main__":
    sys.exit(main())
