"""The last hostile inputs of issue 27: each a clean error with the documented exit
code (2: bad input or an unusable output path), never a traceback."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from trialrunner.cli import main

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "protocols/smoke.yaml"
SIM_RIG = REPO / "rigs/sim.yaml"


def _err(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_run_refuses_a_protocol_that_is_a_symlink_loop(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    loop = tmp_path / "loop.yaml"
    loop.symlink_to(loop)
    argv = ["run", str(loop), "--rig", str(SIM_RIG), "--participant", "P01",
            "--out", str(tmp_path / "runs")]  # fmt: skip
    assert main(argv) == 2
    assert f"{loop}: protocol: is a symlink loop" in _err(capsys)
    argv = ["run", str(SMOKE), "--rig", str(loop), "--participant", "P01",
            "--out", str(tmp_path / "runs")]  # fmt: skip
    assert main(argv) == 2
    assert f"{loop}: --rig: is a symlink loop" in _err(capsys)
    assert not (tmp_path / "runs").exists()


def test_recover_refuses_an_output_folder_that_does_not_exist(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mcap = tmp_path / "x.mcap"
    mcap.write_bytes(b"\x89MCAP0\r\n")  # torn right after the magic: recoverable
    out = tmp_path / "missing" / "dir" / "x.mcap"
    assert main(["recover", str(mcap), "-o", str(out)]) == 2
    assert f"its folder {out.parent} does not exist" in _err(capsys)
    assert not (tmp_path / "missing").exists()


def test_calibrate_fit_names_what_a_device_fifo_or_loop_is(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "sweep.csv"
    os.mkfifo(fifo)
    loop = tmp_path / "loop.csv"
    loop.symlink_to(loop)
    device = "is not a regular file (a device, FIFO or socket)"
    cases = [("/dev/zero", device), (str(fifo), device),
             (str(loop), "cannot be read (Too many levels of symbolic links)")]  # fmt: skip
    for path, why in cases:
        assert main(["calibrate", "fit", path]) == 2, path
        err = _err(capsys)
        assert f"{path}: {why}" in err and "no such file" not in err


def test_a_huge_integer_is_reported_without_pythons_advice(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    protocol = tmp_path / "p.yaml"
    text = SMOKE.read_text().replace("version: 1.0.0", "version: 1.0.0\n  seed: " + "9" * 5000)
    protocol.write_text(text)
    assert main(["protocol", "check", str(protocol)]) == 2
    err = _err(capsys)
    assert "a whole number of 5000 digits" in err
    assert "set_int_max_str_digits" not in err and "9" * 100 not in err

    session = tmp_path / "s"
    session.mkdir()
    (session / "session.json").write_text(json.dumps({"seed": 1}))
    (session / "journal.jsonl").write_text('{"event":"session_start","time_ns":' + "9" * 5000
                                           + "}\n")  # fmt: skip
    assert main(["inspect", str(session)]) == 2
    err = _err(capsys)
    assert "journal.jsonl:1:1: not a JSON line: a number of more than 4300 digits" in err
    assert "set_int_max_str_digits" not in err
