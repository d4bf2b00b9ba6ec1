"""Format trialrunner.protocol/2.1: grouped counterbalancing, session order, an outcome
question per block, declared variable levels, per-row repetitions, participant
values; and the silent acceptances of /2 that are now located errors."""

from __future__ import annotations

from pathlib import Path

import pytest

from trialrunner.errors import InputError
from trialrunner.inputs.loader import LoadedProtocol, load_protocol
from trialrunner.inputs.participant import simulated_participant
from trialrunner.inputs.protocol.plan import PlanError, plan_session

HEAD = """format: trialrunner.protocol/2.1
study: {id: t, title: T, version: "1", approval: none, consent_form_version: "1"}
garments: {gown: {sleeve_length_cm: 25, opening_width_cm: 20}}
"""
TRIAL = "{kind: trial, methods: [open_loop], start_heights_cm: [10], garment: gown}"


def _load(body: str, tmp_path: Path, head: str = HEAD, tables: dict[str, str] | None = None
          ) -> LoadedProtocol:  # fmt: skip
    for name, text in (tables or {}).items():
        (tmp_path / name).write_bytes(text.encode("utf-8"))
    path = tmp_path / "p.yaml"
    path.write_text(head + body)
    return load_protocol(path)


def _problems(body: str, tmp_path: Path, head: str = HEAD,
              tables: dict[str, str] | None = None) -> list[str]:  # fmt: skip
    with pytest.raises(InputError) as exc:
        _load(body, tmp_path, head, tables)
    return [str(p) for p in exc.value.problems]


ARMS = f"""
design:
  block_order:
    mode: latin_square
    units: [[practice-r, right-1, right-2, rest-r], [practice-l, left-1, left-2]]
blocks:
  - {{id: welcome, kind: instructions, text: hello}}
  - {{id: practice-r, kind: practice, methods: [open_loop], start_heights_cm: [10], garment: gown}}
  - {{id: right-1, {TRIAL[1:-1]}}}
  - {{id: right-2, {TRIAL[1:-1]}}}
  - {{id: rest-r, kind: break, duration_s: 60}}
  - {{id: practice-l, kind: practice, methods: [open_loop], start_heights_cm: [10], garment: gown}}
  - {{id: left-1, {TRIAL[1:-1]}}}
  - {{id: left-2, {TRIAL[1:-1]}}}
"""


def test_a_unit_of_blocks_moves_whole_with_its_practice_and_rest(tmp_path: Path) -> None:
    p = _load(ARMS, tmp_path).protocol
    right = ["practice-r", "right-1", "right-2", "rest-r"]
    left = ["practice-l", "left-1", "left-2"]
    orders = {n: list(plan_session(p, "SIM01", n, 0).block_order) for n in (1, 2, 3, 4)}
    assert orders[1] == ["welcome", *right, *left]
    assert orders[2] == ["welcome", *left, *right]
    assert orders[3] == orders[1] and orders[4] == orders[2]  # balanced over 2 participants
    steps = plan_session(p, "SIM01", 2, 0).steps
    assert [(s.id, s.before) for s in steps] == [("welcome", 1), ("rest-r", 7)]


@pytest.mark.parametrize(
    ("order", "message"),
    [
        ("{mode: latin_square, blocks: []}", "needs the blocks it orders"),
        ("{mode: latin_square}", "needs the blocks it orders"),
        ("{mode: latin_square, blocks: [a]}", "over one block orders nothing"),
        ("{mode: randomized, units: [[a, b]]}", "over one unit orders nothing"),
        ("{mode: listed, blocks: [a, b]}", "mode listed keeps the written order"),
        ("{mode: latin_square, units: [[a, c], [b]]}", "write its blocks next to each other"),
        ("{mode: latin_square, units: [[a], [a, b]]}", "'a' is already in unit 1"),
    ],
)
def test_block_orders_that_would_order_nothing_or_everything_are_errors(
    tmp_path: Path, order: str, message: str
) -> None:
    body = f"""design: {{block_order: {order}}}
blocks:
  - {{id: a, {TRIAL[1:-1]}}}
  - {{id: b, {TRIAL[1:-1]}}}
  - {{id: c, {TRIAL[1:-1]}}}
"""
    found = _problems(body, tmp_path)
    assert any(message in f and "p.yaml:4:" in f for f in found), found


def test_session_order_depends_on_the_participant_number(tmp_path: Path) -> None:
    body = f"""design:
  sessions: [{{blocks: [right]}}, {{blocks: [left]}}]
  session_order: {{mode: latin_square}}
blocks:
  - {{id: right, {TRIAL[1:-1]}}}
  - {{id: left, {TRIAL[1:-1]}}}
"""
    p = _load(body, tmp_path).protocol
    first = {n: plan_session(p, "SIM01", n, 0, 1) for n in (1, 2)}
    second = {n: plan_session(p, "SIM01", n, 0, 2) for n in (1, 2)}
    assert [first[1].block_order, second[1].block_order] == [("right",), ("left",)]
    assert [first[2].block_order, second[2].block_order] == [("left",), ("right",)]
    assert first[2].to_json()["design_session"] == 2 and first[2].session == 1
    with pytest.raises(PlanError):
        plan_session(p, "SIM01", 1, 0, 3)


def test_each_block_may_ask_its_own_outcome_question(tmp_path: Path) -> None:
    body = f"""blocks:
  - {{id: dress, {TRIAL[1:-1]}}}
  - id: bathe
    {TRIAL[1:-1].replace(", ", chr(10) + "    ").replace(": ", ": ", 1)}
    repeat: {{when: [streaky]}}
    outcome_question:
      prompt: Is the arm clean?
      answers:
        - {{key: c, outcome: clean, label: clean, success: true}}
        - {{key: s, outcome: streaky, label: streaks left}}
      from_simulation: {{success: clean, caught: streaky, missed: streaky}}
stopping_rules:
  - {{id: streaks, scope: block, count: {{outcome: [streaky]}}, threshold: 2}}
"""
    loaded = _load(body, tmp_path)
    p = loaded.protocol
    assert p.success_outcomes() == {"success", "clean"}
    trials = plan_session(p, "SIM01", 1, 0).trials
    assert trials[0].question is None and trials[0].vocabulary == "outcome_question"
    assert trials[1].question is not None and trials[1].vocabulary == "bathe"
    assert dict(trials[1].sim_outcomes) == {"success": "clean", "caught": "streaky",
                                           "missed": "streaky"}  # fmt: skip
    assert [name for name, _, _ in p.questions()] == ["outcome_question", "bathe"]


def test_an_outcome_word_means_the_same_in_every_question(tmp_path: Path) -> None:
    body = f"""blocks:
  - {{id: dress, {TRIAL[1:-1]}}}
  - id: other
    {TRIAL[1:-1].replace(", ", chr(10) + "    ")}
    outcome_question:
      prompt: Done?
      answers:
        - {{key: s, outcome: success, label: "yes"}}
        - {{key: c, outcome: caught, label: caught, success: true}}
"""
    found = _problems(body, tmp_path)
    assert any("outcome 'success' is a success in outcome_question" in f for f in found), found


def test_declared_variable_levels_are_checked_like_factor_levels(tmp_path: Path) -> None:
    body = f"""variables:
  elbow: {{description: the elbow, in_simulation: ignore, levels: [bent, straight]}}
blocks:
  - {{id: a, {TRIAL[1:-1]}, factors: {{elbow: [straight, bnet]}}}}
"""
    found = _problems(body, tmp_path)
    assert any("blocks[0].factors.elbow[1]" in f and "'bnet' is not a declared level of "
               "variable 'elbow': bent, straight" in f for f in found), found  # fmt: skip


def test_each_conditions_row_may_say_how_often_it_runs(tmp_path: Path) -> None:
    body = """blocks:
  - id: a
    kind: trial
    methods: [open_loop]
    garment: gown
    conditions:
      - {start_height_cm: 10, repetitions: 2}
      - {start_height_cm: 5, repetitions: 3}
"""
    trials = plan_session(_load(body, tmp_path).protocol, "SIM01", 1, 0).trials
    assert [(t.start_height_cm, t.repetition) for t in trials] == [
        (10, 1), (5, 1), (10, 2), (5, 2), (5, 3)]  # fmt: skip
    assert all("repetitions" not in t.factors for t in trials)
    both = body.replace("    garment: gown\n", "    garment: gown\n    repetitions: 2\n")
    assert any("set it once" in f for f in _problems(both, tmp_path))
    bad = body.replace("repetitions: 3", "repetitions: 2.5")
    assert any("conditions[1].repetitions" in f and "whole number" in f
               for f in _problems(bad, tmp_path))  # fmt: skip


def test_participant_values_feed_trial_parameters_with_units_checked(tmp_path: Path) -> None:
    body = f"""blocks:
  - {{id: a, {TRIAL[1:-1]}, factors: {{pull_end_cm: [participant.forearm_length_cm, 70]}}}}
"""
    p = _load(body, tmp_path).protocol
    sim = simulated_participant("SIM03")
    trials = plan_session(p, "SIM03", 3, 0).trials
    assert trials[0].pull_end_cm == sim.forearm_length_cm and trials[1].pull_end_cm == 70
    assert trials[0].factors["pull_end_cm"] == "participant.forearm_length_cm"
    assert trials[0].spec()["from_participant"] == {"pull_end_cm": "forearm_length_cm"}
    assert plan_session(p, "P01", 1, 0, measurements={"forearm_length_cm": 33.0}
                        ).trials[0].pull_end_cm == 33.0  # fmt: skip
    with pytest.raises(PlanError, match="P01 has no forearm_length_cm"):
        plan_session(p, "P01", 1, 0, measurements={})
    wrong_unit = body.replace("pull_end_cm: [", "speed_cm_s: [")
    assert any("is in cm, speed_cm_s in cm_s" in f for f in _problems(wrong_unit, tmp_path))
    unknown = body.replace("forearm_length_cm", "shin_cm")
    assert any("no number 'shin_cm'" in f for f in _problems(unknown, tmp_path))


@pytest.mark.parametrize(
    ("field", "message"),
    [
        ("factors: {d_desired_cm: [true, 5, 7]}", "expected a number or a name, not true"),
        ("factors: {d_desired_cm: ['7', 5]}", "not the text '7': write it without quotes"),
        ("repetitions: '2'", "not the text '2'; write it without quotes"),
    ],
)
def test_booleans_and_quoted_numbers_are_not_numbers(tmp_path: Path, field: str, message: str
                                                      ) -> None:  # fmt: skip
    body = f"blocks:\n  - {{id: a, {TRIAL[1:-1]}, {field}}}\n"
    found = _problems(body, tmp_path)
    assert any(message in f and "p.yaml:5:" in f for f in found), found


def test_yes_is_not_a_boolean_for_integer(tmp_path: Path) -> None:
    body = f"""measures: {{n: {{type: number, prompt: "N?", min: 0, max: 9, integer: yes}}}}
blocks:
  - {{id: a, {TRIAL[1:-1]}}}
"""
    found = _problems(body, tmp_path)
    assert any("measures.n.integer" in f and "yes/no/on/off are text" in f for f in found), found


def test_a_duplicate_block_id_points_at_the_first(tmp_path: Path) -> None:
    body = f"blocks:\n  - {{id: a, {TRIAL[1:-1]}}}\n  - {{id: a, {TRIAL[1:-1]}}}\n"
    found = _problems(body, tmp_path)
    assert any("blocks[1].id" in f and "blocks[0] (line 5) already has it" in f
               for f in found), found  # fmt: skip


def test_a_csv_with_a_byte_order_mark_reads_and_errors_name_the_column(tmp_path: Path) -> None:
    body = """blocks:
  - {id: a, kind: trial, methods: [open_loop], garment: gown, conditions_file: c.csv}
"""
    bom = "\ufeffstart_height_cm,lateral_offset_cm\n10,0\n"  # as Excel saves "CSV UTF-8"
    loaded = _load(body, tmp_path, tables={"c.csv": bom})
    assert plan_session(loaded.protocol, "SIM01", 1, 0).trials[0].start_height_cm == 10
    with pytest.raises(InputError) as exc:
        _load(body, tmp_path, tables={"c.csv": "start_height_cm,lateral_offset_cm\n10,99\n"})
    found = [str(p) for p in exc.value.problems]
    assert len(found) == 1 and "c.csv:2:4: lateral_offset_cm" in found[0], found


def test_v21_fields_in_a_v2_file_say_which_format(tmp_path: Path) -> None:
    head = HEAD.replace("/2.1", "/2")
    body = f"""variables: {{elbow: {{description: e, levels: [bent]}}}}
blocks:
  - {{id: a, {TRIAL[1:-1]}}}
"""
    found = _problems(body, tmp_path, head)
    assert any("variables.elbow.levels" in f and "format /2.1" in f for f in found), found


V1_OWN_WORDS = """# A study in format /1 (trialrunner.protocol/1), with its own outcome words.
format: trialrunner.protocol/1   # the first format
study: {id: t, title: T, version: "1", approval: none, consent_form_version: "1"}
garments: {gown: {sleeve_length_cm: 25, opening_width_cm: 20}}
outcome_question:
  prompt: "On?"   # not about format /1
  answers:
    - {key: o, outcome: "on", label: "on", success: true}
    - {key: x, outcome: "off", label: "off"}
blocks:
  - {id: a, kind: trial, methods: [open_loop], start_heights_cm: [10], garment: gown}
"""


def test_upgrade_says_what_a_dry_run_still_needs_and_fixes_its_comments(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from trialrunner.cli import main

    path = tmp_path / "old.yaml"
    path.write_text(V1_OWN_WORDS)
    assert main(["protocol", "upgrade", str(path)]) == 0
    captured = capsys.readouterr()
    lines = captured.out.splitlines()
    assert (
        lines[0]
        == "# A study in format /2.1 (trialrunner.protocol/2.1), with its own outcome words."
    )
    assert lines[1] == "format: trialrunner.protocol/2.1"  # the old line's comment is gone
    assert lines[5] == '  prompt: "On?"   # not about format /2.1'
    assert "note: " in captured.err and "old.yaml:5:1: outcome_question" in captured.err
    assert "outcome_question.from_simulation" in captured.err
    # what the note asks for makes it dry-run: nothing is left to add
    mapping = "  from_simulation: {success: 'on', caught: 'off', missed: 'off'}\n"
    fixed = captured.out.replace("outcome_question:\n", "outcome_question:\n" + mapping)
    path.write_text(fixed)
    from trialrunner.inputs.simulable import sim_problems

    assert sim_problems(load_protocol(path)) == []


def test_a_v2_protocol_upgrades_to_v21_planning_the_same(tmp_path: Path) -> None:
    from trialrunner.inputs.upgrade import upgrade

    shipped = Path(__file__).resolve().parents[2] / "protocols" / "comfort-distance-speed.yaml"
    done = upgrade(load_protocol(shipped))
    assert "format: trialrunner.protocol/2.1" in done.text and done.notes == []
    path = tmp_path / "comfort.yaml"
    path.write_text(done.text)
    new, old = load_protocol(path).protocol, load_protocol(shipped).protocol
    for n in (1, 2, 3):
        a, b = (
            plan_session(new, "SIM01", n, 5).to_json(),
            plan_session(old, "SIM01", n, 5).to_json(),
        )
        assert a.pop("protocol_sha256") != b.pop("protocol_sha256")  # the format is content
        assert a == b


def _v21_examples() -> list[str]:
    guide = (Path(__file__).resolve().parents[2] / "docs" / "protocols.md").read_text()
    section = guide.split("## Format `trialrunner.protocol/2.1`")[1].split("\n## ")[0]
    return [block.split("```")[0] for block in section.split("```yaml\n")[1:]]


@pytest.mark.parametrize("example", _v21_examples())
def test_every_v21_example_in_the_guide_checks_and_plans(tmp_path: Path, example: str) -> None:
    loaded = _load(example, tmp_path)
    for n in (1, 2):
        assert plan_session(loaded.protocol, "SIM01", n, 0).trials


def test_the_guide_has_the_v21_examples() -> None:
    assert len(_v21_examples()) == 5


def test_a_response_model_names_factors_and_levels_that_exist(tmp_path: Path) -> None:
    body = f"""variables: {{pace: {{description: p, in_simulation: ignore, levels: [slow, fast]}}}}
measures:
  c:
    type: likert
    prompt: "C?"
    points: 7
    anchors: [{{point: 1, label: a}}, {{point: 7, label: b}}]
    simulation: {{mean: 3, slopes: {{d_desird_cm: 1}}, levels: {{pace: {{fsat: -1}}}}}}
blocks:
  - {{id: a, {TRIAL[1:-1]}, after_trial: [c]}}
"""
    found = _problems(body, tmp_path)
    assert any("measures.c.simulation.slopes.d_desird_cm" in f and "not a numeric trial "
               "parameter" in f for f in found), found  # fmt: skip
    assert any("measures.c.simulation.levels.pace.fsat" in f and "'fsat' is not a level of "
               "'pace': fast, slow" in f for f in found), found  # fmt: skip


def test_check_notes_a_v1_file_whose_words_a_dry_run_cannot_give(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from trialrunner.cli import main

    path = tmp_path / "old.yaml"
    path.write_text(V1_OWN_WORDS)
    assert main(["protocol", "check", str(path)]) == 0
    err = capsys.readouterr().err
    assert "note:" in err and "success, caught, missed is no answer" in err
    assert "outcome_question.from_simulation" in err


def test_a_whole_number_with_a_decimal_point_is_still_that_number(tmp_path: Path) -> None:
    body = f"blocks:\n  - {{id: a, {TRIAL[1:-1]}, repetitions: 2.0}}\n"
    assert len(plan_session(_load(body, tmp_path).protocol, "SIM01", 1, 0).trials) == 2
    found = _problems(body.replace("2.0", "2.5"), tmp_path)
    assert any("2.5 has a fractional part" in f for f in found), found
