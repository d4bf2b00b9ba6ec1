"""The CLI contract of issue 2, run in-process: protocol check|plan|schema, participants."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from trialrunner.cli import main

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
PAPER = str(REPO / "protocols" / "erickson2018-dressing.yaml")
SMOKE = str(REPO / "protocols" / "smoke.yaml")
REGISTRY = str(REPO / "participants")
TRIAL_KEYS = {
    "index",
    "block",
    "kind",
    "method",
    "start_height_cm",
    "condition",
    "repetition",
    "recorded",
}

Capture = pytest.CaptureFixture[str]


def _run(capsys: Capture, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_check_prints_one_ok_line_per_valid_file(capsys: Capture) -> None:
    code, out, err = _run(capsys, "protocol", "check", PAPER, SMOKE)
    assert (code, err) == (0, "")
    lines = out.splitlines()
    assert [x.split(":")[0] for x in lines] == [f"OK {PAPER}", f"OK {SMOKE}"]
    assert "53 planned" in lines[0] and "40 trials" in lines[0]


def test_check_against_a_rig(capsys: Capture) -> None:
    code, out, _ = _run(capsys, "protocol", "check", PAPER, "--rig", str(REPO / "rigs/sim.yaml"))
    assert code == 0 and out.rstrip().endswith("fits rig sim")
    code, out, err = _run(
        capsys, "protocol", "check", PAPER, "--rig", str(HERE / "data" / "lab-rig-5n.yaml")
    )
    assert code == 2 and out == ""
    assert err.startswith(f"{PAPER}:37:18: safety.force_limit_n: 10 N is above the hard maximum")


def test_check_reports_bad_files_and_still_passes_good_ones(capsys: Capture) -> None:
    bad = str(HERE / "bad" / "protocol-negative-height.yaml")
    code, out, err = _run(capsys, "protocol", "check", SMOKE, bad)
    assert code == 2
    assert out.startswith(f"OK {SMOKE}")
    assert err.startswith(f"{bad}:10:27: blocks[0].start_heights_cm[1]: ")


def test_plan_json_has_exactly_the_documented_keys(capsys: Capture) -> None:
    code, out, err = _run(
        capsys, "protocol", "plan", PAPER, "--participant-number", "2", "--seed", "5", "--json"
    )
    assert (code, err) == (0, "")
    plan = json.loads(out)
    assert set(plan) == {"protocol_sha256", "seed", "participant", "trials"}
    assert plan["seed"] == 5 and plan["participant"] == "SIM02"
    assert len(plan["protocol_sha256"]) == 64
    assert all(set(t) == TRIAL_KEYS for t in plan["trials"])
    assert {t["kind"] for t in plan["trials"]} == {"practice", "trial", "demo", "calibration"}
    assert {t["method"] for t in plan["trials"]} == {"open_loop", "capacitive", None}
    recorded = [t for t in plan["trials"] if t["kind"] == "trial"]
    assert [t["method"] for t in recorded[:2]] == [
        "capacitive",
        "open_loop",
    ]  # even: capacitive first


def test_plan_for_a_registered_participant(
    capsys: Capture, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(REPO)  # the default registry is ./participants
    code, out, _ = _run(
        capsys, "protocol", "plan", PAPER, "--participant", "P03", "--seed", "1", "--json"
    )
    assert code == 0
    plan = json.loads(out)
    assert plan["participant"] == "P03"
    assert [t["method"] for t in plan["trials"] if t["kind"] == "trial"][:2] == [
        "open_loop",
        "capacitive",
    ]


def test_plan_warns_when_consent_is_missing(capsys: Capture) -> None:
    code, _, err = _run(
        capsys,
        "protocol",
        "plan",
        SMOKE,
        "--participant",
        "P03",
        "--participants",
        REGISTRY,
        "--seed",
        "1",
    )
    assert code == 0 and "consent 'pending'" in err


def test_plan_without_seed_picks_one_and_records_it(capsys: Capture) -> None:
    code, out, err = _run(capsys, "protocol", "plan", SMOKE, "--participant", "SIM01", "--json")
    assert code == 0
    seed = json.loads(out)["seed"]
    assert f"seed {seed} chosen at random: pass --seed {seed}" in err


def test_plan_table(capsys: Capture) -> None:
    code, out, _ = _run(capsys, "protocol", "plan", SMOKE, "--participant", "SIM02", "--seed", "9")
    assert code == 0
    assert "participant SIM02 (number 2), seed 9" in out
    rows = [x.split() for x in out.splitlines() if x.strip()[:1].isdigit() and "planned" not in x]
    assert [r[0] for r in rows] == [str(i) for i in range(1, 8)]
    assert [r[3] for r in rows[1:5]] == ["capacitive", "open_loop", "capacitive", "open_loop"]
    assert "7 planned: 1 practice trial, 4 trials, 1 demo, 1 calibration sweep; 6 analysed" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--participant", "P09", "--participants", REGISTRY], "no participant 'P09'"),
        (["--participant-number", "3", "--participants", REGISTRY], "only used with --participant"),
        (["--participant", "P01", "--participants", "/nonexistent"], "no such directory"),
    ],
)
def test_plan_bad_participant_arguments(capsys: Capture, argv: list[str], message: str) -> None:
    code, out, err = _run(capsys, "protocol", "plan", SMOKE, *argv)
    assert code == 2 and out == "" and message in err and "Traceback" not in err


@pytest.mark.parametrize(
    "argv",
    [
        ["--participant-number", "0"],
        ["--participant-number", "100001"],
        ["--participant-number", "x"],
        ["--participant", "SIM01", "--seed", "-1"],
        ["--participant", "SIM01", "--participant-number", "1"],
        [],
    ],
)
def test_plan_bad_arguments_exit_2(capsys: Capture, argv: list[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["protocol", "plan", SMOKE, *argv])
    assert info.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


def test_schema_is_the_shipped_file(capsys: Capture) -> None:
    code, out, _ = _run(capsys, "protocol", "schema")
    assert code == 0
    assert out == (REPO / "docs" / "protocol.schema.json").read_text()
    schema = json.loads(out)
    assert schema["$schema"].startswith("https://json-schema.org/")
    assert schema["additionalProperties"] is False
    assert "blocks" in schema["required"]


@pytest.mark.parametrize("kind", ["participant", "rig"])
def test_schema_of_other_formats(capsys: Capture, kind: str) -> None:
    code, out, _ = _run(capsys, "protocol", "schema", kind)
    assert code == 0 and json.loads(out)["title"].startswith(f"trialrunner.{kind}/1")


def test_participants_check_and_list(capsys: Capture, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(REPO)
    code, out, _ = _run(capsys, "participants", "check")
    assert code == 0 and out == "OK participants: 3 participants (P01, P02, P03)\n"
    code, out, _ = _run(capsys, "participants", "list", "--json")
    listed = json.loads(out)
    assert [p["id"] for p in listed] == ["P01", "P02", "P03"]
    assert set(listed[0]) == {
        "format",
        "id",
        "number",
        "arm_length_cm",
        "fist_height_cm",
        "handedness",
        "consent",
    }
    code, out, _ = _run(capsys, "participants", "list", REGISTRY)
    assert code == 0 and "P02" in out and "pending" in out


def test_python_dash_m_entry_point() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "trialrunner", "protocol", "check", SMOKE],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0 and done.stdout.startswith("OK ")


def test_check_with_a_bad_rig_passes_no_protocol(capsys: Capture) -> None:
    bad_rig = str(HERE / "bad" / "rig-unknown-driver.yaml")
    code, out, err = _run(capsys, "protocol", "check", SMOKE, "--rig", bad_rig)
    assert code == 2 and out == ""  # not checked against the rig, so not OK
    assert err.startswith(f"{bad_rig}:10:11: force_torque.driver: ")


def test_check_a_folder_checks_its_yaml_files(capsys: Capture) -> None:
    code, out, _ = _run(capsys, "protocol", "check", str(REPO / "protocols"))
    assert code == 0
    assert [x.split(":")[0] for x in out.splitlines()] == [
        f"OK {REPO / 'protocols' / name}"
        for name in (
            "comfort-arms-grouped.yaml",
            "comfort-distance-speed.yaml",
            "erickson2018-dressing.yaml",
            "haptic-pulls.yaml",
            "multiaxis-dress-and-bathe.yaml",
            "smoke.yaml",
        )
    ]


def test_check_an_empty_folder_is_an_error(capsys: Capture, tmp_path: Path) -> None:
    code, out, err = _run(capsys, "protocol", "check", str(tmp_path))
    assert (code, out) == (2, "") and "no protocol files" in err
