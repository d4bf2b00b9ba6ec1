"""Writing a fit into a rig file: only the calibration lines change; atomic; validated."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from trialrunner.analysis.rigfile import updated_text, write_calibration
from trialrunner.cli import main
from trialrunner.errors import InputError
from trialrunner.inputs.rig import Rig

REPO = Path(__file__).resolve().parent.parent.parent
DATA = REPO / "tests" / "data" / "hrl-calibration"
SIM = (REPO / "rigs" / "sim.yaml").read_text()


def test_missing_block_is_appended_and_the_rest_kept_byte_for_byte() -> None:
    new = updated_text(SIM, {"alpha_cm": 110.2, "beta_counts": 6.74}, "n=3")
    assert new.startswith(SIM)
    rig = Rig.model_validate(yaml.safe_load(new))
    assert rig.calibration is not None
    assert (rig.calibration.alpha_cm, rig.calibration.beta_counts) == (110.2, 6.74)


def test_existing_block_keeps_its_other_keys_and_surroundings() -> None:
    head, tail = SIM.split("limits:", 1)
    text = (
        head + "calibration:   # this tool\n    alpha_cm: 84.38\n    delta_c_floor_counts: -3.0\n"
        "    beta_counts: 4.681\n\n# limits follow\nlimits:" + tail
    )
    new = updated_text(text, {"alpha_cm": 100.0, "beta_counts": 5.0}, "n=3")
    again = updated_text(new, {"alpha_cm": 101.0, "beta_counts": 5.5}, "n=4")
    rig = Rig.model_validate(yaml.safe_load(again))
    assert rig.calibration is not None
    assert rig.calibration.alpha_cm == 101.0 and rig.calibration.delta_c_floor_counts == -3.0
    assert again.startswith(head + "calibration:   # this tool\n")
    assert again.endswith("\n\n# limits follow\nlimits:" + tail)
    assert again.count("fitted by trialrunner") == 1 and "n=4" in again


def test_flow_style_block_is_rewritten() -> None:
    text = SIM + "calibration: {alpha_cm: 80, range_cm: 9}\n"
    rig = Rig.model_validate(
        yaml.safe_load(updated_text(text, {"alpha_cm": 90.0, "beta_counts": 5.0}, "x"))
    )
    assert rig.calibration is not None
    assert (rig.calibration.alpha_cm, rig.calibration.range_cm) == (90.0, 9.0)


def test_invalid_result_leaves_the_file_untouched(tmp_path: Path) -> None:
    rig = tmp_path / "rig.yaml"
    rig.write_text(SIM)
    with pytest.raises(InputError, match=r"rig.yaml:[0-9]+:[0-9]+: calibration.alpha_cm"):
        write_calibration(rig, -1.0, 5.0, "bad")
    assert rig.read_text() == SIM
    assert [p.name for p in tmp_path.iterdir()] == ["rig.yaml"]  # no temporary left


def test_cli_write_rig(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    rig = tmp_path / "rig.yaml"
    rig.write_text(SIM)
    files = [str(p) for p in sorted(DATA.glob("sweep_x0.[0-3]m_*.csv"))]
    assert main(["calibrate", "fit", *files, "--json", "--write-rig", str(rig)]) == 0
    doc = json.loads(capsys.readouterr().out)
    cal = Rig.model_validate(yaml.safe_load(rig.read_text())).calibration
    assert cal is not None
    assert cal.alpha_cm == pytest.approx(doc["alpha_cm"], rel=1e-5)
    assert cal.beta_counts == pytest.approx(doc["beta_counts"], rel=1e-5)
