"""mkdocs hooks: the gallery, one page per ``examples/*.py``, generated at build time.

Each page shows the script's docstring (what it does and how to run it) and its code; the
pages exist only in the build, so they never go stale. ``on_config`` fills the nav's
"Gallery" section, ``on_files`` adds the pages and the Pygments stylesheet, and
``on_page_content`` drops the Sphinx roles (``:func:``, ``:class:``) of the docstrings,
which Markdown shows as text, keeping their code.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files

ROOT = Path(__file__).resolve().parent
EXAMPLES = ROOT / "examples"
SECTION = "Gallery"
# Sphinx roles (:class:`x`, :func:`x`) read as code in Markdown.
_ROLE = re.compile(r":[a-z]+:`~?([^`]+)`")
# The same roles once rendered: ":func:<code>x</code>"; and reST's "::" before a block.
_HTML_ROLE = re.compile(r":(?:attr|class|data|exc|func|meth|mod|obj):(<code>)~?")
_HTML_BLOCK = re.compile(r"::(</p>)")


def _examples() -> list[Path]:
    return sorted(EXAMPLES.glob("*.py"))


def _split(path: Path) -> tuple[str, str, str]:
    """(title, docstring body, code without the docstring) of one example."""
    text = path.read_text(encoding="utf-8")
    tree = ast.parse(text)
    first = tree.body[0] if tree.body else None
    if not (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
            and isinstance(first.value.value, str)):
        return path.stem, "", text
    # The raw docstring, not inspect.cleandoc's: its indented command lines stay code blocks.
    title, _, body = first.value.value.strip().partition("\n")
    code = "\n".join(text.splitlines()[first.end_lineno or 0:]).lstrip("\n")
    return title.strip().rstrip("."), body.strip("\n"), code


def _page(path: Path) -> str:
    title, body, code = _split(path)
    body = _ROLE.sub(r"``\1``", body)
    return (f"# {path.name}\n\n**{title}.**\n\n{body}\n\n"
            f"## Code\n\n`examples/{path.name}`:\n\n```python\n{code.rstrip()}\n```\n")


def _index() -> str:
    rows = [f"- [{p.name}]({p.stem}.md): {_split(p)[0]}." for p in _examples()]
    return ("# Gallery\n\nThe scripts in the repository's `examples/` folder; the tests run "
            "each one (short durations). Run one from a clone with "
            "`python examples/NAME.py --help`.\n\n" + "\n".join(rows) + "\n")


def on_config(config: Any) -> Any:
    """Fill the nav's "Gallery" section: its index, then one page per example."""
    pages: list[Any] = ["gallery/index.md"] + [
        {p.name: f"gallery/{p.stem}.md"} for p in _examples()]
    for entry in config.nav or []:
        if isinstance(entry, dict) and SECTION in entry:
            entry[SECTION] = pages
    return config


def on_files(files: Files, config: Any) -> Files:
    """Add the gallery pages and the Pygments stylesheet to the build."""
    from pygments.formatters import HtmlFormatter

    css = HtmlFormatter(style="default").get_style_defs(".highlight")
    files.append(File.generated(config, "assets/pygments.css", content=css))
    files.append(File.generated(config, "gallery/index.md", content=_index()))
    for p in _examples():
        files.append(File.generated(config, f"gallery/{p.stem}.md", content=_page(p)))
    return files


def on_page_content(html: str, **kwargs: Any) -> str:
    """Drop rendered Sphinx roles and reST's "::" from a page's HTML."""
    return _HTML_BLOCK.sub(r":\1", _HTML_ROLE.sub(r"\1", html))
