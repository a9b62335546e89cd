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


def test_every_duplicate_key_is_said_at_once():
    """Regression: the first one stopped the reading, so a file with three took three runs."""
    text = "a: 1\nb: {x: 1, x: 2}\na: 3\nb: 4\n"
    assert messages(text) == [
        "f.yaml:2:11: duplicate key 'x' (first defined at line 2); remove or rename one",
        "f.yaml:3:1: duplicate key 'a' (first defined at line 1); remove or rename one",
        "f.yaml:4:1: duplicate key 'b' (first defined at line 2); remove or rename one",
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


@pytest.mark.parametrize("encoding", ["utf-16", "utf-16-be", "utf-32"])
def test_a_utf16_or_utf32_file_is_named_for_its_encoding(tmp_path, encoding):
    """Regression: called a binary file. (The BOM-less big-endian UTF-16 has NULs: binary.)"""
    path = tmp_path / "w.yaml"
    bom = {"utf-16-be": "\ufeff"}.get(encoding, "")
    path.write_bytes((bom + "flags: {}\n").encode(encoding))
    with pytest.raises(ConfigError) as info:
        _yaml.load(path)
    name = encoding[:6].upper()
    assert str(info.value) == f"{path}:1:1: {name} text, expected UTF-8: save the file as UTF-8"


def test_a_byte_that_is_not_utf8_is_placed_at_its_line_and_column(tmp_path):
    path = tmp_path / "l.yaml"
    path.write_bytes("flags:\n  Fé: {stripes: [r".encode() + b"\xe9d]}\n")
    with pytest.raises(ConfigError) as info:
        _yaml.load(path)
    # line 2, after "  Fé: {stripes: [r" (18 characters, 19 bytes)
    assert str(info.value) == f"{path}:2:19: not UTF-8 text (byte 26); save the file as UTF-8"
    with pytest.raises(ConfigError, match="file not found"):
        _yaml.load(tmp_path / "missing.yaml")


def test_after_a_byte_order_mark_a_bad_byte_is_counted_in_the_file(tmp_path):
    """Regression: the mark's 3 bytes were left out of the byte count."""
    path = tmp_path / "l.yaml"
    path.write_bytes(b"\xef\xbb\xbfa: caf\xe9\n")
    with pytest.raises(ConfigError) as info:
        _yaml.load(path)
    assert str(info.value) == f"{path}:1:7: not UTF-8 text (byte 9); save the file as UTF-8"
    with pytest.raises(ConfigError, match="is a folder, expected a YAML file"):
        _yaml.load(tmp_path)


@given(st.text(max_size=300))
def test_arbitrary_text_only_raises_config_error(text):
    try:
        _yaml.parse(text, "f.yaml")
    except ConfigError as exc:
        assert exc.line >= 1 and exc.column >= 1


def _tree_or_problems(compose, text: str) -> object:
    """Every value with its position, or the problems' lines."""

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

    try:
        return tree(compose(text))
    except ConfigError as exc:
        return [str(p) for p in exc.problems]


def _two_passes(text: str) -> _yaml.Node | None:
    root = _yaml._compose_checked(text, "f.yaml")
    return None if root is None else _yaml._Builder("f.yaml").build(root)


YAMLISH = st.text(st.sampled_from([*"ab:-[]{},'\"#&*!|>?%@ \n\t.019~", "é", "\x85", "\ufeff"]), max_size=60)


@given(st.one_of(YAMLISH, st.text(max_size=120)))
def test_one_pass_reads_every_text_as_the_two_passes_did(text):
    """Composing in one pass (the depth guarded on the way) gives the same values, positions and
    problems as checking the depth over the events first and composing after."""
    assert _tree_or_problems(lambda t: _yaml.parse(t, "f.yaml"), text) == _tree_or_problems(_two_passes, text)


@pytest.mark.parametrize("depth", [_yaml.MAX_DEPTH, _yaml.MAX_DEPTH + 1, _yaml.MAX_DEPTH + 2, 400])
@pytest.mark.parametrize("kind", ["[", "{a: "])
def test_nesting_at_and_past_the_limit_reads_as_the_two_passes_did(depth, kind):
    close = "]" if kind == "[" else "}"
    text = "k: " + kind * depth + "1" + close * depth + "\n"
    assert _tree_or_problems(lambda t: _yaml.parse(t, "f.yaml"), text) == _tree_or_problems(_two_passes, text)


def test_the_project_files_read_as_the_two_passes_did():
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    files = sorted(
        p for d in ("flags", "rules", "sim", "examples", "benchmarks") for p in (root / d).glob("*.yaml")
    )
    assert len(files) >= 8
    for path in files:
        text = path.read_text(encoding="utf-8")
        assert _tree_or_problems(lambda t: _yaml.parse(t, "f.yaml"), text) == _tree_or_problems(
            _two_passes, text
        )


def test_a_long_string_is_cut_in_a_message(tmp_path):
    """Regression: a text file given as a layout was quoted whole in a one-line message."""
    path = tmp_path / "passwd.yaml"
    path.write_text("root:x:0:0:root:/root:/bin/bash daemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n")
    assert _yaml.describe(_yaml.load(path).value) == (
        "the string 'root:x:0:0:root:/root:/bin/bash daemon:x:1:1:daemon:/usr..."
    )
