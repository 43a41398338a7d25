"""docs/architecture.md's module map lists every module of src/hmpc, and only those."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _listed() -> set[str]:
    text = (ROOT / "docs" / "architecture.md").read_text()
    section = text.split("## Modules", 1)[1].split("## Conventions", 1)[0]
    return set(re.findall(r"`(hmpc/[\w/]+(?:\.py|/))`", section))


def test_every_module_is_in_the_architecture_page() -> None:
    listed = _listed()
    src = ROOT / "src"
    modules = {p.relative_to(src).as_posix() for p in (src / "hmpc").rglob("*.py")}
    packages_listed = {m for m in listed if m.endswith("/")}
    covered = {m for m in modules
               if m in listed or any(m.startswith(p) for p in packages_listed)
               or (m.endswith("__init__.py") and m != "hmpc/__init__.py")}
    assert sorted(modules - covered) == []
    # nothing listed that does not exist (a renamed or removed module)
    stale = {m for m in listed if not (src / m).exists()}
    assert sorted(stale) == []
