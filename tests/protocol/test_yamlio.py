"""The strict YAML reader: YAML 1.2 scalars, duplicate keys, alias bounds, positions."""

from __future__ import annotations

import math

import pytest

from trialrunner.errors import InputError
from trialrunner.inputs.yamlio import MAX_NODES, format_path, load_yaml


def _problems(text: str) -> list[str]:
    with pytest.raises(InputError) as info:
        load_yaml(text, "f.yaml")
    return [str(p) for p in info.value.problems]


@pytest.mark.parametrize("word", ["on", "off", "yes", "no", "y", "n", "On", "YES", "Off"])
def test_yaml_11_booleans_stay_text(word: str) -> None:
    # The Norway problem: in YAML 1.1 `NO` (the country code) and `on:` become booleans.
    assert load_yaml(f"{word}: {word}\n", "f").data == {word: word}


@pytest.mark.parametrize(
    ("text", "value"),
    [
        ("true", True),
        ("false", False),
        ("True", True),
        ("FALSE", False),
        ("010", 10),  # decimal, not YAML 1.1 octal
        ("0o17", 15),
        ("0x1f", 31),
        ("-3", -3),
        ("1e3", 1000.0),  # YAML 1.2 float without a dot
        ("2.5", 2.5),
        ("1:30", "1:30"),  # not sexagesimal 90
        ("1_000", "1_000"),
        ("2020-01-02", "2020-01-02"),  # dates stay text
        ("~", None),
        ("null", None),
        ("'true'", "true"),
        ('"5"', "5"),
        ("=", "="),
    ],
)
def test_core_schema_scalars(text: str, value: object) -> None:
    assert load_yaml(f"v: {text}\n", "f").data == {"v": value}


def test_infinity_and_nan_are_read_as_floats() -> None:
    data = load_yaml("a: .inf\nb: -.Inf\nc: .nan\n", "f").data
    assert data["a"] == math.inf and data["b"] == -math.inf and math.isnan(data["c"])


def test_empty_value_is_null() -> None:
    assert load_yaml("a:\nb: 1\n", "f").data == {"a": None, "b": 1}


def test_positions_of_values_and_keys() -> None:
    doc = load_yaml("a: 1\nblocks:\n  - id: x\n    h: [5, 10]\n", "f")
    assert doc.positions[("a",)] == (1, 4)
    assert doc.key_positions[("blocks",)] == (2, 1)
    assert doc.positions[("blocks", 0, "id")] == (3, 9)
    assert doc.positions[("blocks", 0, "h", 1)] == (4, 12)
    # Collections are located at their key; missing paths at their nearest ancestor.
    assert doc.locate(("blocks", 0, "h")) == (4, 5)
    assert doc.locate(("blocks", 0, "h", 1)) == (4, 12)
    assert doc.locate(("blocks", 0, "nope")) == (3, 5)
    assert doc.locate(("a",), prefer_key=True) == (1, 1)


def test_duplicate_keys_are_reported_at_the_second() -> None:
    problems = _problems("a: 1\nb:\n  c: 1\n  c: 2\n")
    assert problems == [
        "f.yaml:4:3: b.c: duplicate key 'c' (first at line 3, column 3); "
        "YAML would silently keep only one value: write it once"
    ]


def test_duplicate_keys_in_flow_mappings() -> None:
    assert _problems("a: {x: 1, x: 2}\n")[0].startswith("f.yaml:1:11: a.x: duplicate key 'x'")


def test_every_problem_of_a_file_is_reported() -> None:
    assert len(_problems("a: 1\na: 2\nb: !!binary aGk=\nb: 3\n")) == 3


def test_alias_bomb_is_refused_without_expanding() -> None:
    lines = ["a: &a [x, x, x, x, x, x, x, x, x, x]"]
    for prev, name in zip("abcdefgh", "bcdefghi", strict=True):
        lines.append(f"{name}: &{name} [" + ", ".join([f"*{prev}"] * 10) + "]")
    # 10**9 values if expanded: refused at the first alias level that crosses the bound.
    problems = _problems("\n".join(lines) + "\n")
    assert len(problems) == 1
    assert f"more than {MAX_NODES} values" in problems[0]
    assert problems[0].startswith("f.yaml:5:4:")


def test_moderate_aliases_are_fine() -> None:
    data = load_yaml("base: &b {kp: 0.3}\nother: *b\n", "f").data
    assert data == {"base": {"kp": 0.3}, "other": {"kp": 0.3}}


def test_self_referencing_alias_is_refused() -> None:
    assert "refers to itself" in _problems("a: &a [1, *a]\n")[0]


def test_deep_nesting_is_refused() -> None:
    assert "nesting" in _problems("a: " + "[" * 100 + "]" * 100 + "\n")[0]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("a: [1, 2\n", "YAML syntax error"),
        ("a:\n\tb: 1\n", "indent with spaces"),
        ("- a\n---\n- b\n", "a second one starts here"),
        ("<<: {a: 1}\n", "merge keys (<<) are not supported"),
        ("1: x\n", "keys must be text"),
        ("[a]: x\n", "keys must be text"),
        ("a: !!python/object:os.system x\n", "unsupported YAML tag !!python/object:os.system"),
        ("a: !!set {x}\n", "unsupported YAML tag !!set"),
        ("a: !!int x\n", "cannot read 'x' as !!int"),
        ("", "file is empty"),
        ("# only a comment\n", "file is empty"),
    ],
)
def test_bad_yaml_becomes_a_located_problem(text: str, message: str) -> None:
    problems = _problems(text)
    assert any(message in p for p in problems), problems
    assert all(p.startswith("f.yaml:") for p in problems)


def test_format_path() -> None:
    assert format_path(("blocks", 1, "start_heights_cm", 0)) == "blocks[1].start_heights_cm[0]"
    assert format_path(()) == ""
    assert format_path((0, "a")) == "[0].a"
