"""The pydantic base of every configuration class: strict models, the scenario error, the
unions chosen by a ``model`` field, the bounded types, and error messages that name the field.

Every scenario model derives from :class:`_Model` (unknown fields refused, no type coercion,
frozen, finite floats); :class:`_DropNone` leaves optional fields out of a dump while None, so
adding one keeps older ``scenario.json`` files, and the run ids hashed from them, as they
were.  The bounded types (:data:`Coordinate`, :data:`Length`, :data:`Speed`, ...) hold a
value within its physical limit (:mod:`hmpc.core.limits`).
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    SerializationInfo,
    SerializerFunctionWrapHandler,
    ValidationError,
    model_serializer,
)
from pydantic.json_schema import JsonDict
from pydantic_core import PydanticCustomError

from hmpc.core import limits
from hmpc.core.errors import ScenarioError as ScenarioError  # re-exported
from hmpc.core.limits import Limit

Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]


class _Model(BaseModel):
    # allow_inf_nan=False: every float field, nested ones (lists, polygon vertices) included,
    # rejects NaN and +-inf as "Input should be a finite number", naming the field.
    # strict=True: no type coercion, "1" is not a number nor 1.0 an int nor 1 a bool; an int
    # is still a float (speed = 30), an enum or literal is its string.  Tuples are given as
    # lists (TOML and JSON have no tuples): a tuple field is Field(strict=False), which
    # takes a list for the tuple and leaves its items strict.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


def _within(limit: Limit) -> AfterValidator:
    """A validator refusing a value outside ``limit``, saying why."""
    def check(v: float) -> float:
        problem = limit.problem(v)
        if problem is not None:
            raise ValueError(problem)
        return v

    return AfterValidator(check)


def _schema(limit: Limit, lower: bool = True) -> Any:
    """``limit`` in the JSON Schema (``hmpc schema``): maximum, and minimum if ``lower``."""
    bounds: JsonDict = {"maximum": limit.hi}
    if lower:
        bounds["minimum"] = limit.lo
    return Field(json_schema_extra=bounds)


def _numpy_int(v: Any) -> Any:
    """A numpy integer as the int it is (an id or seed from an array); anything else, a
    bool or numpy bool included, as given (for the strict int to refuse).
    """
    if isinstance(v, numbers.Integral) and not isinstance(v, int) and (
            type(v).__module__ == "numpy"):
        return int(v)
    return v


# The bounded types: each a float (or int) within its physical limit (hmpc.core.limits).
#: A position coordinate (x, y; circle centres, polygon vertices), m.
Coordinate = Annotated[float, _schema(limits.DISTANCE), _within(limits.DISTANCE)]
#: A length > 0 (radius, range, path step), m.
Length = Annotated[float, Field(gt=0), _schema(limits.DISTANCE, False), _within(limits.DISTANCE)]
#: A length >= 0 (margin), m.
LengthOrZero = Annotated[float, Field(ge=0), _schema(limits.DISTANCE, False),
                         _within(limits.DISTANCE)]
#: A speed > 0, m/s.
Speed = Annotated[float, Field(gt=0), _schema(limits.SPEED, False), _within(limits.SPEED)]
#: A velocity component, m/s.
Velocity = Annotated[float, _schema(limits.SPEED), _within(limits.SPEED)]
#: An acceleration (a turn control), m/s^2.
Acceleration = Annotated[float, _schema(limits.ACCELERATION), _within(limits.ACCELERATION)]
#: An acceleration noise 1-sigma >= 0, m/s^2.
AccelSigma = Annotated[float, Field(ge=0), _schema(limits.ACCELERATION, False),
                       _within(limits.ACCELERATION)]
#: An acceleration noise 1-sigma > 0, m/s^2.
PositiveAccelSigma = Annotated[float, Field(gt=0), _schema(limits.ACCELERATION, False),
                               _within(limits.ACCELERATION)]
#: A turn rate, deg/s (positive: counter-clockwise).
TurnRate = Annotated[float, _schema(limits.TURN_RATE), _within(limits.TURN_RATE)]
#: A heading, deg.
Angle = Annotated[float, _schema(limits.ANGLE), _within(limits.ANGLE)]
#: A radar's mechanical scan rate > 0, deg/s.
ScanRate = Annotated[float, Field(gt=0), _schema(limits.SCAN_RATE), _within(limits.SCAN_RATE)]
#: A time > 0 (a duration, an interval, a time constant), s.
Duration = Annotated[float, Field(gt=0), _schema(limits.TIME, False), _within(limits.TIME)]
#: A time >= 0 (a start, a window's end), s.
Time = Annotated[float, Field(ge=0), _schema(limits.TIME, False), _within(limits.TIME)]
#: A height above the ellipsoid, m.
Altitude = Annotated[float, _schema(limits.ALTITUDE), _within(limits.ALTITUDE)]
#: The 1-sigma bearing error of the ES sensor, deg.
BearingSigma = Annotated[float, _schema(limits.BEARING_SIGMA), _within(limits.BEARING_SIGMA)]
#: The 1-sigma range error as a fraction of the range.
RangeSigmaFrac = Annotated[float, _schema(limits.RANGE_SIGMA_FRAC),
                           _within(limits.RANGE_SIGMA_FRAC)]
#: The 1-sigma error of a measured time, s.
TimingSigma = Annotated[float, _schema(limits.TIMING_SIGMA), _within(limits.TIMING_SIGMA)]
#: A power, dBm.
Power = Annotated[float, _schema(limits.POWER), _within(limits.POWER)]
#: A UAV or emitter id, an integer >= 0 (a numpy integer is taken as its int).
Id = Annotated[int, BeforeValidator(_numpy_int), Field(ge=0), _schema(limits.ID),
               _within(limits.ID)]
#: The master random seed, an integer >= 0.
Seed = Annotated[int, BeforeValidator(_numpy_int), Field(ge=0), _schema(limits.SEED),
                 _within(limits.SEED)]
#: A work budget of one planner call (evaluations, walk work units), an integer >= 1.
Work = Annotated[int, BeforeValidator(_numpy_int), Field(ge=1), _schema(limits.WORK),
                 _within(limits.WORK)]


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


@dataclass(frozen=True)
class ModelChoice:
    """A section made of one configuration class per ``model`` (``[tracker]``,
    ``[sensor]``): the union's tag, the migration of the old flat form, the field names.

    Attributes
    ----------
    configs : mapping of str to model class
        The built-in ``model`` values and their classes.
    plugin : model class
        The class of any other (registered plug-in) ``model``; its tag is ``"plugin"``.
    default : str
        The ``model`` of a table that names none.
    """

    configs: Mapping[str, type[BaseModel]]
    plugin: type[BaseModel]
    default: str

    def __post_init__(self) -> None:
        UNION_TAGS.update(self.configs, {"plugin"})

    def tag(self, v: Any) -> str:
        """The union member of a table or model: its ``model``, or ``"plugin"``."""
        model = v.get("model", self.default) if isinstance(v, dict) else getattr(
            v, "model", self.default)
        return model if model in self.configs else "plugin"

    def every_field(self) -> set[str]:
        """The field names of every built-in class."""
        return {f for c in self.configs.values() for f in c.model_fields}

    def any_field(self) -> set[str]:
        """The field names of every class, the plug-in class's included: what a dotted
        override of this section may name (``--set``).
        """
        return self.every_field() | set(self.plugin.model_fields)

    def migrate(self, data: Any) -> Any:
        """An old flat table (every model's fields in one, before issue 28) in the form of
        its ``model``'s class: the other models' fields, which the old form accepted and
        ignored, are dropped; a field no class has stays, to be reported.
        """
        if not isinstance(data, dict):
            return data
        data = {"model": self.default, **data}
        own = set((self.configs.get(str(data["model"])) or self.plugin).model_fields)
        every = self.every_field()
        return {k: v for k, v in data.items() if k in own or k not in every}


def plugin_choices(schema: dict[str, Any], builtin: Iterable[str], registered: Iterable[str]
                   ) -> None:
    """The JSON Schema of a plug-in class's ``model``: the registered plug-in names (at the
    time ``hmpc schema`` runs), else anything but a built-in's, so that the section's
    ``oneOf`` picks exactly one class.
    """
    own = set(builtin)
    plugins = [m for m in registered if m not in own]
    if plugins:
        schema["enum"] = plugins
    else:
        schema["not"] = {"enum": sorted(own)}
