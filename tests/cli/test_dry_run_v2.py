"""Format /2 protocols in dry runs: the example designs, measures on disk, the outcome
vocabulary, stopping rules, the simulator's refusals and ``summarize --by``.

One simulated participant per design (a few seconds each), shared by the tests."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from trialrunner.cli import main
from trialrunner.inputs.protocol.measures import LikertMeasure, items
from trialrunner.modes.dry_run import DryRunJob, run_participant
from trialrunner.recording.journal import replay
from trialrunner.recording.measures import Asked
from trialrunner.recording.reader import read_messages
from trialrunner.session.answers import SimulatedAnswers

REPO = Path(__file__).resolve().parents[2]
PROTOCOLS = REPO / "protocols"
RIG = REPO / "rigs" / "sim.yaml"
Capture = pytest.CaptureFixture[str]


def _journal(session: Path) -> list[dict[str, Any]]:
    return [json.loads(x) for x in (session / "journal.jsonl").read_text().splitlines()]


@pytest.fixture(scope="module")
def comfort(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("b")
    return run_participant(DryRunJob(PROTOCOLS / "comfort-distance-speed.yaml", RIG, out, 1, 0))


@pytest.fixture(scope="module")
def haptic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("c")
    return run_participant(DryRunJob(PROTOCOLS / "haptic-pulls.yaml", RIG, out, 1, 0))


def test_design_b_records_every_measure_in_the_journal_and_on_measures(comfort: Path) -> None:
    journal = _journal(comfort)
    measures = [e for e in journal if e["event"] == "measure"]
    comfort_answers = [e for e in measures if e["measure"] == "comfort"]
    assert [e["index"] for e in comfort_answers] == list(range(1, 13))  # after every trial
    assert all(1 <= e["number"] <= 7 for e in comfort_answers)
    assert all(e["answered_by"] == "simulator" for e in measures)
    tlx = [e for e in measures if e["measure"] == "workload"]
    assert len(tlx) == 12 and {e["step"] for e in tlx} == {"right-arm.after_block",
                                                           "left-arm.after_block"}  # fmt: skip
    steps = [e["step"] for e in journal if e["event"] == "step"]
    assert steps == ["welcome", "right-arm.after_block", "rest", "left-arm.after_block",
                     "session.after_session"]  # fmt: skip
    assert journal[0]["event"] == "session_start" and journal[0]["session"] == 1
    on_disk = [m for t, _, m in read_messages(comfort / "measures-1.mcap") if t == "/measures"]
    assert len(on_disk) == len(measures) == 25
    drop = ("event", "time_ns")
    assert on_disk == [{k: v for k, v in e.items() if k not in drop} for e in measures]


def test_design_b_factors_reach_each_recording(comfort: Path) -> None:
    specs = []
    for f in sorted(comfort.glob("trial-*.mcap")):
        marker = next(m for topic, _, m in read_messages(f) if topic == "/trial")
        specs.append(marker["spec"])
    cells = {(s["factors"]["side"], s["factors"]["d_desired_cm"], s["factors"]["speed_cm_s"])
             for s in specs}  # fmt: skip
    assert len(cells) == 12 and all(s["session"] == 1 for s in specs)
    assert {s["controller"]["d_desired_cm"] for s in specs} == {3, 5, 7}
    assert {s["controller"]["step_along_arm_cm"] for s in specs} == {0.5, 1.0}


def test_design_c_answers_in_the_protocols_words_and_its_rule_ends_the_block(
    haptic: Path, capsys: Capture
) -> None:
    journal = _journal(haptic)
    outcomes = {e["outcome"] for e in journal if e["event"] == "trial_end"}
    assert outcomes <= {"good", "caught", "missed"} and "success" not in outcomes
    assert "good" in outcomes  # a success the summary must count
    rules = [e for e in journal if e["event"] == "deviation" and e["kind"] == "stopping_rule"]
    ends = [e for e in journal if e["event"] == "trial_end"]
    if rules:  # three misses ended the block: the rest is journaled as skipped
        (rule,) = rules
        assert rule["rule"] == "three-misses" and rule["scope"] == "block"
        assert sum(e["outcome"] == "missed" for e in ends) == 3
        skipped = [e["index"] for e in journal if e["event"] == "trial_skipped"]
        assert skipped == rule["skipped"] == list(range(len(ends) + 1, 13))
    assert main(["summarize", str(haptic), "--json", "--by", "start_position"]) == 0
    doc = json.loads(capsys.readouterr().out)
    rows = {r["start_position"]: r for r in doc["by"]["rows"]}
    goods = sum(e["outcome"] == "good" for e in ends)
    assert sum(r["success_count"] for r in rows.values()) == goods > 0
    felt = [a for a in doc["measures"] if a["measure"] == "felt"]
    assert len(felt) == len(ends) and {a["value"] for a in felt} <= {"hand", "forearm", "nowhere"}


def test_summarize_by_an_unknown_factor_is_refused(haptic: Path, capsys: Capture) -> None:
    assert main(["summarize", str(haptic), "--by", "elbw"]) == 2
    err = capsys.readouterr().err
    assert "unknown factor elbw" in err and "elbow" in err


def test_design_a_is_refused_with_the_fields_the_simulator_cannot_do(
    tmp_path: Path, capsys: Capture
) -> None:
    path = PROTOCOLS / "multiaxis-dress-and-bathe.yaml"
    code = main(["dry-run", str(path), "--participants", "1", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and not (tmp_path / "o").exists()
    assert f"{path}:25:15: capacitive_sensor.electrodes:" in err
    assert f"{path}:58:11: blocks[1].task:" in err and "cannot simulate 'wiping'" in err
    assert f"{path}:82:7: blocks[2].factors.limb:" in err and "not a leg" in err
    assert "Traceback" not in err


def test_two_consecutive_force_stops_end_the_session(tmp_path: Path) -> None:
    # A 2 N force limit: the held garment alone trips it as the sleeve reaches the fist.
    text = (PROTOCOLS / "smoke.yaml").read_text().replace("protocol/1", "protocol/2")
    text = text.split("blocks:")[0] + (
        "safety: {force_limit_n: 2}\n"
        "stopping_rules:\n"
        "  - {id: two-force-stops, scope: session, count: {stop_reason: force_limit},\n"
        "     threshold: 2, consecutive: true}\n"
        "blocks:\n"
        "  - {id: low, kind: trial, methods: [open_loop], garment: gown, repetitions: 4,\n"
        "     start_heights_cm: [5]}\n"
    )
    protocol = tmp_path / "p.yaml"
    protocol.write_text(text)
    session = run_participant(DryRunJob(protocol, RIG, tmp_path / "o", 1, 0))
    journal = _journal(session)
    ends = [e for e in journal if e["event"] == "trial_end"]
    assert [e["stop_reason"] for e in ends] == ["force_limit", "force_limit"]
    (rule,) = [e for e in journal if e["event"] == "deviation"]
    assert rule["rule"] == "two-force-stops" and rule["skipped"] == [3, 4]
    assert "stopping rule 'two-force-stops' ended the session" in rule["reason"]
    state = replay(journal)
    assert state.ended and [a.outcome for a in state.attempts[3]] == ["skipped"]


def test_simulated_answers_repeat_for_a_seed_and_stay_on_the_scale() -> None:
    scale = items("c", LikertMeasure(type="likert", prompt="How?", points=7,
                                     anchors=[{"point": 1, "label": "bad"},
                                              {"point": 7, "label": "good"}]))  # type: ignore[list-item]  # fmt: skip
    asked = Asked("after_trial", "b", 3, 1)
    a = [SimulatedAnswers(5, "SIM01").answer(scale, Asked("after_trial", "b", i, 1)) for i in
         range(1, 30)]  # fmt: skip
    assert a[2] == SimulatedAnswers(5, "SIM01").answer(scale, asked)
    assert {v[0] for v in a} <= set(range(1, 8)) and len({v[0] for v in a}) > 2
    assert SimulatedAnswers(6, "SIM01").answer(scale, asked) is not None


def test_measures_reach_the_exports_and_the_summary_tables(
    haptic: Path, tmp_path: Path, capsys: Capture
) -> None:
    answers = [e for e in _journal(haptic) if e["event"] == "measure"]
    assert main(["export", str(haptic), "--out", str(tmp_path / "x")]) == 0
    rows = (tmp_path / "x" / "measures.csv").read_text().splitlines()
    header = rows[0].split(",")
    assert len(rows) - 1 == len(answers) and {"session", "session_number", "measure"} <= set(header)
    assert main(["summarize", str(haptic), "--csv", str(tmp_path / "s")]) == 0
    table = (tmp_path / "s" / "measures.csv").read_text().splitlines()
    assert len(table) - 1 == len(answers)
    capsys.readouterr()


def test_a_resumed_session_repeats_no_step_and_asks_what_is_left(
    comfort: Path, tmp_path: Path, capsys: Capture
) -> None:
    import shutil

    copy = tmp_path / "s"
    shutil.copytree(comfort, copy)
    lines = (copy / "journal.jsonl").read_text().splitlines()
    starts = [i for i, x in enumerate(lines) if '"trial_start"' in x]
    (copy / "journal.jsonl").write_text("\n".join(lines[: starts[6] + 1]) + "\n")  # in trial 7
    for f in copy.glob("trial-*.mcap"):
        if int(f.name[6:9]) > 7:
            f.unlink()
    (copy / "measures-1.mcap").unlink(missing_ok=False)  # the journal is the record of truth
    assert main(["resume", str(copy)]) == 0
    capsys.readouterr()
    journal = _journal(copy)
    steps = [e["step"] for e in journal if e["event"] == "step"]
    assert steps == [e["step"] for e in _journal(comfort) if e["event"] == "step"]  # once each
    comfort_after = [(e["index"], e["attempt"]) for e in journal
                     if e["event"] == "measure" and e["measure"] == "comfort"]  # fmt: skip
    assert comfort_after == [(i, 1) for i in range(1, 7)] + [(7, 2)] + [(i, 1) for i in
                                                                       range(8, 13)]  # fmt: skip
    assert journal[-1]["event"] == "session_end" and (copy / "measures-1.mcap").is_file()


def test_summarize_by_side_gives_each_arms_comfort_and_workload(
    comfort: Path, capsys: Capture
) -> None:
    assert main(["summarize", str(comfort), "--json", "--by", "side"]) == 0
    doc = json.loads(capsys.readouterr().out)
    journal = _journal(comfort)
    block_side = {"right-arm": "right", "left-arm": "left"}

    def answers(measure: str, side: str) -> list[float]:
        return [e["number"] for e in journal if e["event"] == "measure"
                and e["measure"] == measure and block_side[e["block"]] == side]  # fmt: skip

    for row in doc["by"]["rows"]:
        mine = answers("comfort", row["side"])
        assert row["attempts_n"] == 6
        assert row["measures"]["comfort"] == pytest.approx(sum(mine) / len(mine))
        tlx = answers("workload", row["side"])
        assert row["measures"]["workload.raw_tlx"] == pytest.approx(sum(tlx) / 6)


def test_design_c_starts_beside_the_fist_and_ends_forearm_pulls_short(haptic: Path) -> None:
    fist_y_m = -0.50  # rigs/sim.yaml workcell.fist_y_cm
    arm_m = json.loads((haptic / "session.json").read_text())["participant"]["arm_length_cm"] / 100
    seen = 0
    for f in sorted(haptic.glob("trial-*.mcap")):
        msgs = list(read_messages(f))
        spec = next(m for t, _, m in msgs if t == "/trial")["spec"]
        pulls = [m for t, _, m in msgs if t == "/command" and m["source"] == "controller"]
        if not pulls:  # stopped before it pulled
            continue
        seen += 1
        assert pulls[0]["y"] == pytest.approx(fist_y_m + spec["lateral_offset_cm"] / 100)
        fist_x_m, lead_in_m = 0.60, 0.05  # the rig's workcell
        covered = pulls[-1]["x"] - (fist_x_m - lead_in_m)
        if spec.get("from_participant"):  # the participant's forearm (format /2.1)
            assert spec["from_participant"] == {"pull_end_cm": "forearm_length_cm"}
            assert covered == pytest.approx(lead_in_m + spec["pull_end_cm"] / 100, abs=0.006)
        else:  # 70 cm asked: the whole arm, never past the shoulder
            assert covered == pytest.approx(lead_in_m + min(0.70, arm_m), abs=0.006)
    assert seen >= 3


def test_a_pull_asked_past_the_shoulder_stops_at_it(tmp_path: Path) -> None:
    text = (PROTOCOLS / "smoke.yaml").read_text().replace("protocol/1", "protocol/2")
    text = text.split("blocks:")[0] + (
        "blocks:\n"
        "  - {id: far, kind: trial, methods: [open_loop], garment: gown,\n"
        "     start_heights_cm: [10], factors: {pull_end_cm: [150]}}\n"
    )
    protocol = tmp_path / "p.yaml"
    protocol.write_text(text)
    session = run_participant(DryRunJob(protocol, RIG, tmp_path / "o", 1, 0))
    arm_m = json.loads((session / "session.json").read_text())["participant"]["arm_length_cm"]
    (f,) = session.glob("trial-*.mcap")
    xs = [m["x"] for t, _, m in read_messages(f) if t == "/command" and m["source"] == "controller"]
    assert max(xs) == pytest.approx(0.60 + arm_m / 100, abs=1e-6)  # fist_x + the arm, no more
