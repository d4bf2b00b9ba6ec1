"""The shared input bounds: free text and physical ranges, alone and in a model."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import pytest
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from trialrunner.errors import InputError
from trialrunner.inputs.bounds import ForceN, Paragraph, RateHz, ShortText, Text
from trialrunner.inputs.registry import load_participant


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")
    label: ShortText = "x"
    short: ShortText = Field("x", max_length=5)
    title: Text = "x"
    notes: Paragraph = ""
    rate_hz: RateHz = 10.0
    loop_hz: RateHz = Field(10.0, gt=0.5, le=1000)
    inner_hz: Annotated[RateHz, Field(le=1000)] = 10.0
    force_n: ForceN = 1.0


def _error(**kw: object) -> str:
    with pytest.raises(ValidationError) as info:
        _Model.model_validate(kw)
    (err,) = info.value.errors()
    return err["msg"]


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("label", "a\x00b", "control character U+0000 at character 2"),
        ("label", "v1\x1b[2J", "control character U+001B at character 3"),
        ("label", "two\nlines", "U+000A at character 4 (this field is one line)"),
        ("notes", "ok\nbut \u202eevil", "bidirectional control U+202E at character 8"),
        ("notes", "tab\tand\nnewline ok\x07", "U+0007 at character 19"),
        ("label", "x" * 81, "at most 80"),
        ("short", "abcdef", "at most 5 characters"),
        ("title", "", "must not be empty"),
        ("label", "   ", "only whitespace"),
    ],
)
def test_text_is_bounded_and_plain(field: str, value: str, expected: str) -> None:
    assert expected in _error(**{field: value})


def test_text_that_is_fine_passes() -> None:
    m = _Model(label="Form 2.1 (été)", notes="line one\n\tline two", title="x" * 200)
    assert m.notes == "line one\n\tline two"
    assert m.label == "Form 2.1 (été)"


@pytest.mark.parametrize(
    ("field", "value", "expected"),
    [
        ("rate_hz", 1e-300, "greater than or equal to 0.01"),
        ("rate_hz", 1e9, "less than or equal to 100000"),
        ("rate_hz", float("nan"), "finite number"),
        ("rate_hz", float("inf"), "finite number"),
        ("loop_hz", 0.5, "greater than 0.5"),
        ("loop_hz", 2000, "less than or equal to 1000"),
        ("inner_hz", 2000, "less than or equal to 1000"),
        ("inner_hz", 1e-300, "greater than or equal to 0.01"),
        ("force_n", -1, "greater than or equal to 0"),
    ],
)
def test_physical_ranges_hold_and_narrow_at_the_field(
    field: str, value: float, expected: str
) -> None:
    assert expected in _error(**{field: value})


def test_ranges_show_in_the_json_schema() -> None:
    props = _Model.model_json_schema()["properties"]
    assert (props["rate_hz"]["minimum"], props["rate_hz"]["maximum"]) == (0.01, 100_000)
    assert props["loop_hz"]["exclusiveMinimum"] == 0.5 and props["loop_hz"]["maximum"] == 1000
    assert "minimum" not in props["loop_hz"]
    assert props["inner_hz"]["maximum"] == 1000
    assert props["short"]["maxLength"] == 5 and props["label"]["maxLength"] == 80


def test_a_participant_file_with_a_control_character_is_located(tmp_path: Path) -> None:
    path = tmp_path / "P09.yaml"
    path.write_text(
        "format: trialrunner.participant/1\nid: P09\nnumber: 9\narm_length_cm: 70\n"
        "fist_height_cm: 80\nhandedness: right\n"
        'consent: {status: given, form_version: "1\\u0007"}\n',
        encoding="utf-8",
    )
    with pytest.raises(InputError) as info:
        load_participant(path)
    (problem,) = info.value.problems
    assert (problem.line, problem.path) == (7, "consent.form_version")
    assert "U+0007" in problem.message
