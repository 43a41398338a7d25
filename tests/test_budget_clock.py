"""The planner budget's clock (hmpc.planning.clock): numba's compilation is not spent from a
wall-clock budget, so a process's first planner step (compiling the kernels, or loading them
from the cache) plans as its later steps do."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from hmpc.planning import clock
from hmpc.planning.algorithms import HeuristicShortestPath
from hmpc.planning.params import PathParams
from hmpc.scenario import load_scenario

numba = pytest.importorskip("numba")


def test_clock_is_perf_counter_less_compilation() -> None:
    """Across a compilation the clock falls behind perf_counter by exactly the counted
    compile time (> 0); across a call that compiles nothing they advance together."""
    clock.count_numba_compilation()

    def add(x: float) -> float:
        return x + 1.0

    fn = numba.njit(cache=False)(add)  # a fresh dispatcher: its first call compiles
    c0, w0, k0 = clock.budget_clock(), time.perf_counter(), clock.compiling_seconds()
    assert fn(1.0) == 2.0
    c1, w1, k1 = clock.budget_clock(), time.perf_counter(), clock.compiling_seconds()
    assert k1 - k0 > 0.0
    assert (w1 - w0) - (c1 - c0) == pytest.approx(k1 - k0, abs=1e-6)
    assert fn(2.0) == 3.0  # compiled: nothing counted
    assert clock.compiling_seconds() == k1


def _matrix_with_a_slow_first_walk(monkeypatch: pytest.MonkeyPatch, hold_lock: bool,
                                   pause_s: float, budget_s: float) -> np.ndarray:
    """thesis-4.6.1's 4 x 2 Algorithm 4.1 lengths (m) under ``budget_s``, the compiled walk's
    first call paused ``pause_s`` first: inside numba's compiler lock (as a compilation
    is) or outside it (as planning work is)."""
    from numba.core.compiler_lock import global_compiler_lock

    import hmpc.planning.walk_numba as wn

    original = wn.walk_numba
    paused = []

    def slow(*args: object, **kw: object) -> object:
        if not paused:
            paused.append(True)
            if hold_lock:
                with global_compiler_lock:
                    time.sleep(pause_s)
            else:
                time.sleep(pause_s)
        return original(*args, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(wn, "walk_numba", slow)
    scn = load_scenario("thesis-4.6.1")
    starts = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    sp = HeuristicShortestPath(PathParams(kernels="numba"), time_budget_s=budget_s)
    return sp.matrix(starts, targets, scn.zones())[1]


@pytest.mark.slow
def test_compilation_does_not_spend_the_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    """A first call that spends twice the budget in numba's compiler plans as an unbudgeted
    call does; the same pause as planning work (outside the lock) exhausts the budget."""
    scn = load_scenario("thesis-4.6.1")
    starts = np.array([[u.x, u.y] for u in scn.uavs])
    targets = np.array([[e.x, e.y] for e in scn.emitters])
    free = HeuristicShortestPath(replace(PathParams(), kernels="numba")).matrix(
        starts, targets, scn.zones())[1]
    assert np.isfinite(free).all()
    compiling = _matrix_with_a_slow_first_walk(monkeypatch, True, 0.6, 0.3)
    assert np.array_equal(compiling, free)
    working = _matrix_with_a_slow_first_walk(monkeypatch, False, 0.6, 0.3)
    assert not np.isfinite(working).all()  # the walk stopped at its first round
