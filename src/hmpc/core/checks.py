"""Checks of input values shared by every layer (their messages name the field)."""

from __future__ import annotations

import datetime as dt
import math
from typing import Any

import numpy as np


def require_finite(**values: Any) -> None:
    """Raise ValueError unless every value is a finite real number (not a bool).

    The message names the field: ``"range must be finite, got inf"``.
    """
    for name, v in values.items():
        if type(v) is float and v - v == 0.0:  # the common case, fast: inf - inf is nan
            continue
        if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
            raise ValueError(f"{name} must be a number, got {v!r}")
        if not math.isfinite(v):
            raise ValueError(f"{name} must be finite, got {v}")


def require_degrees(name: str, v: Any, limit: float) -> None:
    """Raise ValueError unless ``v`` is a finite number of degrees (not a bool) within
    +-``limit``: ``"lat_deg must be a finite number of degrees within +-90, got 91"``.
    """
    if (isinstance(v, bool) or not isinstance(v, int | float | np.floating)
            or not math.isfinite(float(v)) or abs(float(v)) > limit):
        raise ValueError(f"{name} must be a finite number of degrees within +-{limit:,g}, "
                         f"got {v!r}")


def is_integer(v: Any) -> bool:
    """Whether ``v`` is an integer id: a Python or numpy integer, never a bool (``true`` in
    JSON is not 1).
    """
    return isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)


def unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    """A JSON object from its (key, value) pairs, refusing a key given twice: the
    ``object_pairs_hook`` of :func:`json.loads` (which would keep the last silently).

    Raises
    ------
    ValueError
        ``duplicate key 'seed'``.
    """
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def parse_utc(text: str, name: str, require_zone: bool = False,
              example: str = "2026-06-01T12:00:00Z") -> dt.datetime:
    """An ISO 8601 time (``2026-06-01T12:00:00Z``) as an aware UTC datetime.

    A time without a zone is UTC, or, with ``require_zone``, an error (a scenario's
    ``epoch`` must say its zone).  ``name`` names the field in the errors.

    Raises
    ------
    ValueError
        Not an ISO 8601 time, or (``require_zone``) one without a zone.
    """
    try:
        t = dt.datetime.fromisoformat(text)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: not an ISO 8601 time: {text!r} (e.g. {example})") from None
    if t.tzinfo is None:
        if require_zone:
            raise ValueError(f"{name}: {text!r} has no time zone (end it with Z for UTC)")
        t = t.replace(tzinfo=dt.UTC)
    return t.astimezone(dt.UTC)
