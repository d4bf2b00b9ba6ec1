"""Format /2.1 in dry runs and summaries: what a stopping rule did, ``--by`` tables in
the study's words with numeric levels in order, the measures table in the dry run's
own summary, answers that vary per session and follow a response model, the note at
``check`` for a protocol the simulator cannot run, and plans that show the rules."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trialrunner.cli import main
from trialrunner.inputs.loader import load_protocol
from trialrunner.inputs.protocol.measures import items
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.recording.measures import Asked
from trialrunner.session.answers import SimulatedAnswers

REPO = Path(__file__).resolve().parents[2]
PROTOCOLS = REPO / "protocols"
RIG = REPO / "rigs" / "sim.yaml"
Capture = pytest.CaptureFixture[str]

# Three trials at kept distances 5, 10 and 15 cm, then a rule ends the session
# after any three answered attempts: the last three trials are skipped.
PROTOCOL = """format: trialrunner.protocol/2.1
study: {id: rules, title: Rules, version: "1", approval: none, consent_form_version: "1"}
garments: {gown: {sleeve_length_cm: 25, opening_width_cm: 20}}
measures:
  comfort:
    type: likert
    prompt: Comfort?
    points: 7
    anchors: [{point: 1, label: bad}, {point: 7, label: good}]
    simulation: {mean: 1, slopes: {d_desired_cm: 0.4}, noise_sd: 0}
  mood:
    type: number
    prompt: Mood?
    min: 0
    max: 10
stopping_rules:
  - {id: three-done, scope: session, count: {outcome: [success, caught, missed]}, threshold: 3}
blocks:
  - id: near
    kind: trial
    methods: [capacitive]
    start_heights_cm: [10]
    garment: gown
    repetitions: 2
    factors: {d_desired_cm: [5, 10, 15]}
    after_trial: [comfort, mood]
"""


@pytest.fixture(scope="module")
def ruled(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("rules")
    (root / "p.yaml").write_text(PROTOCOL)
    out = root / "out"
    code = main(["dry-run", str(root / "p.yaml"), "--participants", "1", "--out", str(out)])
    assert code == 0
    return out


def test_summarize_names_the_rule_that_ended_the_session(ruled: Path, capsys: Capture) -> None:
    capsys.readouterr()
    assert main(["summarize", str(ruled), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    (session,) = doc["sessions"]
    assert session["stopping_rules"] == [
        {"rule": "three-done", "scope": "session", "after_trial": 3, "skipped_n": 3,
         "reason": "stopping rule 'three-done' ended the session after trial 3"}
    ]  # fmt: skip
    assert main(["summarize", str(ruled)]) == 0
    out = capsys.readouterr().out
    assert "stopped by rule" in out and "three-done ended the session after trial 3" in out
    assert "3 trial(s) skipped" in out


def test_by_tables_use_the_outcome_words_and_sort_numbers_as_numbers(
    ruled: Path, capsys: Capture
) -> None:
    capsys.readouterr()
    assert main(["summarize", str(ruled), "--by", "d_desired_cm", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["by"]["rows"]
    assert [r["d_desired_cm"] for r in rows] == [5, 10, 15]  # not "10", "15", "5"
    assert all(sum(r["outcome_counts"].values()) == r["attempts_n"] == 1 for r in rows)
    assert set().union(*(r["outcome_counts"] for r in rows)) <= {"success", "caught", "missed"}
    # the response model: 1 + 0.4 per cm, no noise: 3, 5, 7
    assert [r["measures"]["comfort"] for r in rows] == [3.0, 5.0, 7.0]
    assert main(["summarize", str(ruled), "--by", "vocabulary", "--json"]) == 0
    (row,) = json.loads(capsys.readouterr().out)["by"]["rows"]
    assert row["vocabulary"] == "outcome_question" and row["attempts_n"] == 3
    assert main(["summarize", str(ruled), "--by", "d_desired_cm"]) == 0
    out = capsys.readouterr().out
    assert "outcomes" in out and out.index("│ 5 ") < out.index("│ 10 ") < out.index("│ 15 ")


def test_the_dry_runs_summary_shows_measures_and_which_carry_no_signal(
    tmp_path: Path, capsys: Capture
) -> None:
    (tmp_path / "p.yaml").write_text(PROTOCOL)
    capsys.readouterr()
    assert main(["dry-run", str(tmp_path / "p.yaml"), "--participants", "1",
                 "--out", str(tmp_path / "o")]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert "Participant measures" in out
    mood = next(line for line in out.splitlines() if "│ mood" in line)
    comfort = next(line for line in out.splitlines() if "│ comfort" in line)
    assert "simulator *" in mood and "*" not in comfort
    assert "carry no signal" in out


def test_simulated_answers_differ_between_sessions_and_follow_the_model(tmp_path: Path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(
        PROTOCOL.replace(
            "blocks:\n", "design: {sessions: [{blocks: [near]}, {blocks: [near]}]}\nblocks:\n"
        )
    )
    p = load_protocol(path).protocol
    mood = items("mood", p.measures["mood"])
    comfort = items("comfort", p.measures["comfort"])
    by_session = []
    for session in (1, 2):
        answers = SimulatedAnswers(0, "SIM01")
        answers.bind(plan_session(p, "SIM01", 1, 0, session))
        asked = [Asked("after_trial", "near", i, 1) for i in range(1, 7)]
        by_session.append([answers.answer(mood, a)[0] for a in asked])
        assert [answers.answer(comfort, a)[0] for a in asked] == [3, 5, 7, 3, 5, 7]
    assert by_session[0] != by_session[1]  # session 2 does not repeat session 1's answers
    unbound = SimulatedAnswers(0, "SIM01")
    assert [unbound.answer(mood, Asked("after_trial", "near", i, 1))[0] for i in range(1, 7)] \
        == by_session[0]  # session 1 draws as it always did  # fmt: skip


def test_check_notes_what_the_simulator_cannot_run_without_failing(capsys: Capture) -> None:
    path = PROTOCOLS / "multiaxis-dress-and-bathe.yaml"
    assert main(["protocol", "check", str(path)]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith(f"OK {path}")
    assert "note:" in captured.err and "a dry run cannot simulate it" in captured.err
    assert "capacitive_sensor.electrodes" in captured.err and "not a leg" in captured.err
    assert main(["protocol", "check", str(PROTOCOLS / "smoke.yaml")]) == 0
    assert capsys.readouterr().err == ""


def test_check_counts_every_session(tmp_path: Path, capsys: Capture) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(PROTOCOL.replace(
        "blocks:\n", "design: {sessions: [{blocks: [near]}, {blocks: [far]}]}\nblocks:\n"
    ) + "  - {id: far, kind: trial, methods: [open_loop], start_heights_cm: [10, 15],"
        " garment: gown}\n")  # fmt: skip
    assert main(["protocol", "check", str(path)]) == 0
    assert "8 planned over 2 sessions (8 trials; 8 analysed)" in capsys.readouterr().out


def test_plan_shows_the_task_measures_and_stopping_rules(tmp_path: Path, capsys: Capture) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(PROTOCOL)
    assert main(["protocol", "plan", str(path), "--participant-number", "1", "--seed", "0"]) == 0
    out = capsys.readouterr().out
    assert "block near: task dressing; after each trial: comfort, mood" in out
    assert "stopping rule three-done: 3 attempts answered success or caught or missed " \
        "(every trial block) end the session" in out  # fmt: skip
    assert main(["protocol", "plan", str(path), "--participant-number", "1", "--seed", "0",
                 "--json"]) == 0  # fmt: skip
    doc = json.loads(capsys.readouterr().out)
    assert doc["trials"][0]["task"] == "dressing"
    assert doc["trials"][0]["after_trial"] == ["comfort", "mood"]
    (rule,) = doc["stopping_rules"]
    assert (
        rule["id"] == "three-done" and rule["threshold"] == 3 and "end the session" in rule["text"]
    )


def test_a_participant_without_the_measurement_cannot_be_planned(capsys: Capture) -> None:
    code = main(["protocol", "plan", str(PROTOCOLS / "haptic-pulls.yaml"), "--participant",
                 "P01", "--participants", str(REPO / "participants"), "--seed", "0"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert "participant P01 has no forearm_length_cm in the registry" in err
    assert "P01.yaml in the registry folder" in err
