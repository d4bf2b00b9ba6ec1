"""The plugin path end to end: a separate distribution (tests/plugin_dist) registers a
robot adapter through the ``trialrunner.devices`` entry point; pip installs it into
a temporary folder (never into the shared environment); ``trialrunner devices`` lists
it and a rig drives it through ``robot check`` and a ``robot jog`` through the gate."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.robots.conftest import REPO
from trialrunner.cli import main
from trialrunner.devices.registry import available
from trialrunner.modes import bringup

DIST = REPO / "tests" / "plugin_dist"
RIG = """\
format: trialrunner.rig/1
id: demo-arm
description: a lab's own arm, from a plugin
simulated: true
robot: {driver: demo-arm, params: {home: [0.5, -0.4, 1.0]}}
capacitive: {driver: sim, params: {rate_hz: 100}}
force_torque: {driver: sim, params: {rate_hz: 100}}
"""


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    target = tmp_path_factory.mktemp("site")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "--no-index", "--quiet",
         "--disable-pip-version-check", "--target", str(target), str(DIST)],
        check=True, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert (target / "trialrunner_demo_arm" / "__init__.py").exists()
    return target


def test_the_plugin_is_listed_by_trialrunner_devices(plugin_site: Path) -> None:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(plugin_site), str(REPO)]))
    done = subprocess.run(
        [sys.executable, "-m", "trialrunner", "devices", "--json", "--can-interface", "virtual"],
        env=env, capture_output=True, text=True, timeout=60, cwd=REPO,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    robots = json.loads(done.stdout)["backends"]["robot"]
    assert robots["demo-arm"] == "trialrunner_demo_arm:DemoArm"
    assert "rosbridge" in robots and "sim" in robots
    # and without the folder on the path it is gone: nothing leaked into the environment
    assert "demo-arm" not in available("robot")


def test_a_rig_drives_the_plugin_robot(
    plugin_site: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    monkeypatch.syspath_prepend(str(plugin_site))  # entry points are found on sys.path
    monkeypatch.setattr(bringup, "CHECK_S", 0.2)
    rig = tmp_path / "demo.yaml"
    rig.write_text(RIG)
    assert main(["robot", "check", "--rig", str(rig), "--json"]) == 0
    pose = json.loads(capsys.readouterr().out)["pose"]
    assert (pose["x"], pose["y"], pose["z"]) == (0.5, -0.4, 1.0)  # the rig's params reached it
    assert main(["robot", "jog", "--rig", str(rig), "--dz-cm", "1", "--yes", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["end_z"] == pytest.approx(1.01)
    rig.write_text(RIG.replace("home:", "hom:"))  # a typo in the plugin's params
    assert main(["robot", "check", "--rig", str(rig)]) == 2
    err = capsys.readouterr().err
    assert "demo.yaml:5" in err and "robot.params.hom" in err
