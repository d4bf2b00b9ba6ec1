"""Bad sweep files: FILE:LINE:COL errors, exit 2, no traceback, nothing written."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import pytest

from trialrunner.cli import main
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.sweep.design import build_points, draw
from trialrunner.sweep.model import Axis, json_schema, load_sweep

from .conftest import KP_AXIS, REPO, RIG, TINY, sweep_text, write


def _fails(tmp_path: Path, text: str, capsys: pytest.CaptureFixture[str]) -> str:
    sweep = write(tmp_path / "s.yaml", text)
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out)]) == 2
    assert not out.exists()  # nothing written
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


def test_unknown_field_is_located(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    err = _fails(tmp_path, sweep_text(KP_AXIS, extra="repeats: 3\n"), capsys)
    assert f"{tmp_path / 's.yaml'}:8:1: repeats:" in err


def test_a_bad_field_path_points_at_its_axis(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(tmp_path, sweep_text(KP_AXIS, "{protocol: controller.kpp, values: [1]}"), capsys)
    assert "s.yaml:10:5: axes[1]: protocol field controller.kpp: controller has no field" in err


def test_a_value_the_protocol_refuses_names_the_point(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(tmp_path, sweep_text("{protocol: controller.kp, values: [0.3, 7]}"), capsys)
    assert "s.yaml:9:5: axes[0]: controller.kp=7: should be less than or equal to 5 (got 7)" in err


def test_a_value_above_the_rigs_maximum_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(tmp_path, sweep_text("{protocol: safety.force_limit_n, values: [10, 40]}"), capsys)
    assert "axes[0]: safety.force_limit_n=40: 40 N is above the hard maximum of rig 'sim'" in err


def test_design_rules_are_located(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    err = _fails(tmp_path, sweep_text("{protocol: controller.kp, range: [0.1, 0.5]}",
                                      extra="design: random\n"), capsys)  # fmt: skip
    assert "s.yaml:8:9: design: random needs samples: N" in err
    err = _fails(tmp_path, sweep_text("{protocol: controller.kp, range: [0.1, 0.5]}"), capsys)
    assert "s.yaml:9:31: axes[0].range: in a grid design, a range needs steps: N" in err
    err = _fails(tmp_path, sweep_text("{protocol: controller.kp, sim: a.b, values: [1]}"), capsys)
    assert "axes[0]: give exactly one of protocol: FIELD.PATH or sim: CONSTANT" in err


def test_out_that_holds_something_else_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep = write(tmp_path / "s.yaml", sweep_text(KP_AXIS))
    other = tmp_path / "other"
    other.mkdir()
    write(other / "notes.txt", "mine")
    assert main(["sweep", str(sweep), "--out", str(other)]) == 2
    assert "is a folder that is not empty and holds no sweep" in capsys.readouterr().err
    assert [p.name for p in other.iterdir()] == ["notes.txt"]
    assert main(["sweep", str(sweep), "--out", str(other / "notes.txt")]) == 2
    assert "notes.txt: --out: it is a file, not a folder" in capsys.readouterr().err


def test_levels_grid_and_random_draws_are_deterministic() -> None:
    axis = Axis(protocol="controller.kp", range=(0.1, 0.5), steps=5)
    from trialrunner.sweep.design import levels

    assert levels(axis) == [0.1, 0.2, 0.3, 0.4, 0.5]
    log = Axis(protocol="controller.kp", range=(0.01, 1), steps=3, scale="log")
    assert levels(log) == [0.01, 0.1, 1.0]
    rnd = Axis(protocol="controller.kp", range=(0.1, 0.5))
    draws = [draw(rnd, 7, i) for i in range(1, 50)]
    assert draws == [draw(rnd, 7, i) for i in range(1, 50)]
    assert all(0.1 <= d <= 0.5 for d in draws) and len(set(draws)) == 49
    assert draws != [draw(rnd, 8, i) for i in range(1, 50)]


def test_random_design_points_validate(tmp_path: Path) -> None:
    text = sweep_text("{protocol: controller.kp, range: [0.1, 0.5]}",
                      "{protocol: blocks.tilt.motion.amplitude_cm, values: [4, 8]}",
                      extra="design: random\nsamples: 6\n")  # fmt: skip
    loaded = load_sweep(write(tmp_path / "r.yaml", text))
    points = build_points(loaded, load_protocol(TINY), load_rig(RIG))
    assert [p.index for p in points] == [1, 2, 3, 4, 5, 6]
    for p in points:
        kp, amp = (v for _, v in p.values)
        assert p.protocol.protocol.controller.kp == kp
        assert p.protocol.protocol.blocks[1].motion.amplitude_cm == amp  # type: ignore[union-attr]


def test_schema_file_is_generated_from_the_model(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "--schema"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json_schema()
    assert json.loads((REPO / "docs/sweep.schema.json").read_text()) == printed


def test_one_at_a_time_varies_each_axis_alone_from_the_defaults(tmp_path: Path) -> None:
    text = sweep_text("{sim: garment.hang_fraction, factors: [0.75, 1, 1.25]}",
                      "{protocol: blocks.tilt.motion.amplitude_cm, factors: [0.5]}",
                      extra="design: one_at_a_time\n")  # fmt: skip
    loaded = load_sweep(write(tmp_path / "o.yaml", text))
    points = build_points(loaded, load_protocol(TINY), load_rig(RIG))
    assert [(dict(p.values), p.varied) for p in points] == [
        ({"sim.garment.hang_fraction": 0.75, "blocks.tilt.motion.amplitude_cm": 10.0}, ()),
        ({"sim.garment.hang_fraction": 0.5625, "blocks.tilt.motion.amplitude_cm": 10.0},
         ("sim.garment.hang_fraction",)),
        ({"sim.garment.hang_fraction": 0.9375, "blocks.tilt.motion.amplitude_cm": 10.0},
         ("sim.garment.hang_fraction",)),
        ({"sim.garment.hang_fraction": 0.75, "blocks.tilt.motion.amplitude_cm": 5.0},
         ("blocks.tilt.motion.amplitude_cm",)),
    ]  # fmt: skip
    assert points[1].sim == (("garment.hang_fraction", 0.5625),)
    assert points[3].protocol.protocol.blocks[1].motion.amplitude_cm == 5.0  # type: ignore[union-attr]


def test_an_unknown_simulation_constant_lists_the_valid_names(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(tmp_path, sweep_text("{sim: garment.hang, values: [0.5]}"), capsys)
    assert "s.yaml:9:5: axes[0]: sim garment.hang: unknown simulation constant" in err
    assert "garment.hang_fraction" in err
    err = _fails(tmp_path, sweep_text("{sim: garment.hang_fraction, values: [7]}"), capsys)
    assert "sim garment.hang_fraction = 7: simulation constants: garment.hang_fraction" in err


def test_an_axis_every_user_overrides_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # kp of the study level, while the only capacitive method sets its own
    protocol = TINY.read_text().replace(
        "garments:",
        "methods:\n  open_loop: {law: fixed_height}\n  capacitive:\n"
        "    law: capacitive_pd\n    controller: {kp: 0.4}\ngarments:",
        1,
    )
    own = write(tmp_path / "own.yaml", protocol)
    text = sweep_text(KP_AXIS).replace(str(TINY), str(own))
    err = _fails(tmp_path, text, capsys)
    assert "s.yaml:9:5: axes[0]: controller.kp changes no planned trial at any point" in err
    # the method's own gain is the path that is used
    ok = write(
        tmp_path / "ok.yaml", text.replace("controller.kp", "methods.capacitive.controller.kp")
    )
    loaded = load_sweep(ok)
    assert len(build_points(loaded, load_protocol(own), load_rig(RIG))) == 2


def test_missing_extras_are_named(monkeypatch: pytest.MonkeyPatch) -> None:
    from trialrunner.errors import InputError
    from trialrunner.sweep.executors import RayExecutor
    from trialrunner.sweep.report import require_matplotlib
    from trialrunner.sweep.table import require_pyarrow

    for module, call, extra in (
        ("ray", lambda: RayExecutor("local", 1), ".[ray]"),
        ("pyarrow", require_pyarrow, ".[parquet]"),
        ("matplotlib", require_matplotlib, ".[figures]"),
    ):
        monkeypatch.setitem(sys.modules, module, None)  # import fails as if not installed
        with pytest.raises(InputError, match=re.escape(f"pip install -e '{extra}'")):
            call()


def test_a_refused_block_value_points_at_its_axis_among_several(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    err = _fails(tmp_path, sweep_text(KP_AXIS, "{protocol: blocks.tilt.motion.amplitude_cm, "
                                      "values: [10, 80]}"), capsys)  # fmt: skip
    assert "s.yaml:10:5: axes[1]: blocks.tilt.motion.amplitude_cm=80: should be less than" in err
