"""The base of the scenario models: the error type, the strict frozen model, dump helpers.

Every scenario model derives from :class:`_Model` (unknown fields refused, frozen, finite
floats); :class:`_DropNone` leaves optional fields out of a dump while None, so adding one
keeps older ``scenario.json`` files, and the run ids hashed from them, as they were.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidationError,
    model_serializer,
)
from pydantic_core import PydanticCustomError

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class ScenarioError(ValueError):
    """A scenario that cannot be loaded or is invalid; the message names the field."""


class _Model(BaseModel):
    # allow_inf_nan=False: every float field, nested ones (lists, polygon vertices) included,
    # rejects NaN and +-inf as "Input should be a finite number", naming the field.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


#: ``model_dump(context=KEEP_ALL)``: every field, the ones a dump leaves out at their default
#: included (what ``--set`` and sweep overrides may name).
KEEP_ALL: dict[str, bool] = {"keep_all": True}


def _keep_all(info: SerializationInfo) -> bool:
    ctx = info.context
    return isinstance(ctx, dict) and bool(ctx.get("keep_all"))


class _DropNone(_Model):
    """A model whose optional fields in :attr:`_drop_none` are left out of its dump while None.

    New optional fields (the geodetic inputs) so leave the ``scenario.json`` of every older
    scenario, and the run ids hashed from it, as they were.
    """

    _drop_none: ClassVar[tuple[str, ...]] = ()

    @model_serializer(mode="wrap")
    def _without_none(self, handler: SerializerFunctionWrapHandler,
                      info: SerializationInfo) -> Any:
        out = handler(self)
        if isinstance(out, dict) and not _keep_all(info):
            for k in self._drop_none:
                if out.get(k, 0) is None:
                    del out[k]
        return out


#: The tags of tagged unions (``[tracker]``'s filters), left out of an error's field path:
#: ``tracker.power_prior_sigma_db``, not ``tracker.power-ekf.power_prior_sigma_db``.
UNION_TAGS: set[str] = set()


def format_validation_error(err: ValidationError, source: str) -> str:
    """One line per problem: ``source: field.path: message``."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"] if not (isinstance(p, str) and p in UNION_TAGS))
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown field"
        msg = msg.removeprefix("Value error, ")
        # Cross-field checks name their field(s) in the message itself.
        lines.append(f"{source}: {loc}: {msg}" if loc else f"{source}: {msg}")
    return "\n".join(lines)


def one_of(value: str, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``, else pydantic's own literal error ("Input
    should be 'a', 'b' or 'c'"), for choices that plug-ins extend at run time (the sensor
    kinds of :mod:`hmpc.sensors.registry`).
    """
    if value in allowed:
        return value
    quoted = [repr(a) for a in allowed]
    expected = quoted[0] if len(quoted) == 1 else f"{', '.join(quoted[:-1])} or {quoted[-1]}"
    raise PydanticCustomError("literal_error", "Input should be {expected}",
                              {"expected": expected})
