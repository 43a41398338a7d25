"""The safety status of each UAV's command: whether the no-fly-zone guarantee holds for it.

The controllers guarantee that a UAV never enters a no-fly zone once its start is
admissible (docs/safety.md).  A command says, per UAV, whether that guarantee stands behind
it (``hmpc serve``'s ``status`` field; the ``status`` column of ``uavs.parquet``):

==========================  ================================================================
``ok``                      the chosen option passed the zone check (chapter 4: its segment
                            to the horizon; chapter 5: Algorithm 5.1's look-ahead)
``no_safe_continuation``    fixed-wing: no acceleration passes the look-ahead; the command is
                            the option whose end lies farthest from every zone
``inside_zone``             the UAV's position is inside a zone: the guarantee is already
                            lost; the command is the controller's, unchecked
``stale``                   (online only) no state heard for longer than the allowed age: the
                            command is for the position dead-reckoned from the last one
``emergency_stop``          idealized UAV: no option is zone-admissible, it stops where it is
                            (``Command.choice = -1``), heading kept
==========================  ================================================================

Where several hold, the first of ``inside_zone``, ``stale``, ``emergency_stop``,
``no_safe_continuation`` is given: the most basic loss first.  Codes are small integers
(:data:`STATUSES` indexes them) so that a run records one int8 per UAV and tick.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from hmpc.core.components import Command

#: The statuses, indexed by their code.
STATUSES = ("ok", "no_safe_continuation", "inside_zone", "stale", "emergency_stop")
OK, NO_SAFE_CONTINUATION, INSIDE_ZONE, STALE, EMERGENCY_STOP = range(len(STATUSES))

StatusCodes = NDArray[np.int8]


def command_status(cmd: Command) -> StatusCodes:
    """(U,) codes of what the command itself says: :data:`EMERGENCY_STOP` where
    ``choice = -1``, :data:`NO_SAFE_CONTINUATION` where ``cmd.safe`` is False, else
    :data:`OK`.
    """
    choice = np.asarray(cmd.choice)
    codes = np.zeros(len(choice), dtype=np.int8)
    if cmd.safe is not None:
        codes[~np.asarray(cmd.safe, dtype=bool)] = NO_SAFE_CONTINUATION
    codes[choice < 0] = EMERGENCY_STOP
    return codes


def combine(codes: StatusCodes, inside: NDArray[np.bool_] | None = None,
            stale: NDArray[np.bool_] | None = None) -> StatusCodes:
    """``codes`` with :data:`STALE` where ``stale`` and then :data:`INSIDE_ZONE` where
    ``inside`` (the order of precedence of the module docstring).
    """
    out = np.array(codes, dtype=np.int8)
    if stale is not None:
        out[np.asarray(stale, dtype=bool)] = STALE
    if inside is not None:
        out[np.asarray(inside, dtype=bool)] = INSIDE_ZONE
    return out


def code(choice: int, safe: bool, inside: bool, stale: bool) -> int:
    """One UAV's status code: :func:`combine` of :func:`command_status` for one UAV, in
    plain Python (``hmpc serve``'s ticks, a few UAVs: no numpy call per tick).
    """
    if inside:
        return INSIDE_ZONE
    if stale:
        return STALE
    if choice < 0:
        return EMERGENCY_STOP
    return OK if safe else NO_SAFE_CONTINUATION


def names(codes: StatusCodes | Sequence[int]) -> list[str]:
    """The status names of ``codes``."""
    return [STATUSES[c] for c in (codes.tolist() if isinstance(codes, np.ndarray) else codes)]
