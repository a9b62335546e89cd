from __future__ import annotations

import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cellbrain import _yaml
from cellbrain.errors import ConfigError


def messages(text: str) -> list[str]:
    with pytest.raises(ConfigError) as info:
        _yaml.parse(text, "f.yaml")
    return [str(p) for p in info.value.problems]


def test_positions_are_one_based():
    root = _yaml.parse("a:\n  b: [1, x]\n", "f.yaml")
    assert root is not None
    b = root.value["a"].value["b"]
    assert (b.line, b.column) == (2, 6)
    assert root.value["a"].key_pos["b"] == (2, 3)
    assert root.plain() == {"a": {"b": [1, "x"]}}


@pytest.mark.parametrize("word", ["yes", "no", "on", "off", "y", "n", "Yes", "OFF"])
def test_yaml11_booleans_stay_strings(word):
    root = _yaml.parse(f"k: {word}\n{word}: 1\n", "f.yaml")
    assert root.plain() == {"k": word, word: 1}


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("true", True),
        ("false", False),
        ("~", None),
        ("", None),
        ("12", 12),
        ("-3", -3),
        ("1.5", 1.5),
        ("1e3", 1000.0),
        ("'12'", "12"),
        ("0x10", "0x10"),
        ("1_000", "1_000"),
    ],
)
def test_scalars(text, value):
    assert _yaml.parse(f"k: {text}\n", "f.yaml").plain() == {"k": value}


def test_duplicate_key_is_an_error():
    assert messages("a: 1\nb: 2\na: 3\n") == [
        "f.yaml:3:1: duplicate key 'a' (first defined at line 1); remove or rename one"
    ]


def test_python_tags_are_refused():
    assert messages("a: !!python/object/apply:os.system ['echo hi']\n") == [
        "f.yaml:1:4: YAML tag 'tag:yaml.org,2002:python/object/apply:os.system' is not allowed; "
        "write plain values"
    ]


def test_custom_tags_are_refused():
    assert messages("a: !thing 1\n") == ["f.yaml:1:4: YAML tag '!thing' is not allowed; write plain values"]


def test_alias_bomb_fails_fast():
    lines = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    for prev, name in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{name}: &{name} [{','.join(['*' + prev] * 9)}]")
    start = time.perf_counter()
    (msg,) = messages("\n".join(lines) + "\n")
    assert time.perf_counter() - start < 2.0  # 9**9 values if expanded
    assert msg.endswith(
        "document expands to more than 100000 values (aliases nested too deep?); write the values out"
    )


def test_small_aliases_work():
    assert _yaml.parse("a: &x [1, 2]\nb: *x\n", "f.yaml").plain() == {"a": [1, 2], "b": [1, 2]}


def test_syntax_error_has_position():
    assert messages("a: [1, 2\n") == ["f.yaml:2:1: invalid YAML: expected ',' or ']', but got '<stream end>'"]


def test_several_documents_are_an_error():
    (msg,) = messages("a: 1\n---\nb: 2\n")
    assert msg.startswith("f.yaml:2:1: invalid YAML:")


def test_empty_document_is_none():
    assert _yaml.parse("# only a comment\n", "f.yaml") is None


def test_binary_and_missing_files(tmp_path):
    binary = tmp_path / "b.yaml"
    binary.write_bytes(b"\x00\x01\x02")
    with pytest.raises(ConfigError, match="binary file, expected YAML text") as info:
        _yaml.load(binary)
    assert (info.value.line, info.value.column) == (1, 1)
    latin = tmp_path / "l.yaml"
    latin.write_bytes("a: caf\xe9\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"not UTF-8 text \(byte 6\)"):
        _yaml.load(latin)
    with pytest.raises(ConfigError, match="file not found"):
        _yaml.load(tmp_path / "missing.yaml")
    with pytest.raises(ConfigError, match="is a directory"):
        _yaml.load(tmp_path)


@given(st.text(max_size=300))
def test_arbitrary_text_only_raises_config_error(text):
    try:
        _yaml.parse(text, "f.yaml")
    except ConfigError as exc:
        assert exc.line >= 1 and exc.column >= 1


def composed_both_ways(text: str) -> tuple[object, object]:
    """The Node tree (values and every position) from libyaml's fast path and from the pure
    parser, or the error each raised."""

    def tree(node: _yaml.Node | None) -> object:
        if node is None:
            return None
        if isinstance(node.value, dict):
            inner: object = {k: (node.key_pos[k], tree(v)) for k, v in node.value.items()}
        elif isinstance(node.value, list):
            inner = [tree(v) for v in node.value]
        else:
            inner = (type(node.value).__name__, node.value)
        return (node.line, node.column, inner)

    def pure() -> object:
        try:
            return tree(_yaml._Builder("f.yaml").build(_yaml._compose(text, "f.yaml")))
        except ConfigError as exc:
            return [str(p) for p in exc.problems]
        except AttributeError:  # an empty document: nothing to build
            return None

    def public() -> object:
        try:
            return tree(_yaml.parse(text, "f.yaml"))
        except ConfigError as exc:
            return [str(p) for p in exc.problems]

    return public(), pure()


def test_the_project_files_read_the_same_through_libyaml():
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    files = sorted(
        p for d in ("flags", "rules", "sim", "examples", "benchmarks") for p in (root / d).glob("*.yaml")
    )
    assert len(files) >= 8
    for path in files:
        text = path.read_text(encoding="utf-8")
        assert _yaml._compose_fast(text, "f.yaml")[0], path  # the fast path is taken
        fast, pure = composed_both_ways(text)
        assert fast == pure, path


@pytest.mark.parametrize(
    "text",
    [
        "é: [1, 2]\nbé: ☃x\n  # c\nc: {x: 1, ☃: 2}\n",  # non-ASCII before a value moves no column
        "a: 1\r\nb: [1,\r\n 2]\r\n",  # Windows line ends
        "a: 1\rb: 2\r",  # old Mac line ends
        "a: |\n  two\n  lines\nb: >-\n  folded\n  text\n",
        "x: &a [1, 2]\ny: *a\n",
        "k: 'it''s'\nn: 012\nf: 1e3\ng: .inf\n",
        "a:\n  b: x\nb: [1, 2",  # unterminated: the pure parser's words
        "a: b: c\n",
        "a: 1\na: 2\n",
        "# only a comment\n",
        "a: 1\n---\nb: 2\n",
        "a:\tb\n",  # a tab: the pure parser only
        "a: x\u2028b: y\n",  # a Unicode line separator: the pure parser only
    ],
)
def test_the_fast_path_reads_what_the_pure_parser_reads(text):
    fast, pure = composed_both_ways(text)
    assert fast == pure


@given(
    st.recursive(
        st.one_of(
            st.none(),
            st.booleans(),
            st.integers(-(10**6), 10**6),
            st.floats(allow_nan=False, allow_infinity=False, width=32),
            st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=8),
        ),
        lambda inner: st.one_of(
            st.lists(inner, max_size=4),
            st.dictionaries(st.text(st.characters(codec="utf-8"), min_size=1, max_size=6), inner, max_size=4),
        ),
        max_leaves=12,
    ),
    st.sampled_from([{"default_flow_style": False}, {"default_flow_style": True}, {"allow_unicode": True}]),
)
def test_any_document_reads_the_same_through_libyaml(value, style):
    import yaml

    text = yaml.safe_dump(value, **style)
    fast, pure = composed_both_ways(text)
    assert fast == pure


@given(st.text(max_size=200))
def test_any_text_reads_the_same_through_libyaml(text):
    fast, pure = composed_both_ways(text)
    assert fast == pure
