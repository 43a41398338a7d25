"""The docs site: mkdocs builds it with warnings as errors, with the API reference from the
docstrings and one gallery page per example.
"""

from __future__ import annotations

import ast
import html
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


def _text(page: Path) -> str:
    """A built page's visible text (tags dropped, entities decoded)."""
    return html.unescape(re.sub(r"<[^>]+>", "", page.read_text(encoding="utf-8")))


@pytest.mark.slow
def test_docs_build_strict(tmp_path: Path) -> None:
    pytest.importorskip("mkdocstrings")
    site = tmp_path / "site"
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
         "-d", str(site)], cwd=tmp_path, capture_output=True, text=True, timeout=600,
        check=False)
    assert done.returncode == 0, done.stderr
    assert "WARNING" not in done.stderr

    api = _text(site / "api" / "hmpc" / "index.html")
    # hmpc.simulate's signature and its numpy Parameters section, rendered as a table.
    assert re.search(r"simulate\(\s*scn: Scenario", api)
    assert "Run one scenario to its end." in api
    assert "hmpc.sim.result.RunResult" in api and "to_pandas" in api
    assert 'id="hmpc.sim.simulation.simulate"' in (site / "api/hmpc/index.html").read_text()
    for page, name in [("geometry", "hmpc.core.geometry"), ("planning", "hmpc.planning.rollout"),
                       ("control", "hmpc.control.one_step"), ("imm", "hmpc.tracking.imm")]:
        assert name in _text(site / "api" / page / "index.html"), page
    # Sphinx roles are dropped, their code kept.
    assert ":func:" not in api and ":class:" not in api

    gallery = _text(site / "gallery" / "index.html")
    for ex in EXAMPLES:
        assert ex.name in gallery
        page = _text(site / "gallery" / ex.stem / "index.html")
        title = (ast.get_docstring(ast.parse(ex.read_text())) or "").splitlines()[0]
        assert title.replace("``", "").rstrip(".") in page
        code = [ln.strip() for ln in ex.read_text().splitlines() if ln.strip()]
        assert code[-1] in page and "import hmpc" in page  # the script's code, to its end
    assert (site / "index.html").is_file() and (site / "safety" / "index.html").is_file()
    assert (site / "campaigns" / "thesis-4.6.1" / "report" / "index.html").is_file()
