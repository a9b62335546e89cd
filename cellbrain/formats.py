"""One model per file format: the shape of flag and rule files, in one place.

Each format is a pydantic model. The JSON Schema that editors read (``cellbrain schema``) is
generated from it, and the loaders (``cellbrain.flags``, ``cellbrain.rules``) take their keys,
ranges and patterns from it and check every file they accept against it, so the two cannot
disagree on a file's shape. What a shape cannot say — a colour the flag set does not know, a
rule name used twice, a rule that fetches what it refuses — the loaders check beside it, with
``file:line:col`` and every problem at once.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StringConstraints,
    ValidationError,
    model_validator,
)
from pydantic.json_schema import SkipJsonSchema

NAME_PATTERN = "^[a-z][a-z0-9_]*$"
WRONG_BLOCK = "violet"  # the colour of the wrong-block signal: never a block in the stock
SALIENCE_RANGE = (-1000, 1000)
SIDES = ("left", "right")

Name = Annotated[str, StringConstraints(pattern=NAME_PATTERN)]
CONTROL = r"\x00-\x1f\x7f-\x9f"  # control characters: never in a name or a reason
TEXT_PATTERN = rf"^[^{CONTROL}]*[^\s{CONTROL}][^{CONTROL}]*$"  # printable, not blank
Text = Annotated[str, StringConstraints(pattern=TEXT_PATTERN)]


def whole(value: Any) -> Any:
    """A whole number: an int, or a float without a fractional part (``2.0``, as JSON Schema's
    ``integer`` reads it); never a boolean."""
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


Whole = Annotated[int, BeforeValidator(whole)]
Absent = SkipJsonSchema[None]  # an optional key: absent, never null (``_given`` refuses null)


def _given(data: Any) -> Any:
    """A mapping's keys that are present must have values: null is not "absent"."""
    if isinstance(data, dict):
        nulls = [k for k, v in data.items() if v is None]
        if nulls:
            raise ValueError(f"{', '.join(map(repr, nulls))} given without a value")
    return data


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)


# -- flags ----------------------------------------------------------------------------------


Stripes = Annotated[list[Name], Field(min_length=1)]


class FlagEntry(_Strict):
    """A flag with a weight: how often it is built, relative to the others."""

    stripes: Stripes = Field(description="the flag's stripes in assembly order")
    weight: float = Field(1.0, gt=0, description="relative frequency of the flag (default 1)")


class FlagsFile(_Strict):
    """A flag set: the blocks in the robot's stock and the flags the cell builds from them."""

    model_config = ConfigDict(title="cellbrain flag set")

    inventory: dict[Name, Annotated[int, Field(ge=0), BeforeValidator(whole)]] = Field(
        min_length=1,
        description="big blocks in the robot's stock, colour -> count",
        json_schema_extra={"propertyNames": {"pattern": NAME_PATTERN, "not": {"const": WRONG_BLOCK}}},
    )
    flags: dict[str, Stripes | FlagEntry] = Field(
        min_length=1, description="flag name -> stripes in assembly order (or {stripes, weight})"
    )

    @model_validator(mode="after")
    def _reserved(self) -> FlagsFile:
        if WRONG_BLOCK in self.inventory:
            raise ValueError(f"colour {WRONG_BLOCK!r} is reserved for the wrong-block signal")
        return self


# -- rules ----------------------------------------------------------------------------------


class When(BaseModel):
    """The situation a rule matches; an absent key matches anything (absent keys default to
    ``None``; a key that is present must have its type). Registered conditions (a plugin's)
    are further keys, added to the schema while their plugin is loaded."""

    model_config = ConfigDict(
        extra="allow", strict=True, json_schema_extra={"dependentRequired": {"min_confidence": ["grasped"]}}
    )

    delivered: list[Name] | Absent = Field(
        None, description="accepted stripes of the flag in progress, in order"
    )
    rejected: list[Name] | Absent = Field(
        None, description="colours refused since the last accepted stripe (a set)"
    )
    grasped: Name | Absent = Field(None, description="object the operator holds")
    min_confidence: Annotated[float, Field(ge=0, le=1)] | Absent = Field(
        None, description="least confidence of 'grasped'"
    )
    user_side: Literal["left", "right"] | Absent = Field(
        None, description="side of the table the operator is on"
    )
    holding: Name | Absent = Field(None, description="colour of the block in the operator's hand")

    _given = model_validator(mode="before")(staticmethod(_given))

    @model_validator(mode="after")
    def _confidence_of_a_grasp(self) -> When:
        if self.min_confidence is not None and self.grasped is None:
            raise ValueError("'min_confidence' needs 'grasped' beside it")
        return self


class Then(_Strict):
    """What a rule does: exactly one of fetch, anticipate (false) and decline."""

    model_config = ConfigDict(
        json_schema_extra={"minProperties": 1, "maxProperties": 1},
    )

    fetch: Name | Absent = Field(None, description="the colour to fetch")
    anticipate: Literal[False] | Absent = Field(None, description="hold back: wait to be asked")
    decline: Text | Absent = Field(None, description="decline the pending requests with this reason")

    @model_validator(mode="before")
    @classmethod
    def _exactly_one(cls, data: Any) -> Any:
        _given(data)
        if isinstance(data, dict) and len(data) != 1:
            raise ValueError("'then' needs exactly one of fetch, anticipate: false and decline")
        return data


class Rule(_Strict):
    """One anticipation rule."""

    name: Text = Field(description="unique; not blank")
    when: When | None
    then: Then
    salience: Whole = Field(0, ge=SALIENCE_RANGE[0], le=SALIENCE_RANGE[1], description="higher fires first")


class RulesFile(_Strict):
    """A rule file: anticipation rules ("when this situation, fetch that") in file order."""

    model_config = ConfigDict(title="cellbrain rules")

    rules: list[Rule]


def keys(model: type[BaseModel]) -> tuple[str, ...]:
    """The keys a model's mapping may have, in declaration order."""
    return tuple(model.model_fields)


def required(model: type[BaseModel]) -> tuple[str, ...]:
    """The keys a model's mapping must have."""
    return tuple(name for name, f in model.model_fields.items() if f.is_required())


def shape_errors(model: type[BaseModel], data: Any) -> list[tuple[tuple[int | str, ...], str]]:
    """(path of keys and indexes, message) for each way ``data`` breaks ``model``'s shape."""
    try:
        model.model_validate(data)
    except ValidationError as exc:
        return [(tuple(e["loc"]), e["msg"]) for e in exc.errors()]
    return []


def json_schema(model: type[BaseModel]) -> dict[str, Any]:
    """The model's JSON Schema (draft 2020-12)."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **model.model_json_schema()}
