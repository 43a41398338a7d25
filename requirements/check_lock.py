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


def locked(path: Path) -> dict[str, str]:
    """Canonical name -> version of the entries of ``path`` whose marker holds here."""
    out: dict[str, str] = {}
    for line in path.read_text().splitlines():
        m = _ENTRY.match(line)
        if m and (m.group(3) is None or Marker(m.group(3)).evaluate()):
            out[canonicalize_name(m.group(1))] = m.group(2)
    return out


def installed() -> dict[str, str]:
    """Canonical name -> version of every distribution importable by this interpreter."""
    return {canonicalize_name(d.metadata["Name"]): d.version for d in metadata.distributions()}


def main(argv: list[str] | None = None) -> int:
    """Check (or with ``--report`` describe) the installed versions against the lock."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("lock", type=Path)
    p.add_argument("--report", action="store_true", help="print the differences, exit 0")
    a = p.parse_args(argv)
    want, have = locked(a.lock), installed()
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
