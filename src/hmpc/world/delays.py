"""Time delays in the loop (thesis section 7.2 future work; not in the thesis).

Two latencies, both scenario fields (``[delays]``, :class:`hmpc.config.delays.Delays`):

- **Measurement latency.** A detection made at t reaches the fusion centre at
  ``t + d_m + J``: a fixed part ``d_m`` plus a jitter J >= 0 drawn per detection from its
  (UAV, emitter) pair's own stream (:func:`draw_latency`, :data:`hmpc.sim.truth.STREAM_DELAY`).
  Detections so arrive out of sequence; :mod:`hmpc.tracking.oosm` fuses them exactly.
- **Command latency.** A command computed at a tick at t takes effect at ``t + d_c``; until
  then each UAV flies the command before it.  The controller decides from the state
  predicted to ``t + d_c`` (:func:`predicted_state`: the current state flown under the
  commands still pending), which is exactly the state it will be applied to: the UAV model
  is deterministic, so the closed loop is today's loop shifted by ``d_c`` and the
  no-fly-zone argument of docs/safety.md carries over (docs/delays.md).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hmpc.core.components import Command, Dynamics
from hmpc.world.dynamics import UavState


def draw_latency(rng: np.random.Generator, fixed_s: float, jitter_s: float,
                 uniform: bool) -> float:
    """One detection's latency, s: ``fixed_s`` plus a jitter drawn from ``rng``.

    The jitter is exponential with mean ``jitter_s`` or uniform on ``[0, jitter_s]``
    (``uniform``); one draw per call, also when ``jitter_s`` is 0 (so a pair's n-th
    detection takes the n-th draw whatever the jitter's size).
    """
    u = float(rng.random())
    if uniform:
        return fixed_s + jitter_s * u
    return fixed_s - jitter_s * float(np.log1p(-u))  # inverse CDF: -mean log(1 - u)


def predicted_state(dyn: Dynamics, state: UavState, t: float,
                    pending: Sequence[tuple[float, Command]], t_eff: float) -> UavState:
    """The UAVs' state at ``t_eff`` (s) from ``state`` at ``t`` (s), the commands in
    ``pending`` ((time it takes effect, s; command), in time order, all in (t, t_eff])
    applied on the way.

    This is what the loop will reach by then: :meth:`Dynamics.advance` and
    :meth:`Dynamics.apply` are the same calls, only not split at the other events (equal to
    rounding).
    """
    s, now = state, t
    for t_apply, command in pending:
        s = dyn.advance(s, t_apply - now)
        s = dyn.apply(s, command)
        now = t_apply
    return dyn.advance(s, t_eff - now)
