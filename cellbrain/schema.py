"""JSON Schemas of the flags and rules formats, for editors that complete and check YAML."""

from __future__ import annotations

from typing import Any

from .conditions import CONDITIONS
from .rules import SALIENCE_RANGE, SIDES

_NAME = {"type": "string", "pattern": "^[a-z][a-z0-9_]*$"}
_COLORS = {"type": "array", "items": _NAME}


def flags_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a flags file."""
    stripes = {"type": "array", "items": _NAME, "minItems": 1}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "cellbrain flag set",
        "type": "object",
        "additionalProperties": False,
        "required": ["inventory", "flags"],
        "properties": {
            "inventory": {
                "description": "big blocks in the robot's stock, colour -> count",
                "type": "object",
                "minProperties": 1,
                "propertyNames": {**_NAME, "not": {"const": "violet"}},
                "additionalProperties": {"type": "integer", "minimum": 0},
            },
            "flags": {
                "description": "flag name -> stripes in assembly order",
                "type": "object",
                "minProperties": 1,
                "additionalProperties": {
                    "oneOf": [
                        stripes,
                        {
                            "type": "object",
                            "additionalProperties": False,
                            "required": ["stripes"],
                            "properties": {
                                "stripes": stripes,
                                "weight": {"type": "number", "exclusiveMinimum": 0, "default": 1},
                            },
                        },
                    ]
                },
            },
        },
    }


def rules_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a rules file."""
    lo, hi = SALIENCE_RANGE
    when = {
        "type": ["object", "null"],
        "additionalProperties": False,
        "properties": {
            "delivered": {**_COLORS, "description": "accepted stripes of the flag in progress, in order"},
            "rejected": {**_COLORS, "description": "colours refused since the last accepted stripe (a set)"},
            "grasped": {**_NAME, "description": "object the operator holds"},
            "min_confidence": {"type": "number", "minimum": 0, "maximum": 1},
            "user_side": {"enum": list(SIDES)},
            "holding": {**_NAME, "description": "colour of the block in the operator's hand"},
        },
        "dependentRequired": {"min_confidence": ["grasped"]},
    }
    for cond in CONDITIONS.extras():  # registered conditions (plugins)
        prop: dict[str, Any] = {"description": cond.help or f"registered condition {cond.name!r}"}
        if cond.type is float:
            bounds = {"type": "object", "additionalProperties": False, "minProperties": 1}
            bounds["properties"] = {"min": {"type": "number"}, "max": {"type": "number"}}
            prop["oneOf"] = [{"type": "number"}, bounds]
        else:
            prop["type"] = {str: "string", bool: "boolean", int: "integer"}[cond.type]
        when["properties"][cond.name] = prop  # type: ignore[index]
    rule = {
        "type": "object",
        "additionalProperties": False,
        "required": ["name", "when", "then"],
        "properties": {
            "name": {"type": "string", "pattern": "\\S", "description": "unique; not blank"},
            "when": when,
            "then": {
                "type": "object",
                "additionalProperties": False,
                "minProperties": 1,
                "maxProperties": 1,
                "properties": {
                    "fetch": _NAME,
                    "anticipate": {"const": False, "description": "hold back: wait to be asked"},
                    "decline": {
                        "type": "string",
                        "pattern": "\\S",
                        "description": "decline the pending requests with this reason",
                    },
                },
            },
            "salience": {"type": "integer", "minimum": lo, "maximum": hi, "default": 0},
        },
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "cellbrain rules",
        "type": "object",
        "additionalProperties": False,
        "required": ["rules"],
        "properties": {"rules": {"type": "array", "items": rule}},
    }


SCHEMAS = {"flags": flags_schema, "rules": rules_schema}
