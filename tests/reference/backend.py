"""The reference backend as the tests' oracle: ``numerics.backend = "reference"``.

Since the compiled backend became the default (issue 29), a test that compares a compiled
part with the first implementation starts from :func:`load_reference`, and switches the
part on from there.
"""

from __future__ import annotations

from typing import Any

from hmpc.config.load import load_scenario
from hmpc.config.scenario import Scenario

#: The override that selects the reference backend.
REFERENCE = {"numerics.backend": "reference"}


def load_reference(name: str, **overrides: Any) -> Scenario:
    """The built-in (or file) ``name`` on the reference backend, with ``overrides``."""
    return load_scenario(name).with_overrides(**REFERENCE, **overrides)
