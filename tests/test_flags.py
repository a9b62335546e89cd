from __future__ import annotations

import contextlib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import cellbrain
from cellbrain.flags import Flag, FlagSet, parse_flags


def problems(text: str) -> list[str]:
    with pytest.raises(cellbrain.ConfigError) as info:
        parse_flags(text, "flags.yaml")
    return [str(p) for p in info.value.problems]


def test_default_flags_are_the_thesis_set(flags):
    assert dict(flags.inventory) == {
        "red": 2,
        "dark_blue": 2,
        "light_blue": 2,
        "white": 1,
        "yellow": 1,
        "green": 1,
        "orange": 1,
    }
    assert len(flags.flags) == 14
    assert "Nigeria" not in flags.flags
    assert flags.flags["Peru"].stripes == ("red", "white", "red")
    assert flags.flags["St. Vincent Grenadines"].stripes == ("dark_blue", "yellow", "green")
    assert all(f.weight == 1.0 for f in flags.flags.values())


def test_weighted_form():
    fs = parse_flags(
        "inventory: {red: 2, white: 1}\nflags:\n  Peru: {stripes: [red, white, red], weight: 2.5}\n"
    )
    assert fs.flags["Peru"] == Flag("Peru", ("red", "white", "red"), 2.5)


def test_any_stripe_count_and_new_colours():
    fs = parse_flags(
        "inventory: {teal: 3, mauve: 1}\nflags:\n  One: [mauve]\n  Five: [teal, mauve, teal, teal]\n"
    )
    assert fs.flags["One"].stripes == ("mauve",)
    assert len(fs.flags["Five"].stripes) == 4


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("", ["flags.yaml:1:1: file is empty; expected a mapping with 'inventory' and 'flags'"]),
        (
            "- a\n",
            [
                "flags.yaml:1:1: expected a mapping with 'inventory' and 'flags' at the top level, found a list of 1 item"
            ],
        ),
        (
            "inventory: {red: 1}\nflag:\n  A: [red]\n",
            [
                "flags.yaml:1:1: the flag file has no 'flags'; add it",
                "flags.yaml:2:1: unknown key 'flag' in the flag file; did you mean 'flags'?",
            ],
        ),
        (
            "inventory: {green: 1, white: 1}\nflags:\n  Nigeria: [green, white, green]\n",
            [
                "flags.yaml:3:12: flag 'Nigeria' needs 2 'green' blocks but the inventory holds 1; "
                "add blocks or drop the flag"
            ],
        ),
        (
            "inventory: {red: 1}\nflags:\n  A: [red, gren]\n",
            ["flags.yaml:3:12: unknown colour 'gren'; known: red"],
        ),
        (
            "inventory: {red: 1, green: 1}\nflags:\n  A: [red, gren]\n",
            ["flags.yaml:3:12: unknown colour 'gren'; did you mean 'green'?"],
        ),
        (
            "inventory: {red: -1}\nflags: {A: [red]}\n",
            ["flags.yaml:1:18: negative count -1 for 'red'; use 0 or more"],
        ),
        (
            "inventory: {red: 1.5}\nflags: {A: [red]}\n",
            ["flags.yaml:1:18: expected a whole number of 'red' blocks, found the number 1.5"],
        ),
        (
            "inventory: {red: yes}\nflags: {A: [red]}\n",
            ["flags.yaml:1:18: expected a whole number of 'red' blocks, found the string 'yes'"],
        ),
        (
            "inventory: {red: 1}\nflags:\n  A: []\n",
            ["flags.yaml:3:6: flag 'A' has no stripes; list at least one colour"],
        ),
        (
            "inventory: {red: 1}\nflags:\n  A: red\n",
            ["flags.yaml:3:6: expected flag 'A' as a list of stripe colours, found the string 'red'"],
        ),
        (
            "inventory: {red: 1}\nflags:\n  A: {stripes: [red], wieght: 2}\n",
            ["flags.yaml:3:23: unknown key 'wieght' in flag 'A'; did you mean 'weight'?"],
        ),
        (
            "inventory: {red: 1}\nflags:\n  A: {stripes: [red], weight: -1}\n",
            [
                "flags.yaml:3:31: expected a positive weight of at most 1e+12 for flag 'A', found the number -1"
            ],
        ),
        (
            "inventory: {red: 1}\nflags:\n  A: {weight: 2}\n",
            ["flags.yaml:3:6: flag 'A' has no 'stripes'; add it"],
        ),
        (
            "inventory: {Red: 1}\nflags: {A: [red]}\n",
            ["flags.yaml:1:13: expected a colour as a snake_case name, found the string 'Red'"],
        ),
        (
            "inventory: {red: 1, violet: 1}\nflags: {A: [red]}\n",
            ["flags.yaml:1:21: colour 'violet' is reserved for the wrong-block signal; rename it"],
        ),
        (
            "inventory: {}\nflags: {A: [red]}\n",
            ["flags.yaml:1:12: expected 'inventory' as a mapping colour -> count, found an empty mapping"],
        ),
        (
            "inventory: {red: 1}\nflags: []\n",
            ["flags.yaml:2:8: expected 'flags' as a mapping name -> stripes, found an empty list"],
        ),
        (
            "inventory: {red: 1}\nflags:\n  A: [red]\n  A: [red]\n",
            ["flags.yaml:4:3: duplicate key 'A' (first defined at line 3); remove or rename one"],
        ),
    ],
)
def test_errors(text, expected):
    assert problems(text) == expected


def test_all_problems_reported_at_once():
    text = (
        "inventory:\n  red: -1\n  blue: two\nflags:\n  A: [red, gren]\n  B: []\n"
        "  C: {stripes: [blue], wieght: 2}\n"
    )
    assert problems(text) == [
        "flags.yaml:2:8: negative count -1 for 'red'; use 0 or more",
        "flags.yaml:3:9: expected a whole number of 'blue' blocks, found the string 'two'",
        "flags.yaml:5:12: unknown colour 'gren'; known: blue, red",
        "flags.yaml:6:6: flag 'B' has no stripes; list at least one colour",
        "flags.yaml:7:24: unknown key 'wieght' in flag 'C'; did you mean 'weight'?",
    ]


def test_config_error_carries_position(write):
    path = write("bad.yaml", "inventory: {red: 1}\nflags:\n  A: [blue]\n")
    with pytest.raises(cellbrain.ConfigError) as info:
        cellbrain.load_flags(path)
    assert (info.value.path, info.value.line, info.value.column) == (str(path), 3, 7)
    assert isinstance(info.value, cellbrain.CellbrainError)


def test_unknown_flag_name_suggests(flags):
    with pytest.raises(cellbrain.UnknownNameError, match=r"unknown flag 'Peur'; did you mean 'Peru'\?"):
        flags.flag("Peur")


colour = st.from_regex(r"[a-z][a-z0-9_]{0,8}", fullmatch=True).filter(lambda c: c != "violet")


@st.composite
def flag_sets(draw: st.DrawFn) -> FlagSet:
    colours = draw(st.lists(colour, min_size=1, max_size=6, unique=True))
    inventory = {c: draw(st.integers(0, 4)) for c in colours}
    usable = [c for c in colours if inventory[c] > 0]
    if not usable:
        inventory[colours[0]] = 1
        usable = [colours[0]]
    names = draw(
        st.lists(
            st.text(
                st.characters(codec="utf-8", exclude_categories=("Cs", "Cc")), min_size=1, max_size=12
            ).filter(lambda s: s.strip() == s),
            min_size=1,
            max_size=5,
            unique=True,
        )
    )
    flags = {}
    for name in names:
        stripes = draw(st.lists(st.sampled_from(usable), min_size=1, max_size=6))
        stripes = [c for i, c in enumerate(stripes) if stripes[: i + 1].count(c) <= inventory[c]] or [
            usable[0]
        ]
        weight = draw(st.sampled_from([1.0, 0.5, 2.0, 3.25]))
        if all(f.stripes != tuple(stripes) for f in flags.values()):  # flags differ by their stripes
            flags[name] = Flag(name, tuple(stripes), weight)
    return FlagSet(inventory, flags)


@settings(max_examples=150, deadline=None)
@given(flag_sets())
def test_valid_flag_sets_round_trip(fs):
    loaded = parse_flags(fs.to_yaml())
    assert loaded == fs
    assert list(loaded.flags) == list(fs.flags)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=400))
def test_arbitrary_text_raises_only_config_error(text):
    with contextlib.suppress(cellbrain.ConfigError):
        parse_flags(text, "x.yaml")


@settings(max_examples=200, deadline=None)
@given(
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.text(max_size=5),
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3),
        max_leaves=12,
    )
)
def test_arbitrary_structures_raise_only_config_error(value):
    import yaml

    with contextlib.suppress(cellbrain.ConfigError):
        parse_flags(yaml.safe_dump({"inventory": value, "flags": value}), "x.yaml")


def test_two_flags_with_the_same_stripes_are_refused(write):
    """The cell tells flags apart by their stripes only: the learned policy never counted
    either, and a live cell named every such flag after the first."""
    path = write(
        "twins.yaml", "inventory: {red: 2, white: 1}\nflags:\n  A: [red, white]\n  B: [red, white]\n"
    )
    with pytest.raises(cellbrain.ConfigError) as err:
        cellbrain.load_flags(path)
    assert str(err.value) == (
        f"{path}:4:6: flag 'B' has the same stripes as 'A' (red, white); the cell cannot tell them "
        "apart: keep one (with the weights added)"
    )
