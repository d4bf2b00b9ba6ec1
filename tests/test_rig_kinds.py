"""The kinds of rig and which one each mode accepts (``inputs/rig_kinds.py``), on the
shipped rigs: every refusal names the rig file, the line, the field and what would be
right, before anything opens or is written."""

from __future__ import annotations

from pathlib import Path

import pytest

from trialrunner.emulators.endpoints import endpoints
from trialrunner.errors import InputError
from trialrunner.inputs.loader import LoadedRig, load_protocol, load_rig
from trialrunner.inputs.rig_kinds import (
    all_simulated,
    is_robot_in_the_loop,
    require_console_rig,
    require_emulated,
    require_robot_in_the_loop,
)

REPO = Path(__file__).resolve().parents[1]


def rig(name: str) -> LoadedRig:
    return load_rig(REPO / "rigs" / f"{name}.yaml")


def where(exc: pytest.ExceptionInfo[InputError]) -> list[tuple[str, str, str]]:
    """(file name, field, message) of every problem, each located on a line."""
    assert all(p.line > 0 for p in exc.value.problems), exc.value
    return [(Path(p.file).name, p.path, p.message) for p in exc.value.problems]


def test_each_shipped_rig_is_one_kind() -> None:
    kinds = {
        name: (all_simulated(rig(name).rig), is_robot_in_the_loop(rig(name).rig))
        for name in ("sim", "emulated", "robot-in-the-loop", "pr2-rosbridge")
    }
    assert kinds == {
        "sim": (True, False),
        "emulated": (False, False),
        "robot-in-the-loop": (False, True),
        "pr2-rosbridge": (False, False),
    }


def test_the_robot_in_the_loop_rehearsal_needs_a_real_robot_and_simulated_sensors() -> None:
    require_robot_in_the_loop(rig("robot-in-the-loop"))
    with pytest.raises(InputError) as sim:
        require_robot_in_the_loop(rig("sim"))
    robot = "a robot-in-the-loop rehearsal drives a real robot, not 'sim'"
    assert where(sim) == [("sim.yaml", "robot.driver", robot)]
    with pytest.raises(InputError) as real:
        require_robot_in_the_loop(rig("pr2-rosbridge"))
    sensors = "the virtual participant's sensors are simulated: use 'sim'"
    assert where(real) == [("pr2-rosbridge.yaml", "capacitive.driver", sensors),
                           ("pr2-rosbridge.yaml", "force_torque.driver", sensors)]  # fmt: skip


def test_the_emulated_rehearsal_needs_the_sim_robot_a_touch_board_and_an_rdt_box() -> None:
    require_emulated(rig("emulated"))
    with pytest.raises(InputError) as sim:
        require_emulated(rig("sim"))
    assert [field for _, field, _ in where(sim)] == ["capacitive.driver", "force_torque.driver"]
    with pytest.raises(InputError) as real:
        endpoints(rig("pr2-rosbridge"))  # the drivers are checked before their params
    assert where(real) == [("pr2-rosbridge.yaml", "robot.driver",
                            "a rehearsal drives the simulated robot: use 'sim'")]  # fmt: skip


def test_the_emulators_go_where_a_file_path_and_a_local_host_say(tmp_path: Path) -> None:
    text = (REPO / "rigs" / "emulated.yaml").read_text()
    text = text.replace("host: 127.0.0.1", "host: 10.0.0.7")
    text = text.replace("port: /tmp/trialrunner-touchboard", "port: socket://10.0.0.7:4000")
    path = tmp_path / "remote.yaml"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        endpoints(load_rig(path))
    assert where(exc) == [
        ("remote.yaml", "capacitive.params.port", "the emulator's pty link needs a file path"),
        ("remote.yaml", "force_torque.params.host", "the RDT emulator serves 127.0.0.1 only"),
    ]


@pytest.mark.parametrize(
    ("name", "participant", "paced", "refusal"),
    [
        ("robot-in-the-loop", "P001", False, "is a robot-in-the-loop REHEARSAL rig"),
        ("robot-in-the-loop", "SIM01", True, "drives a real robot, which moves in real time"),
        ("emulated", "SIM01", False, "this rig mixes simulated and real devices"),
        ("pr2-rosbridge", "P001", True, "--pace only applies to a simulated rig"),
        ("pr2-rosbridge", "SIM01", False, "simulated participants run only on a simulated rig"),
    ],
)
def test_the_console_runs_a_real_rig_the_simulated_one_or_a_robot_in_the_loop(
    name: str, participant: str, paced: bool, refusal: str
) -> None:
    loaded, r = load_protocol(REPO / "protocols" / "smoke.yaml"), rig(name)
    simulated_person = participant.startswith("SIM")
    with pytest.raises(InputError, match=refusal) as exc:
        require_console_rig(loaded, r, participant, simulated_person=simulated_person,
                            paced=paced)  # fmt: skip
    assert str(r.path) in str(exc.value)  # the rig, as the operator named it


@pytest.mark.parametrize(
    ("name", "participant", "paced"),
    [
        ("sim", "SIM01", True),
        ("sim", "P001", False),
        ("robot-in-the-loop", "SIM02", False),
        ("pr2-rosbridge", "P001", False),
    ],
)
def test_the_console_accepts_what_it_runs(name: str, participant: str, paced: bool) -> None:
    loaded = load_protocol(REPO / "protocols" / "smoke.yaml")
    require_console_rig(loaded, rig(name), participant,
                        simulated_person=participant.startswith("SIM"), paced=paced)  # fmt: skip
