"""Format trialrunner.protocol/2: factors, conditions tables, measures, steps, design,
stopping rules and the outcome mapping; /1 files unchanged; upgrade; messages."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trialrunner.cli import main
from trialrunner.errors import InputError
from trialrunner.inputs.loader import load_protocol, protocol_from_text
from trialrunner.inputs.protocol.measures import NASA_TLX_SUBSCALES, NasaTlxMeasure, items, raw_tlx
from trialrunner.inputs.protocol.plan import PlanError, plan_session
from trialrunner.inputs.upgrade import upgrade_text

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
PROTOCOLS = REPO / "protocols"
PAPER = PROTOCOLS / "erickson2018-dressing.yaml"
# The paper's protocol hash before format /2 existed (main at 50f4eb7): a /1 file's
# canonical content, and so every recorded session's hash, is unchanged.
PAPER_SHA = "40630aa2ac61914e3d49580e2ea2438c829a8080cfc33de85d0e44871b74b05a"
HEAD = """format: trialrunner.protocol/2
study: {id: t, title: T, version: "1", approval: none, consent_form_version: "1"}
garments: {gown: {sleeve_length_cm: 25, opening_width_cm: 20}}
"""
Capture = pytest.CaptureFixture[str]


def _load(body: str, tmp_path: Path, tables: dict[str, str] | None = None) -> object:
    for name, text in (tables or {}).items():
        (tmp_path / name).write_text(text)
    path = tmp_path / "p.yaml"
    path.write_text(HEAD + body)
    return load_protocol(path)


def _problems(body: str, tmp_path: Path, tables: dict[str, str] | None = None) -> list[str]:
    with pytest.raises(InputError) as exc:
        _load(body, tmp_path, tables)
    return [str(p) for p in exc.value.problems]


def _specs(protocol: object, number: int, seed: int) -> list[dict[str, object]]:
    plan = plan_session(protocol, "SIM01", number, seed)  # type: ignore[arg-type]
    return [t.spec() for t in plan.trials]


V2_KEYS = {"session", "group", "factors", "lateral_offset_cm", "pull_end_cm", "limb", "side",
           "task", "after_trial"}  # fmt: skip
V21_KEYS = {"vocabulary", "from_participant"}


def test_the_paper_plans_identically_as_v1_and_upgraded(tmp_path: Path) -> None:
    v1 = load_protocol(PAPER)
    assert v1.sha256 == PAPER_SHA
    upgraded = tmp_path / "paper2.yaml"
    upgraded.write_text(upgrade_text(v1))
    v2 = load_protocol(upgraded)
    assert v2.protocol.format == "trialrunner.protocol/2.1"  # what upgrade now writes
    for number in (1, 2, 3, 4):
        for seed in (0, 99):
            old = _specs(v1.protocol, number, seed)
            new = [{k: v for k, v in s.items() if k not in V2_KEYS | V21_KEYS} for s in
                   _specs(v2.protocol, number, seed)]  # fmt: skip
            assert new == old
            assert all(set(s) & V2_KEYS == set() for s in old)  # /1 specs as before


def test_upgrade_keeps_comments_and_refuses_a_v2_file(tmp_path: Path, capsys: Capture) -> None:
    assert main(["protocol", "upgrade", str(PAPER)]) == 0
    out = capsys.readouterr().out
    assert out == PAPER.read_text().replace("protocol/1", "protocol/2.1", 1)
    copy = tmp_path / "p.yaml"
    copy.write_text(PAPER.read_text())
    assert main(["protocol", "upgrade", "--write", str(copy)]) == 0
    assert copy.read_text() == out and "plans unchanged" in capsys.readouterr().err
    assert main(["protocol", "upgrade", str(copy)]) == 2
    assert f"{copy}:6:9: format: already trialrunner.protocol/2.1" in capsys.readouterr().err


def test_v2_fields_in_a_v1_file_point_at_the_upgrade(tmp_path: Path) -> None:
    body = HEAD.replace("protocol/2", "protocol/1") + (
        "blocks:\n"
        "  - {id: b, kind: trial, methods: [open_loop], start_heights_cm: [5], garment: gown,\n"
        "     factors: {speed_cm_s: [5]}}\n"
    )
    (tmp_path / "p.yaml").write_text(body)
    with pytest.raises(InputError) as exc:
        load_protocol(tmp_path / "p.yaml")
    (msg,) = [str(p) for p in exc.value.problems]
    assert ":6:6: blocks[0].factors: block 'b': a format /2 field" in msg
    assert "trialrunner protocol upgrade FILE" in msg


def test_factors_cross_and_travel_into_the_plan(tmp_path: Path) -> None:
    loaded = _load(
        "controller: {rate_hz: 10}\n"
        "blocks:\n"
        "  - id: b\n    kind: trial\n    methods: [capacitive]\n    start_heights_cm: [10]\n"
        "    garment: gown\n    repetitions: 2\n"
        "    factors: {d_desired_cm: [3, 5, 7], speed_cm_s: [5, 10], side: [left]}\n",
        tmp_path,
    )
    trials = plan_session(loaded.protocol, "SIM01", 1, 0).trials  # type: ignore[attr-defined]
    assert len(trials) == 12  # 3 × 2 cells × 2 repetitions
    assert [t.factors["d_desired_cm"] for t in trials[:6]] == [3, 3, 5, 5, 7, 7]
    first = trials[0]
    assert first.controller.d_desired_cm == 3 and first.side == "left"
    assert first.controller.step_along_arm_cm == pytest.approx(0.5)  # 5 cm/s at 10 Hz
    assert trials[1].controller.step_along_arm_cm == pytest.approx(1.0)
    spec = first.spec()
    assert spec["factors"] == {"start_height_cm": 10, "method": "capacitive",
                               "d_desired_cm": 3, "speed_cm_s": 5, "side": "left"}  # fmt: skip
    assert spec["session"] == 1


def test_a_conditions_table_supplies_rows_and_its_errors_name_its_line(tmp_path: Path) -> None:
    body = (
        "variables: {pos: {description: where, in_simulation: ignore}}\n"
        "blocks:\n"
        "  - {id: b, kind: trial, methods: [open_loop], garment: gown,\n"
        "     conditions_file: starts.tsv}\n"
    )
    table = "pos\tstart_height_cm\tlateral_offset_cm\nabove\t10\t0\n\nbeside\t-5\t15\n"
    loaded = _load(body, tmp_path, {"starts.tsv": table})
    trials = plan_session(loaded.protocol, "SIM01", 1, 0).trials  # type: ignore[attr-defined]
    assert [(t.start_height_cm, t.lateral_offset_cm) for t in trials] == [(10, 0), (-5, 15)]
    assert trials[1].factors["pos"] == "beside"
    assert loaded.tables == {"starts.tsv": table}  # type: ignore[attr-defined]
    bad = table.replace("beside\t-5\t15", "beside\t-5\t99")
    (msg,) = _problems(body, tmp_path, {"starts.tsv": bad})
    assert msg.startswith(f"{tmp_path / 'starts.tsv'}:4:11: lateral_offset_cm: 99 is outside")
    msgs = _problems(body.replace("starts.tsv", "../x.csv"), tmp_path)
    want = "blocks[0].conditions_file: block 'b': must be a path relative to the protocol's"
    assert any(want in m for m in msgs)


def test_unknown_factors_and_missing_heights_say_what_would_be_right(tmp_path: Path) -> None:
    body = "blocks:\n  - {id: b, kind: trial, methods: [open_loop], garment: gown,\n" \
        "     factors: {elbow: [bent]}}\n"  # fmt: skip
    msgs = _problems(body, tmp_path)
    want = "blocks[0].factors.elbow[0]: block 'b': unknown factor 'elbow': use a trial parameter"
    assert any(want in m and "declare it under `variables`" in m for m in msgs)
    assert any("blocks[0]: block 'b': the start height is not set: write start_heights_cm "
               "(in cm, measured up from the top of the fist)" in m for m in msgs)  # fmt: skip


def test_measures_validate_and_tlx_has_six_subscales(tmp_path: Path) -> None:
    tlx = items("tlx", NasaTlxMeasure(type="nasa_tlx"))
    assert [i.item for i in tlx] == [s for s, *_ in NASA_TLX_SUBSCALES]
    assert tlx[0].check(52) == "a multiple of 5" and tlx[0].check(55) is None
    assert raw_tlx(dict.fromkeys((s for s, *_ in NASA_TLX_SUBSCALES), 30.0)) == 30.0
    body = (
        "measures:\n  c: {type: likert, prompt: 'How?', points: 7,\n"
        "      anchors: [{point: 1, label: bad}, {point: 5, label: ok}]}\n"
        "blocks:\n  - {id: b, kind: trial, methods: [open_loop], start_heights_cm: [5],\n"
        "     garment: gown, after_trial: [c, nope]}\n"
    )
    (msg,) = _problems(body, tmp_path)
    assert msg.endswith(":5:3: measures.c: label both ends of the scale: anchors 1 and 7")
    (msg,) = _problems(body.replace("point: 5", "point: 7"), tmp_path)
    assert msg.endswith("blocks[0].after_trial[1]: block 'b': unknown measure 'nope'; defined: c")


def test_block_order_groups_and_sessions(tmp_path: Path) -> None:
    blocks = "".join(
        f"  - {{id: {b}, kind: trial, methods: [open_loop], start_heights_cm: [5], "
        f"garment: gown}}\n"
        for b in ("a", "b", "c")
    )
    body = (
        "design:\n"
        "  block_order: {mode: latin_square, blocks: [a, b, c]}\n"
        "  groups: [{id: g1, sets: {side: left}}, {id: g2, sets: {side: right}}]\n"
        "  sessions: [{blocks: [a, b, c]}, {blocks: [c]}]\n"
        f"blocks:\n{blocks}"
        "  - {id: rest, kind: break, duration_s: 60}\n"
    )
    p = _load(body, tmp_path).protocol  # type: ignore[attr-defined]
    orders = [plan_session(p, "SIM01", n, 0).block_order for n in range(1, 7)]
    assert orders[0] == ("a", "c", "b") and len(set(orders)) == 6  # Williams rows, 3 levels
    groups = [plan_session(p, "SIM01", n, 0).trials[0] for n in (1, 2, 3)]
    assert [(t.group, t.side) for t in groups] == [("g1", "left"), ("g2", "right"),
                                                  ("g1", "left")]  # fmt: skip
    second = plan_session(p, "SIM01", 1, 0, session=2)
    assert [t.block for t in second.trials] == ["c"] and second.trials[0].session == 2
    assert second.to_json()["session"] == 2 and second.trials[0].spec()["session"] == 2
    with pytest.raises(PlanError, match="the protocol has 2 session"):
        plan_session(p, "SIM01", 1, 0, session=3)
    order = p.design.block_order.model_copy(update={"mode": "randomized"})
    design = p.design.model_copy(update={"block_order": order})
    randomized = p.model_copy(update={"design": design})
    by_seed = {plan_session(randomized, "SIM01", 1, s).block_order for s in range(8)}
    assert len(by_seed) > 1  # the seed (recorded in the plan) sets the order
    assert (
        plan_session(randomized, "SIM01", 1, 5).block_order
        == plan_session(randomized, "SIM01", 1, 5).block_order
    )


def test_steps_and_measures_are_placed_between_trials(capsys: Capture) -> None:
    path = str(PROTOCOLS / "comfort-distance-speed.yaml")
    assert main(["protocol", "plan", path, "--participant-number", "1", "--seed", "1",
                 "--json"]) == 0  # fmt: skip
    plan = json.loads(capsys.readouterr().out)
    steps = [(s["id"], s["before"]) for s in plan["steps"]]
    assert steps == [("welcome", 1), ("right-arm.after_block", 7), ("rest", 7),
                     ("left-arm.after_block", 13), ("session.after_session", 13)]  # fmt: skip
    assert plan["block_order"] == ["welcome", "right-arm", "rest", "left-arm"]
    assert {t["factors"]["side"] for t in plan["trials"][:6]} == {"right"}
    assert main(["protocol", "plan", path, "--participant-number", "2", "--seed", "1",
                 "--json"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["block_order"][1] == "left-arm"


def test_outcome_mapping_must_name_answers(tmp_path: Path) -> None:
    body = (
        "outcome_question:\n  prompt: How?\n  answers:\n"
        "    - {key: g, outcome: good, label: good, success: true}\n"
        "    - {key: m, outcome: missed, label: missed}\n"
        "  from_simulation: {success: good, caught: snagged, missed: missed}\n"
        "blocks:\n  - {id: b, kind: trial, methods: [open_loop], start_heights_cm: [5],"
        " garment: gown}\n"
    )
    (msg,) = _problems(body, tmp_path)
    assert "outcome_question.from_simulation.caught: 'snagged' is not an answer's outcome" in msg


def test_stopping_rules_name_known_reasons(tmp_path: Path) -> None:
    body = (
        "stopping_rules:\n  - {id: r, scope: session, count: {stop_reason: force_limt},"
        " threshold: 2}\n"
        "blocks:\n  - {id: b, kind: trial, methods: [open_loop], start_heights_cm: [5],"
        " garment: gown}\n"
    )
    (msg,) = _problems(body, tmp_path)
    assert "stopping_rules[0].count.stop_reason: unknown stop reason 'force_limt'" in msg
    assert "force_limit" in msg


def test_every_example_protocol_checks_and_plans() -> None:
    for name in ("comfort-distance-speed", "haptic-pulls", "multiaxis-dress-and-bathe"):
        loaded = load_protocol(PROTOCOLS / f"{name}.yaml")
        plan = plan_session(loaded.protocol, "SIM01", 1, 0)
        assert plan.v2 and plan.trials and all(t.factors for t in plan.trials)
    text = (PROTOCOLS / "haptic-pulls.yaml").read_text()
    table = (PROTOCOLS / "haptic-start-positions.csv").read_text()
    again = protocol_from_text(text, "copy/protocol.yaml", {"haptic-start-positions.csv": table})
    assert again.sha256 == load_protocol(PROTOCOLS / "haptic-pulls.yaml").sha256


@pytest.mark.parametrize(
    ("line", "expected"),
    [
        (
            "controller: {rate_hz: 1e-300}\n",
            "controller.rate_hz: should be greater than or equal to 1",
        ),
        ("controller: {step_along_arm_cm: 1e-300}\n", "greater than or equal to 0.01"),
        ("safety: {stale_ft_s: 1e-300}\n", "greater than or equal to 0.001"),
        ('measures: {r: {type: text, prompt: "a\\u202eb"}}\n', "bidirectional control U+202E"),
    ],
)
def test_physical_bounds_and_bounded_text(tmp_path: Path, line: str, expected: str) -> None:
    body = line + (
        "blocks:\n  - {id: b, kind: trial, methods: [open_loop], start_heights_cm: [5],"
        " garment: gown}\n"
    )
    msgs = _problems(body, tmp_path)
    assert any(expected in m for m in msgs), msgs


def test_a_start_level_with_the_fist_must_be_beside_it(tmp_path: Path) -> None:
    body = (
        "blocks:\n  - {id: b, kind: trial, methods: [open_loop], garment: gown,\n"
        "     factors: {start_height_cm: [10, 0], lateral_offset_cm: [0, 12]}}\n"
    )
    (msg,) = _problems(body, tmp_path)
    assert "a start 0 cm from the top of the fist (level with or below it) 0 cm to the side" in msg
    assert "at least 10 cm to the side (lateral_offset_cm)" in msg
    ok = body.replace("start_height_cm: [10, 0], lateral_offset_cm: [0, 12]",
                      "start_height_cm: [0], lateral_offset_cm: [-12, 12]")  # fmt: skip
    trials = plan_session(_load(ok, tmp_path).protocol, "SIM01", 1, 0).trials  # type: ignore[attr-defined]
    assert [(t.start_height_cm, t.lateral_offset_cm) for t in trials] == [(0, -12), (0, 12)]
