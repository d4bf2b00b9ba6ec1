"""The shipped JSON Schema and ``protocol check`` agree, both ways, on a corpus: every
file check accepts the schema accepts, and every file check refuses the schema
refuses, except the listed problems no JSON Schema can express (each with why).
The schema is applied as an editor does, to the YAML read as data."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest

from trialrunner.errors import InputError
from trialrunner.inputs.loader import load_protocol
from trialrunner.inputs.yamlio import load_yaml

REPO = Path(__file__).resolve().parents[2]
SCHEMA = json.loads((REPO / "docs" / "protocol.schema.json").read_text())
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)
BAD = REPO / "tests" / "protocol" / "bad"

HEAD = """format: trialrunner.protocol/2.1
study: {id: t, title: T, version: "1", approval: none, consent_form_version: "1"}
garments: {gown: {sleeve_length_cm: 25, opening_width_cm: 20}}
"""
BLOCK = "{id: a, kind: trial, methods: [open_loop], start_heights_cm: [10], garment: gown"
LIKERT = (
    "{type: likert, prompt: P, points: 7, anchors: [{point: 1, label: a}, {point: 7, label: b}]"
)

# Inline cases: the disagreements the issue found, and the rules the schema now carries.
VALID = {
    "plain": f"blocks:\n  - {BLOCK}}}\n",
    "participant-value": f"blocks:\n  - {BLOCK}, factors: "
    "{pull_end_cm: [participant.forearm_length_cm, 70]}}\n",
    "row-repetitions": "blocks:\n  - {id: a, kind: trial, methods: [open_loop], garment: gown, "
    "conditions: [{start_height_cm: 5, repetitions: 3}]}\n",
    "units": f"design: {{block_order: {{mode: latin_square, units: [[a, b], [c]]}}}}\n"
    f"blocks:\n  - {BLOCK}}}\n  - {BLOCK.replace('id: a', 'id: b')}}}\n"
    f"  - {BLOCK.replace('id: a', 'id: c')}}}\n",
    "likert": f"measures: {{c: {LIKERT}}}}}\nblocks:\n  - {BLOCK}, after_trial: [c]}}\n",
    "whole-float": f"blocks:\n  - {BLOCK}, repetitions: 2.0}}\n",
    "rule": f"stopping_rules: [{{id: r, scope: block, count: {{stop_reason: force_limit}}, "
    f"threshold: 2}}]\nblocks:\n  - {BLOCK}}}\n",
}
INVALID = {
    "quoted-number": f"blocks:\n  - {BLOCK}, repetitions: '2'}}\n",
    "quoted-level": f"blocks:\n  - {BLOCK}, factors: {{d_desired_cm: ['7', 5]}}}}\n",
    "boolean-level": f"blocks:\n  - {BLOCK}, factors: {{d_desired_cm: [true, 5]}}}}\n",
    "level-out-of-range": f"blocks:\n  - {BLOCK}, factors: {{d_desired_cm: [99]}}}}\n",
    "choice-not-in-enum": f"blocks:\n  - {BLOCK}, factors: {{side: [up]}}}}\n",
    "participant-wrong-unit": f"blocks:\n  - {BLOCK}, factors: "
    "{speed_cm_s: [participant.forearm_length_cm]}}\n",
    "repetitions-as-factor": f"blocks:\n  - {BLOCK}, factors: {{repetitions: [2]}}}}\n",
    "row-repetitions-fraction": "blocks:\n  - {id: a, kind: trial, methods: [open_loop], "
    "garment: gown, conditions: [{start_height_cm: 5, repetitions: 2.5}]}\n",
    "integer-yes": "measures: {n: {type: number, prompt: N, min: 0, max: 9, integer: yes}}\n"
    f"blocks:\n  - {BLOCK}}}\n",
    "two-counts": "stopping_rules: [{id: r, scope: block, count: {stop_reason: force_limit, "
    f"failure: true}}, threshold: 2}}]\nblocks:\n  - {BLOCK}}}\n",
    "no-count": "stopping_rules: [{id: r, scope: block, count: {failure: false}, "
    f"threshold: 2}}]\nblocks:\n  - {BLOCK}}}\n",
    "unknown-stop-reason": "stopping_rules: [{id: r, scope: block, count: {stop_reason: "
    f"tired}}, threshold: 2}}]\nblocks:\n  - {BLOCK}}}\n",
    "anchor-off-scale": "measures: {c: {type: likert, prompt: P, points: 5, anchors: "
    f"[{{point: 1, label: a}}, {{point: 7, label: b}}]}}}}\nblocks:\n  - {BLOCK}}}\n",
    "anchor-one-end": "measures: {c: {type: likert, prompt: P, points: 7, anchors: "
    f"[{{point: 1, label: a}}, {{point: 4, label: b}}]}}}}\nblocks:\n  - {BLOCK}}}\n",
    "latin-square-one-block": "design: {block_order: {mode: latin_square, blocks: [a]}}\n"
    f"blocks:\n  - {BLOCK}}}\n",
    "latin-square-no-blocks": "design: {block_order: {mode: latin_square, blocks: []}}\n"
    f"blocks:\n  - {BLOCK}}}\n",
    "listed-with-blocks": f"design: {{block_order: {{blocks: [a, b]}}}}\nblocks:\n  - {BLOCK}}}\n"
    f"  - {BLOCK.replace('id: a', 'id: b')}}}\n",
    "session-order-one-session": "design: {sessions: [{blocks: [a]}], session_order: "
    f"{{mode: latin_square}}}}\nblocks:\n  - {BLOCK}}}\n",
    "bad-block-field": f"blocks:\n  - {BLOCK}, start_heights_cm: [10, 10]}}\n".replace(
        "start_heights_cm: [10], ", ""
    ),
    "no-success-answer": "outcome_question: {prompt: P, answers: [{key: a, outcome: x, "
    f"label: x}}, {{key: b, outcome: y, label: y}}]}}\nblocks:\n  - {BLOCK}}}\n",
    "reserved-outcome": "outcome_question: {prompt: P, answers: [{key: a, outcome: fault, "
    f"label: x, success: true}}, {{key: b, outcome: y, label: y}}]}}\nblocks:\n  - {BLOCK}}}\n",
    "method-name": f"methods: {{Open: {{law: fixed_height}}}}\nblocks:\n  - {BLOCK}}}\n",
    "tilt-without-amplitude": f"blocks:\n  - {BLOCK}, motion: {{profile: random_tilt}}}}\n",
    "v2-field-in-v1": f"blocks:\n  - {BLOCK}, task: wiping}}\n",
}
INVALID["v21-levels-in-v2"] = (
    f"variables: {{e: {{description: e, levels: [a]}}}}\nblocks:\n  - {BLOCK}}}\n"
)
INVALID["v21-units-in-v2"] = (
    "design: {block_order: {mode: latin_square, units: [[a], [b]]}}\n"
    f"blocks:\n  - {BLOCK}}}\n  - {BLOCK.replace('id: a', 'id: b')}}}\n"
)
INVALID["v21-question-in-v2"] = (
    f"blocks:\n  - {BLOCK}, outcome_question: {{prompt: P, answers: [{{key: a, outcome: x, "
    "label: x, success: true}, {key: b, outcome: y, label: y}]}}\n"
)
INVALID["v21-model-in-v2"] = (
    f"measures: {{c: {LIKERT}, simulation: {{mean: 3}}}}}}\nblocks:\n  - {BLOCK}}}\n"
)
VALID["v2-plain"] = VALID["plain"]
INVALID_HEADS = {
    "v2-field-in-v1": HEAD.replace("/2.1", "/1"),
    "v2-plain": HEAD.replace("/2.1", "/2"),
}
INVALID_HEADS.update({k: HEAD.replace("/2.1", "/2") for k in INVALID if k.startswith("v21-")})

# What check refuses and no JSON Schema can say, each with the reason.
CHECK_ONLY = {
    "protocol-block-beta-below-floor.yaml": "a relation between two numbers (the pole)",
    "protocol-floor-below-pole.yaml": "a relation between two numbers (the pole)",
    "protocol-calibration-workspace.yaml": "a relation between numbers (workspace reach)",
    "protocol-descent-workspace.yaml": "a relation between numbers (workspace reach)",
    "protocol-waypoints-order.yaml": "a relation between list items (times ascending)",
    "protocol-duplicate-block-id.yaml": "uniqueness of a field across list items",
    "protocol-even-leads.yaml": "a reference to another field's values",
    "protocol-repeat-unknown-outcome.yaml": "a reference to the outcome question's answers",
    "protocol-unknown-garment.yaml": "a reference to the garments defined",
    "protocol-unknown-method.yaml": "a reference to the methods defined",
    "protocol-nan.yaml": "YAML's .nan is no JSON value: a JSON Schema number has no NaN",
    "undeclared-level": "a reference to the variable's declared levels",
}
INVALID["undeclared-level"] = (
    "variables: {elbow: {description: e, in_simulation: ignore, levels: [bent, straight]}}\n"
    f"blocks:\n  - {BLOCK}, factors: {{elbow: [bnet]}}}}\n"
)
# Refused by the YAML reader before any schema sees data (editors flag them as YAML).
YAML_LEVEL = {
    f"protocol-{n}.yaml"
    for n in ("alias-bomb", "duplicate-key", "empty", "merge-key", "syntax-error", "tab-indent")
}


def _files(tmp: Path) -> dict[str, Path]:
    out = {p.name: p for p in sorted(BAD.glob("protocol-*.yaml"))}
    out.update({p.name: p for p in sorted((REPO / "protocols").glob("*.yaml"))})
    out.update({p.name: p for p in sorted((REPO / "tests/protocol/data").glob("*.yaml"))
                if not p.name.startswith("lab-rig")})  # fmt: skip
    for name, body in {**VALID, **INVALID}.items():
        path = tmp / f"{name}.yaml"
        path.write_text(INVALID_HEADS.get(name, HEAD) + body)
        out[name] = path
    return out


def _check_ok(path: Path) -> bool:
    try:
        load_protocol(path)
    except InputError:
        return False
    return True


def _schema_errors(path: Path) -> list[jsonschema.ValidationError]:
    doc = load_yaml(path.read_text(), str(path))
    return list(VALIDATOR.iter_errors(doc.data))


def test_the_schema_is_a_valid_2020_12_schema_titled_with_the_newest_format() -> None:
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert SCHEMA["title"].startswith("trialrunner.protocol/2.1")


def test_schema_and_check_agree_on_the_corpus(tmp_path: Path) -> None:
    files = _files(tmp_path)
    assert len(files) > 60
    disagree = []
    for name, path in files.items():
        name = name.removesuffix(".yaml") if name.removesuffix(".yaml") in CHECK_ONLY else name
        check = _check_ok(path)
        if name in YAML_LEVEL:
            assert not check, name
            continue
        schema = not _schema_errors(path)
        if name in CHECK_ONLY:
            assert (check, schema) == (False, True), f"{name}: now {check=}, {schema=}"
            continue
        if check != schema:
            disagree.append(f"{name}: check {'accepts' if check else 'refuses'}, schema "
                            f"{'accepts' if schema else 'refuses'}")  # fmt: skip
    assert disagree == []
    for name in VALID:
        assert _check_ok(files[name]), name


@pytest.mark.parametrize(
    ("name", "field"),
    [("bad-block-field", ["blocks", 0, "start_heights_cm"]),
     ("level-out-of-range", ["blocks", 0, "factors", "d_desired_cm", 0]),
     ("tilt-without-amplitude", ["blocks", 0, "motion"])],
)  # fmt: skip
def test_a_failing_block_is_reported_at_its_field(tmp_path: Path, name: str, field: list[object]
                                                  ) -> None:  # fmt: skip
    path = _files(tmp_path)[name]
    paths = [list(e.absolute_path) for e in _schema_errors(path)]
    messages = [e.message for e in _schema_errors(path)]
    assert field in paths, (paths, messages)
    # the block itself is never the place of the error (the issue's "not valid under any")
    assert ["blocks", 0] not in paths, (paths, messages)
