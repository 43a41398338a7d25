"""The built-in scenarios by name, without parsing them (no pydantic, no numpy: the command
line lists and offers them before it loads anything, issue 29).
"""

from __future__ import annotations

from importlib import resources

#: The scenario ``hmpc run`` runs when given none.
DEFAULT_SCENARIO = "thesis-5.5"


def builtin_names() -> list[str]:
    """Names of the built-in scenarios."""
    root = resources.files("hmpc") / "scenarios"
    return sorted(p.name.removesuffix(".toml") for p in root.iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """The TOML text of a built-in scenario."""
    return (resources.files("hmpc") / "scenarios" / f"{name}.toml").read_text(encoding="utf-8")
