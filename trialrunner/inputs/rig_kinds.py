"""The kinds of rig, and which kind each mode accepts (refused with a located error).

A rig is one of four kinds, told apart by its drivers alone:

- the simulated rig: every device ``sim`` (dry runs, sweeps, the console's rehearsals);
- an emulated rig: the sim robot, the ``touchboard`` and ``ati-rdt`` drivers reading
  the byte-level emulators (``trialrunner emulate session``; where the emulators go
  is ``emulators/endpoints.py``);
- robot in the loop: a real robot, both sensors ``sim`` (a virtual participant);
- real hardware: nothing simulated.

Each ``require_*`` here is one mode's rule; every refusal names the file, line and
field and what would be right, before anything opens or is written.
"""

from __future__ import annotations

from collections.abc import Sequence

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, check_against_rig
from trialrunner.inputs.rig import Rig

__all__ = [
    "all_simulated", "is_robot_in_the_loop", "require_console_rig", "require_emulated",
    "require_robot_in_the_loop",
]  # fmt: skip


def is_robot_in_the_loop(rig: Rig) -> bool:
    """A real robot with both sensors simulated (a robot-in-the-loop rehearsal rig)."""
    return (
        rig.robot.driver != "sim" and rig.capacitive.driver == "sim"
        and rig.force_torque.driver == "sim"
    )  # fmt: skip


def all_simulated(rig: Rig) -> bool:
    """Every device is the simulator's (the simulated rig)."""
    return all(spec.driver == "sim" for spec in (rig.robot, rig.capacitive, rig.force_torque))


def _refuse(rig: LoadedRig, wrong: Sequence[tuple[tuple[str, ...], str]]) -> None:
    """An ``InputError`` locating each (field path, message) in the rig file."""
    if wrong:
        doc, file = rig.document, str(rig.path)
        raise InputError([Problem(file, *doc.locate(at), ".".join(at), msg) for at, msg in wrong])


def require_robot_in_the_loop(rig: LoadedRig) -> None:
    """The robot-in-the-loop rehearsal: a real robot, simulated sensors."""
    r = rig.rig
    wrong = []
    if r.robot.driver == "sim":
        wrong.append((("robot", "driver"),
                      "a robot-in-the-loop rehearsal drives a real robot, not 'sim'"))  # fmt: skip
    sensors = "the virtual participant's sensors are simulated: use 'sim'"
    for role in ("capacitive", "force_torque"):
        if getattr(r, role).driver != "sim":
            wrong.append(((role, "driver"), sensors))
    _refuse(rig, wrong)


def require_emulated(rig: LoadedRig) -> None:
    """The emulated rehearsal: the sim robot, the Touch Board and an ATI RDT box."""
    r = rig.rig
    wrong = []
    if r.robot.driver != "sim":
        wrong.append((("robot", "driver"), "a rehearsal drives the simulated robot: use 'sim'"))
    if r.capacitive.driver != "touchboard":
        wrong.append((("capacitive", "driver"),
                      "a rehearsal emulates the Touch Board: use 'touchboard'"))  # fmt: skip
    if r.force_torque.driver != "ati-rdt":
        wrong.append((("force_torque", "driver"),
                      "a rehearsal emulates an ATI RDT box: use 'ati-rdt'"))  # fmt: skip
    _refuse(rig, wrong)


def require_console_rig(
    loaded: LoadedProtocol, rig: LoadedRig, participant: str, *, simulated_person: bool,
    paced: bool,
) -> None:  # fmt: skip
    """The console runs a real rig, the simulated one, or a robot-in-the-loop rehearsal
    (a real robot with simulated sensors: simulated participants only, in real time);
    ``participant`` as given (``--participant``), ``paced``: ``--pace`` was given."""
    problems = check_against_rig(loaded, rig)
    if problems:
        raise InputError(problems)
    path = rig.path
    if is_robot_in_the_loop(rig.rig):
        if not simulated_person:  # nobody sits next to an arm whose sensors are not real
            raise InputError(
                f"--participant {participant}: {path} is a robot-in-the-loop REHEARSAL "
                "rig (real robot, simulated sensors): it runs simulated participants "
                "(SIM01 …) only, never a registered participant"
            )
        if paced:
            raise InputError(f"--pace: {path} drives a real robot, which moves in real time")
    elif rig.rig.simulated and not all_simulated(rig.rig):
        raise InputError(
            f"{path}: this rig mixes simulated and real devices; the console runs either "
            "a real rig or the fully simulated one (rehearse this one with "
            "`trialrunner emulate session`)"
        )
    if paced and not rig.rig.simulated:
        raise InputError(f"--pace only applies to a simulated rig; {path} is real hardware")
    if simulated_person and not rig.rig.simulated:
        raise InputError(
            f"--participant {participant}: simulated participants run only on a "
            f"simulated rig, and {path} is real hardware"
        )
