"""The compiled backend's table (hmpc.core.backend): every twin resolves, and no reference
imports hmpc.kernels (the layers contract in pyproject.toml, checked by lint-imports)."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

from hmpc.core import backend

SRC = Path(__file__).resolve().parents[1] / "src" / "hmpc"


@pytest.mark.parametrize("name", sorted(backend.TWINS))
def test_every_twin_resolves_to_a_callable_of_its_module(name: str) -> None:
    pytest.importorskip("numba")
    fn = backend.compiled(name)
    assert callable(fn)
    assert getattr(importlib.import_module(backend.TWINS[name]), name) is fn


def test_an_unknown_kernel_is_a_key_error() -> None:
    with pytest.raises(KeyError):
        backend.compiled("no_such_kernel")


def test_every_kernel_module_is_in_the_table() -> None:
    modules = {f"hmpc.kernels.numba.{p.stem}" for p in (SRC / "kernels" / "numba").glob("*.py")
               if p.stem not in {"__init__", "scalar", "crossings"}}
    # scalar: helpers of the kernels; crossings: built by the sim layer (hmpc.sim.truth),
    # which may import kernels directly.
    assert modules == set(backend.TWINS.values())


def test_no_role_package_imports_a_kernel_module() -> None:
    """The reference side never names hmpc.kernels in an import, deferred ones included."""
    offenders = []
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC).parts
        if rel[0] in {"kernels", "sim", "app", "analysis"}:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f"{path.relative_to(SRC)}: {n}" for n in names
                          if n.startswith("hmpc.kernels")]
    assert offenders == []
