"""The planner budget's clock (hmpc.planning.clock): numba's compilation is not spent from a
wall-clock budget, so a process's first planner step (compiling the kernels, or loading them
from the cache) plans as its later steps do."""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from hmpc.config.load import load_scenario
from hmpc.planning import clock
from hmpc.planning.algorithms import HeuristicShortestPath
from hmpc.planning.params import PathParams

numba = pytest.importorskip("numba")

#: rounding of ``perf_counter() - compiling`` and back, s: a few ulp of a perf_counter value
ULP_S = 1e-9


def _read() -> tuple[float, float, float, float]:
    """``(perf_counter before, budget_clock, perf_counter after, compiling_seconds)``: the
    clock's own perf_counter read lies between the two."""
    before = time.perf_counter()
    c = clock.budget_clock()
    after = time.perf_counter()
    return before, c, after, clock.compiling_seconds()


def test_clock_is_perf_counter_less_compilation() -> None:
    """The clock is perf_counter less the counted compilation, at every read (bracketed by
    two perf_counter reads, so no timing tolerance, only ``ULP_S`` for the subtraction's
    rounding); a compilation is counted (> 0), a call
    that compiles nothing is not."""
    clock.count_numba_compilation()

    def add(x: float) -> float:
        return x + 1.0

    fn = numba.njit(cache=False)(add)  # a fresh dispatcher: its first call compiles
    b0, c0, a0, k0 = _read()
    assert b0 - ULP_S <= c0 + k0 <= a0 + ULP_S
    assert fn(1.0) == 2.0
    b1, c1, a1, k1 = _read()
    assert k1 - k0 > 0.0
    assert b1 - ULP_S <= c1 + k1 <= a1 + ULP_S
    assert c1 - c0 <= (a1 - b0) - (k1 - k0) + ULP_S  # the clock skipped the compilation
    assert fn(2.0) == 3.0  # compiled: nothing counted
    assert clock.compiling_seconds() == k1


def _matrix_with_a_slow_first_walk(monkeypatch: pytest.MonkeyPatch, hold_lock: bool,
                                   pause_s: float, budget_s: float) -> np.ndarray:
    """thesis-4.6.1's 4 x 2 Algorithm 4.1 lengths (m) under ``budget_s``, the compiled walk's
    first call paused ``pause_s`` first: inside numba's compiler lock (as a compilation
    is) or outside it (as planning work is)."""
    from numba.core.compiler_lock import global_compiler_lock

    import hmpc.kernels.numba.walk as wn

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
