"""The errors that the command line answers with exit code 2, importable without numpy or
pydantic (``hmpc --help`` imports nothing else, issue 29).
"""

from __future__ import annotations


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or is invalid; the message names the field."""
