"""JSON Schemas of the flags and rules formats, for editors that complete and check YAML.

Both are generated from the formats' models (``cellbrain.formats``), the same models the
loaders check every file against; the rules schema also lists the registered conditions of
loaded plugins.
"""

from __future__ import annotations

from typing import Any

from .conditions import CONDITIONS
from .formats import FlagsFile, RulesFile, json_schema


def _without_null_defaults(node: Any) -> Any:
    """Drop ``"default": null`` (an absent key, not a null value, is what the formats mean)."""
    if isinstance(node, dict):
        return {k: _without_null_defaults(v) for k, v in node.items() if not (k == "default" and v is None)}
    if isinstance(node, list):
        return [_without_null_defaults(v) for v in node]
    return node


def flags_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a flags file."""
    out: dict[str, Any] = _without_null_defaults(json_schema(FlagsFile))
    return out


def rules_schema() -> dict[str, Any]:
    """JSON Schema (draft 2020-12) of a rules file, with the registered conditions."""
    schema: dict[str, Any] = _without_null_defaults(json_schema(RulesFile))
    when = schema["$defs"]["When"]
    when["additionalProperties"] = False  # the model lets registered conditions through
    for cond in CONDITIONS.extras():  # registered conditions (plugins)
        prop: dict[str, Any] = {"description": cond.help or f"registered condition {cond.name!r}"}
        if cond.type is float:
            bounds = {"type": "object", "additionalProperties": False, "minProperties": 1}
            bounds["properties"] = {"min": {"type": "number"}, "max": {"type": "number"}}
            prop["oneOf"] = [{"type": "number"}, bounds]
        else:
            prop["type"] = {str: "string", bool: "boolean", int: "integer"}[cond.type]
        when["properties"][cond.name] = prop
    return schema


SCHEMAS = {"flags": flags_schema, "rules": rules_schema}
