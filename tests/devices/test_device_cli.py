"""``devices``, ``sensor stream`` and ``emulate``, run in-process through argparse."""

from __future__ import annotations

import json
import threading
from pathlib import Path
from typing import Any

import pytest
from devwait import wait_for

from trialrunner.cli import _Parser, cmd_devices, cmd_emulate, cmd_sensor
from trialrunner.drivers.touchboard import TouchBoardSensor
from trialrunner.emulators.ati_can import AtiCanEmulator
from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.emulators.faults import apply_fault
from trialrunner.emulators.touchboard import TouchBoardEmulator
from trialrunner.engine.params import SensorModel
from trialrunner.errors import InputError
from trialrunner.inputs.protocol.model import SensorModelSpec


def cli(*argv: str) -> int:
    """Parse and run one of this area's commands exactly as ``trialrunner`` would."""
    parser = _Parser(prog="trialrunner")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    for module in (cmd_devices, cmd_sensor, cmd_emulate):
        module.register(sub)
    args = parser.parse_args(list(argv))
    code: int = args.func(args)
    return code


def json_lines(text: str) -> list[dict[str, Any]]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


def test_devices_json_lists_serial_ports_and_can(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli("devices", "--json", "--can-interface", "virtual") == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"backends", "serial", "can"}
    assert {"sim", "rosbridge"} <= set(out["backends"]["robot"])
    for port in out["serial"]:
        assert set(port) >= {"device", "usb", "description"}


def test_stream_touchboard_json(capsys: pytest.CaptureFixture[str]) -> None:
    with TouchBoardEmulator(rate_hz=100) as emu:
        assert cli("sensor", "stream", "--touchboard", emu.port, "--seconds", "1.0", "--json") == 0
    rows = json_lines(capsys.readouterr().out)
    assert len(rows) >= 60
    assert all(set(r) == {"t", "raw", "delta_c", "distance_cm", "in_range"} for r in rows)
    model = SensorModel.from_spec(SensorModelSpec())
    assert all(r["delta_c"] is None for r in rows[:49])
    baseline = sum(r["raw"] for r in rows[:50]) / 50
    for r in rows[50:]:
        assert r["delta_c"] == pytest.approx(baseline - r["raw"])
        assert r["distance_cm"] == pytest.approx(model.distance_m(r["delta_c"]) * 100)
    assert 0 <= rows[0]["t"] < 1.0


def test_stream_ati_rdt_tared(capsys: pytest.CaptureFixture[str]) -> None:
    with AtiRdtEmulator(lambda t: (1.0, 2.0, 3.0, 0.1, 0.2, 0.3)) as emu:
        counts = ["--counts-per-force", "1e6", "--counts-per-torque", "1e6"]
        code = cli("sensor", "stream", "--ati-rdt", emu.address, *counts, "--seconds", "0.5",
                   "--json", "--tare")  # fmt: skip
    assert code == 0
    captured = capsys.readouterr()
    rows = json_lines(captured.out)
    assert len(rows) > 100
    assert all(set(r) == {"t", "fx", "fy", "fz", "tx", "ty", "tz"} for r in rows)
    assert all(abs(r["fz"]) < 1e-9 for r in rows)
    assert "Hz measured" in captured.err


def test_stream_ati_can_untared(capsys: pytest.CaptureFixture[str]) -> None:
    with AtiCanEmulator(lambda t: (0, 0, 5.0, 0, 0, 0), channel="cli-can"):
        code = cli("sensor", "stream", "--ati-can", "cli-can", "--interface", "virtual",
                   "--seconds", "0.4", "--json")  # fmt: skip
    assert code == 0
    rows = json_lines(capsys.readouterr().out)
    assert rows and all(r["fz"] == pytest.approx(5.0, abs=0.02) for r in rows)


def test_stream_from_a_rig_streams_both(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with TouchBoardEmulator(rate_hz=100) as tb, AtiRdtEmulator(rate_hz=200) as rdt:
        rig = tmp_path / "rig.yaml"
        rig.write_text(
            "format: trialrunner.rig/1\nid: bench\n"
            "robot: {driver: sim}\n"
            f"capacitive: {{driver: touchboard, params: {{port: '{tb.port}'}}}}\n"
            f"force_torque: {{driver: ati-rdt, params: {{host: 127.0.0.1, port: {rdt.port}}}}}\n"
            "simulated: true\n"
        )
        assert cli("sensor", "stream", "--rig", str(rig), "--seconds", "0.6", "--json") == 0
    rows = json_lines(capsys.readouterr().out)
    assert any("raw" in r for r in rows) and any("fx" in r for r in rows)


def test_bad_input_is_named(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="--counts-per-force and --counts-per-torque"):
        cli("sensor", "stream", "--ati-rdt", "127.0.0.1")
    with pytest.raises(InputError, match="--electrode"):
        cli("sensor", "stream", "--touchboard", "loop://", "--electrode", "20")
    rig = tmp_path / "rig.yaml"
    rig.write_text(
        "format: trialrunner.rig/1\nid: r\nsimulated: true\nrobot: {driver: sim}\n"
        "capacitive:\n  driver: touchboard\n  params:\n    port: loop://\n    electrode: 99\n"
        "force_torque: {driver: sim}\n"
    )
    with pytest.raises(InputError) as info:
        cli("sensor", "stream", "--rig", str(rig), "--role", "capacitive")
    assert f"{rig}:9:" in str(info.value) and "capacitive.params.electrode" in str(info.value)
    rig.write_text(rig.read_text().replace("electrode: 99", "electrode: 3"))
    with pytest.raises(InputError, match=r"force_torque\.driver"):
        cli("sensor", "stream", "--rig", str(rig), "--role", "force_torque")
    with pytest.raises(SystemExit) as exit_info:
        cli("sensor", "stream")  # one sensor is required
    assert exit_info.value.code == 2


def test_unreachable_sensor_fails_with_exit_1(tmp_path: Path) -> None:
    assert cli("sensor", "stream", "--touchboard", str(tmp_path / "none"), "--seconds", "0.1") == 1


def test_emulate_touchboard_with_link_and_scheduled_fault(tmp_path: Path) -> None:
    link = tmp_path / "tb"
    codes: list[int] = []
    runner = threading.Thread(
        target=lambda: codes.append(
            cli(
                "emulate",
                "touchboard",
                "--link",
                str(link),
                "--rate-hz",
                "100",
                "--seconds",
                "6",  # 4.2 s of frames after the fault: a loaded host may reconnect late
                "--fault",
                "1.5 disconnect 0.3",
            )
        )
    )
    runner.start()
    try:
        assert wait_for(link.is_symlink)
        errors: list[BaseException] = []
        frames: list[object] = []
        sensor = TouchBoardSensor("cap", {"port": str(link), "reconnect_interval_s": 0.05}, None)
        sensor.subscribe(frames.append)
        sensor.subscribe_errors(errors.append)
        with sensor:
            assert wait_for(lambda: bool(errors), timeout=3.0)
            n = len(frames)
            assert wait_for(lambda: len(frames) > n + 10, timeout=4.0)
    finally:
        runner.join(8.0)
    assert codes == [0]
    assert not link.exists()  # the emulator cleans its link up


def test_fault_commands_reach_each_emulator() -> None:
    tb = TouchBoardEmulator()
    assert apply_fault(tb, "spike 300 5") == "spike 300 5"
    with pytest.raises(ValueError, match="unknown fault"):
        apply_fault(tb, "explode")
    with pytest.raises(ValueError, match="usage: drop N"):
        apply_fault(tb, "drop")
    with AtiRdtEmulator() as rdt:
        apply_fault(rdt, "status 0x80000001 3")
        apply_fault(rdt, "gap 4")
    with AtiCanEmulator(channel="faults") as can_emu:
        apply_fault(can_emu, "half 2")
    with pytest.raises(InputError, match="SECONDS COMMAND"):
        cmd_emulate._schedule(["soon garbage"])


def test_emulate_rejects_a_bad_schedule_before_starting() -> None:
    with pytest.raises(InputError, match="unknown fault 'explode'"):
        cli("emulate", "ati-rdt", "--port", "0", "--fault", "0.1 explode")


def test_human_output_shows_status_lines_and_the_rate(capsys: pytest.CaptureFixture[str]) -> None:
    with TouchBoardEmulator(rate_hz=100) as emu:
        assert cli("sensor", "stream", "--touchboard", emu.port, "--seconds", "0.8") == 0
    out = capsys.readouterr()
    lines = [line for line in out.out.splitlines() if line.startswith("capacitive")]
    assert 3 <= len(lines) <= 12  # about ten a second, not one per frame
    assert "Hz)" in lines[-1] and ("ΔC=" in lines[-1] or "baseline" in lines[-1])
    assert "samples" in out.err and "malformed_lines" in out.err


def test_devices_human_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli("devices", "--can-interface", "virtual") == 0
    out = capsys.readouterr().out
    assert "Serial ports" in out and "CAN interfaces" in out
