"""One model per file format: the loaders, the models and the JSON Schemas agree on shape."""

from __future__ import annotations

import re

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cellbrain import formats
from cellbrain.errors import ConfigError
from cellbrain.flags import parse_flags
from cellbrain.rules import RULE_KEYS, THEN_KEYS, WHEN_KEYS, parse_rules
from cellbrain.schema import flags_schema, rules_schema

jsonschema = pytest.importorskip("jsonschema")

GOOD = st.sampled_from(["red", "white", "cup", "blue_2"])
NAMES = st.one_of(GOOD, st.sampled_from(["Red", "2red", "", "  ", "violet", "red\n"]))
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-2000, 2000), st.floats(-2, 2, allow_nan=False), NAMES
)
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=3), st.dictionaries(NAMES, SCALARS, max_size=2))


def mostly(
    good: st.SearchStrategy[object], bad: st.SearchStrategy[object] = VALUES
) -> st.SearchStrategy[object]:
    """``good`` four times in five, else ``bad``: files near the boundary, on both sides of it."""
    return st.integers(0, 4).flatmap(lambda k: good if k else bad)


def _maybe(key: str, value: st.SearchStrategy[object]) -> st.SearchStrategy[dict[str, object]]:
    return st.one_of(st.just({}), value.map(lambda v: {key: v}))


WHEN = mostly(
    st.builds(
        lambda *parts: {k: v for part in parts for k, v in part.items()},
        _maybe("delivered", mostly(st.lists(GOOD, max_size=3))),
        _maybe("rejected", mostly(st.lists(GOOD, max_size=2))),
        _maybe("grasped", mostly(GOOD)),
        _maybe("min_confidence", mostly(st.floats(0, 1))),
        _maybe("user_side", mostly(st.sampled_from(["left", "right"]))),
        _maybe("holding", mostly(GOOD)),
        _maybe("colour", mostly(st.nothing(), VALUES)),
    ),
    st.one_of(st.none(), VALUES),
)
THEN = mostly(
    st.one_of(
        GOOD.map(lambda c: {"fetch": c}), st.just({"anticipate": False}), st.just({"decline": "too late"})
    ),
    st.one_of(
        st.dictionaries(st.sampled_from(["fetch", "anticipate", "decline", "fetsh"]), VALUES, max_size=2),
        VALUES,
    ),
)


@st.composite
def rule_files(draw: st.DrawFn) -> dict[str, object]:
    rules = []
    for i in range(draw(st.integers(0, 2))):
        rule: dict[str, object] = {}
        if draw(mostly(st.just(True), st.just(False))):
            rule["name"] = draw(mostly(st.just(f"rule {i}"), st.one_of(st.just("  "), VALUES)))
        for key, strategy in (("when", WHEN), ("then", THEN), ("salience", mostly(st.integers(-1000, 1000)))):
            if draw(mostly(st.just(True), st.just(False))) or key != "salience":
                rule[key] = draw(strategy)
        if draw(st.integers(0, 9)) == 0:
            rule["priority"] = 1
        rules.append(rule)
    return {"rules": rules}


def _ecma_pattern(validator, pattern, instance, schema):  # type: ignore[no-untyped-def]
    """JSON Schema's ``pattern`` as ECMA-262 reads it: ``$`` only at the very end ("red\\n" does
    not match ``^red$``; Python's ``re``, which the jsonschema package uses, lets it through)."""
    if validator.is_type(instance, "string") and not re.search(
        re.sub(r"(?<!\\)\$$", r"\\Z", pattern), instance
    ):
        yield jsonschema.ValidationError(f"{instance!r} does not match {pattern!r}")


def _schema_says(doc: object, schema: dict[str, object]) -> bool:
    base = jsonschema.validators.validator_for(schema)
    validator = jsonschema.validators.extend(base, {"pattern": _ecma_pattern})(schema)
    return validator.is_valid(doc)


def _loader_says(load: object, doc: object) -> bool:
    try:
        load(yaml.safe_dump(doc), "f.yaml")  # type: ignore[operator]
    except ConfigError:
        return False
    return True


def _semantic_slips(doc: dict[str, object]) -> bool:
    """What only the loader can refuse: a rule that fetches a colour its own 'rejected' refuses."""
    for rule in doc["rules"]:  # type: ignore[attr-defined]
        when, then = rule.get("when"), rule.get("then")
        refused = when.get("rejected") if isinstance(when, dict) else None
        if isinstance(refused, list) and isinstance(then, dict) and then.get("fetch") in refused:
            return True
    return False


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(rule_files())
@example({"rules": [{"name": "rule 0", "when": {"holding": "red\n"}, "then": {"fetch": "red"}}]})
@example({"rules": [{"name": "rule\x00", "when": {}, "then": {"fetch": "red"}}]})
@example({"rules": [{"name": "rule 0", "when": {}, "then": {"decline": "no\tway"}}]})
@example({"rules": [{"name": "a\n", "when": {}, "then": {"fetch": "red"}}]})
def test_a_rule_file_passes_the_loader_exactly_when_it_passes_the_schema(doc):
    by_loader = _loader_says(parse_rules, doc)
    by_schema = _schema_says(doc, rules_schema())
    assert by_loader == (by_schema and not _semantic_slips(doc)), doc


STOCK = {"red": 3, "white": 3, "cup": 3, "blue_2": 3}
FLAG_FILES = st.fixed_dictionaries(
    {
        "inventory": mostly(
            st.just(STOCK),
            st.dictionaries(NAMES, mostly(st.integers(0, 3)), max_size=3).map(lambda d: STOCK | d),
        ),
        "flags": mostly(
            st.dictionaries(
                st.sampled_from(["Peru", "Italy", "x"]),
                mostly(
                    st.one_of(
                        st.lists(GOOD, min_size=1, max_size=3),
                        st.fixed_dictionaries(
                            {"stripes": st.lists(GOOD, min_size=1, max_size=3)},
                            optional={"weight": mostly(st.floats(0.1, 5))},
                        ),
                    ),
                    st.one_of(st.lists(NAMES, max_size=3), VALUES),
                ),
                min_size=1,
                max_size=3,
            )
        ),
    },
    optional={"stock": VALUES},
)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(FLAG_FILES)
def test_a_flag_file_the_loader_passes_has_the_schemas_shape(doc):
    """(The loader also refuses what a shape cannot say: stripes of colours not in the stock.)"""
    if _loader_says(parse_flags, doc):
        assert _schema_says(doc, flags_schema()), doc


def test_the_loaders_keys_come_from_the_models():
    assert RULE_KEYS == ("name", "when", "then", "salience")
    assert THEN_KEYS == ("fetch", "anticipate", "decline")
    assert WHEN_KEYS == ("delivered", "rejected", "grasped", "min_confidence", "user_side", "holding")
    assert formats.required(formats.Rule) == ("name", "when", "then")


def test_a_shape_slip_the_loaders_checks_miss_is_still_reported_with_its_place():
    """The model is the last word: a loader that forgot a check still refuses the file."""
    from cellbrain import _yaml
    from cellbrain._validate import Problems

    root = _yaml.parse(
        "rules:\n  - name: a\n    when: {}\n    then: {fetch: red, anticipate: false}\n", "r.yaml"
    )
    problems = Problems("r.yaml")
    problems.check_shape(root, formats.RulesFile, "the rule file")
    assert [str(p) for p in problems.items] == [
        "r.yaml:4:11: the rule file does not fit its format at rules[0].then: Value error, 'then' needs "
        "exactly one of fetch, anticipate: false and decline; see `cellbrain schema`"
    ]


@pytest.mark.parametrize("schema", [flags_schema, rules_schema], ids=["flags", "rules"])
def test_the_schemas_use_json_schema_words_only(schema):
    """Constraints pydantic cannot place on a union leak as its own words ('ge': ignored by editors)."""
    jsonschema.Draft202012Validator.check_schema(schema())
    leaked = []

    def walk(node, path):
        if isinstance(node, dict):
            leaked.extend(f"{path}.{k}" for k in node if k in {"ge", "le", "gt", "lt", "min_length"})
            for k, v in node.items():
                if k not in {"properties", "patternProperties", "$defs"}:
                    walk(v, f"{path}.{k}")
                else:
                    for name, sub in v.items():
                        walk(sub, f"{path}.{k}.{name}")
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, f"{path}[{i}]")

    walk(schema(), "")
    assert leaked == []
