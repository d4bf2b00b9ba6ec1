"""Loading protocols, participants and rigs; the protocol-against-rig rules."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from trialrunner.errors import InputError
from trialrunner.inputs.loader import (
    check_against_rig,
    load_participant,
    load_protocol,
    load_registry,
    load_rig,
    protocol_from_text,
    require_fits_rig,
    resolve_participant,
)
from trialrunner.inputs.participant import simulated_participant
from trialrunner.inputs.protocol.plan import canonical_sha256, plan_session

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
DATA = HERE / "data"
PAPER = REPO / "protocols" / "erickson2018-dressing.yaml"
STUDIES = [
    *sorted((REPO / "protocols").glob("*.yaml")),
    *sorted(p for p in DATA.glob("*.yaml") if "rig" not in p.name),
]


def _messages(exc: pytest.ExceptionInfo[InputError]) -> list[str]:
    return [str(p) for p in exc.value.problems]


@pytest.mark.parametrize("path", STUDIES, ids=lambda p: p.stem)
def test_every_shipped_and_test_protocol_loads_and_fits_the_sim_rig(path: Path) -> None:
    loaded = load_protocol(path)
    assert loaded.text == path.read_text()
    assert loaded.sha256 == canonical_sha256(loaded.protocol)
    assert loaded.path == path
    problems = check_against_rig(loaded, load_rig(REPO / "rigs" / "sim.yaml"))
    if path.stem == "multiaxis-dress-and-bathe":  # design (a): no engine can run it yet
        assert {p.path for p in problems} == {
            "capacitive_sensor.electrodes", "blocks[1].task", "blocks[2].task"
        }  # fmt: skip
    else:
        assert problems == []


def test_other_studies_need_no_code_change() -> None:
    left = load_protocol(DATA / "left-arm-other-heights.yaml").protocol
    assert left.study.arm == "left"
    assert left.blocks[0].start_heights_cm == [3, 8, 12]  # type: ignore[union-attr]
    three = load_protocol(DATA / "three-methods-latin.yaml").protocol
    soft = three.methods["capacitive_soft"]
    assert soft.law == "capacitive_pd" and soft.controller is not None
    gains = {
        (t.method, t.controller.kp, t.controller.kd, t.controller.d_desired_cm)
        for t in plan_session(three, "SIM01", 1, 0).trials
    }
    assert gains == {
        ("open_loop", 0.3, 0.2, 5),
        ("capacitive", 0.3, 0.2, 5),
        ("capacitive_soft", 0.15, 0.05, 6),
    }
    smock = load_protocol(DATA / "smock-randomized.yaml").protocol
    assert set(smock.garments) == {"smock"} and set(smock.clothing) == {"fleece"}
    assert "partial" in smock.repeat.when


def test_protocol_from_text_matches_the_file() -> None:
    text = PAPER.read_text()
    assert protocol_from_text(text).sha256 == load_protocol(PAPER).sha256


def test_all_problems_of_a_file_are_reported_together(tmp_path: Path) -> None:
    text = PAPER.read_text()
    text = text.replace("kp: 0.3", "kp: -1").replace("force_limit_n: 10", "force_limit_n: ten")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text)
    with pytest.raises(InputError) as info:
        load_protocol(bad)
    paths = [p.path for p in info.value.problems]
    assert paths == ["controller.kp", "safety.force_limit_n"]
    assert all(p.line > 0 and p.file == str(bad) for p in info.value.problems)


def test_missing_and_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        load_protocol(tmp_path / "nope.yaml")
    assert _messages(info) == [f"{tmp_path / 'nope.yaml'}: no such file"]
    binary = tmp_path / "b.yaml"
    binary.write_bytes(b"format: \xff\xfe\n")
    with pytest.raises(InputError) as info:
        load_protocol(binary)
    assert "not UTF-8" in _messages(info)[0]


# --- protocol against rig -----------------------------------------------------------


def test_force_limits_above_the_rig_maximum_point_at_the_protocol() -> None:
    rig = load_rig(DATA / "lab-rig-5n.yaml")
    smock = load_protocol(DATA / "smock-randomized.yaml")
    problems = check_against_rig(smock, rig)
    # The study level (6 N) is too high; the block override (5 N) is exactly allowed.
    assert [(p.line, p.path) for p in problems] == [(11, "safety.force_limit_n")]
    assert "6 N is above the hard maximum of rig 'lab-5n' (5 N" in problems[0].message


def test_an_unwritten_default_above_the_maximum_says_so() -> None:
    rig = load_rig(DATA / "lab-rig-5n.yaml")
    problems = check_against_rig(load_protocol(REPO / "protocols" / "smoke.yaml"), rig)
    assert len(problems) == 1 and "built-in default" in problems[0].message


def test_speed_above_the_rig_maximum(tmp_path: Path) -> None:
    text = (REPO / "protocols" / "smoke.yaml").read_text()
    fast = tmp_path / "fast.yaml"
    fast.write_text(
        text.replace("    locations_cm: [20]", "    locations_cm: [20]\n    speed_cm_s: 9")
    )
    problems = check_against_rig(load_protocol(fast), load_rig(DATA / "lab-rig-5n.yaml"))
    sweep = [p for p in problems if p.path == "blocks[3].speed_cm_s"]
    assert sweep and "9 cm/s is above the speed limit" in sweep[0].message


# --- participants ----------------------------------------------------------------------


def test_shipped_registry() -> None:
    registry = load_registry(REPO / "participants")
    assert sorted(registry) == ["P01", "P02", "P03"]
    assert [registry[i].number for i in ("P01", "P02", "P03")] == [1, 2, 3]
    assert all(p.consent.form_version == "1" for p in registry.values())
    assert registry["P01"].consents_to("1") and not registry["P03"].consents_to("1")


def test_registry_collects_problems_of_every_file(tmp_path: Path) -> None:
    for case in ("email", "negative-arm"):
        shutil.copy(HERE / "bad" / "participants" / case / "P01.yaml", tmp_path / f"{case}.yaml")
    with pytest.raises(InputError) as info:
        load_registry(tmp_path)
    files = {Path(p.file).name for p in info.value.problems}
    assert files == {"email.yaml", "negative-arm.yaml"}


def test_registry_ignores_readme_and_requires_a_directory(tmp_path: Path) -> None:
    shutil.copy(REPO / "participants" / "P01.yaml", tmp_path)
    (tmp_path / "README.md").write_text("# not a participant\n")
    assert list(load_registry(tmp_path)) == ["P01"]
    with pytest.raises(InputError, match="no such directory"):
        load_registry(tmp_path / "missing")


def test_a_lab_may_use_its_own_id_pattern(tmp_path: Path) -> None:
    entry = (REPO / "participants" / "P01.yaml").read_text().replace("P01", "DR014")
    (tmp_path / "DR014.yaml").write_text(entry)
    with pytest.raises(InputError, match="does not follow the registry's pattern"):
        load_registry(tmp_path)
    assert list(load_registry(tmp_path, id_pattern=r"^DR[0-9]{3}$")) == ["DR014"]
    assert load_participant(tmp_path / "DR014.yaml", id_pattern=r"^DR[0-9]{3}$").number == 1


def test_simulated_participants() -> None:
    p = simulated_participant("SIM07")
    assert (p.id, p.number) == ("SIM07", 7)
    assert 65 <= p.arm_length_cm <= 76
    assert p.consents_to("1")
    assert resolve_participant("SIM12", "/nonexistent").number == 12
    for bad in ("SIM00", "SIM999999"):
        with pytest.raises(InputError, match="run from 1 to 100000"):
            simulated_participant(bad)


def test_resolve_participant_from_the_registry() -> None:
    assert resolve_participant("P02", REPO / "participants").number == 2
    with pytest.raises(InputError, match=r"no participant 'P09'.*registered: P01, P02, P03"):
        resolve_participant("P09", REPO / "participants")


# --- rigs ------------------------------------------------------------------------------


def test_shipped_sim_rig() -> None:
    loaded = load_rig(REPO / "rigs" / "sim.yaml")
    rig = loaded.rig
    assert rig.simulated and rig.robot.driver == "sim"
    assert rig.limits.force_limit_n == 10
    assert loaded.text == (REPO / "rigs" / "sim.yaml").read_text()


def test_rig_with_real_drivers_loads() -> None:
    rig = load_rig(DATA / "lab-rig-5n.yaml").rig
    assert rig.capacitive.driver == "touchboard"
    assert rig.force_torque.params == {"channel": "can0", "bitrate": 250000, "base_id": 0x20}


def test_require_fits_rig_refuses_with_every_problem() -> None:
    smock = load_protocol(DATA / "smock-randomized.yaml")
    require_fits_rig(smock, load_rig(REPO / "rigs" / "sim.yaml"))  # fits: no exception
    with pytest.raises(InputError) as info:
        require_fits_rig(smock, load_rig(DATA / "lab-rig-5n.yaml"))
    assert [p.path for p in info.value.problems] == ["safety.force_limit_n"]


def test_registry_refuses_subfolders(tmp_path: Path) -> None:
    shutil.copy(REPO / "participants" / "P01.yaml", tmp_path)
    (tmp_path / "old").mkdir()
    with pytest.raises(InputError) as info:
        load_registry(tmp_path)
    assert _messages(info) == [
        f"{tmp_path / 'old'}: not a registry file: this folder holds only <ID>.yaml entries "
        "and README.md; keep anything else, above all the pseudonym key, outside it"
    ]


def _smoke_with(tmp_path: Path, extra: str, block_extra: str = "") -> Path:
    text = (REPO / "protocols" / "smoke.yaml").read_text()
    text = text.replace("    locations_cm: [20]\n", "    locations_cm: [20]\n" + block_extra)
    path = tmp_path / "p.yaml"
    path.write_text(text + extra)
    return path


def test_partial_sensor_overrides_are_checked_once_merged(tmp_path: Path) -> None:
    # Study floor -2 with a block beta of 3: valid once merged, though the block's
    # override alone (with the default floor -3.5) would not be.
    ok = _smoke_with(tmp_path, "sensor_model: {delta_c_floor_counts: -2}\n",
                     "    sensor_model: {beta_counts: 3}\n")  # fmt: skip
    merged = load_protocol(ok).protocol
    assert merged.blocks[3].sensor_model is not None
    with pytest.raises(InputError) as info:
        load_protocol(_smoke_with(tmp_path, "sensor_model: {beta_counts: 3}\n"))
    assert [p.path for p in info.value.problems] == ["sensor_model.delta_c_floor_counts"]


def test_rig_calibration_is_checked_against_the_protocols_sensor_model(tmp_path: Path) -> None:
    rig_text = (REPO / "rigs" / "sim.yaml").read_text() + "calibration: {beta_counts: 3}\n"
    rig_path = tmp_path / "rig.yaml"
    rig_path.write_text(rig_text)
    problems = check_against_rig(
        load_protocol(REPO / "protocols" / "smoke.yaml"), load_rig(rig_path)
    )
    assert [p.path for p in problems] == ["sensor_model"]
    assert "with the calibration of rig 'sim'" in problems[0].message
