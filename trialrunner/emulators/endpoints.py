"""Where an emulated rig's drivers look, so the emulators are put there.

An emulated rig (``inputs/rig_kinds.py``: the sim robot, ``touchboard``, ``ati-rdt``)
names a filesystem ``port`` for the Touch Board (the emulator's pty link goes there)
and an RDT box on 127.0.0.1 (the emulator serves that port). ``endpoints`` reads them
from the rig, refusing what cannot be emulated with a located error; ``emulators_at``
makes the two emulators there, fed by the simulated world.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.emulators.faults import Emulator
from trialrunner.emulators.touchboard import TouchBoardEmulator
from trialrunner.emulators.world import capacitance_source, wrench_source
from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedRig
from trialrunner.inputs.rig_kinds import require_emulated
from trialrunner.sim.devices import SimContext

LOCAL_HOSTS = frozenset({"127.0.0.1", "localhost"})


@dataclass(frozen=True, slots=True)
class Endpoints:
    """Where the rig's drivers will look, so the emulators are put there."""

    link: Path
    electrode: int
    touchboard_rate_hz: float
    rdt_port: int
    rdt_rate_hz: float
    counts_per_force: float
    counts_per_torque: float


def endpoints(rig: LoadedRig) -> Endpoints:
    """Read the emulator endpoints from the rig; InputError (file:line:col) if it cannot be."""
    from trialrunner.drivers.ati_rdt import AtiRdtParams
    from trialrunner.drivers.touchboard import TouchBoardParams

    require_emulated(rig)  # the drivers first: their params are read only then
    r, doc, file = rig.rig, rig.document, str(rig.path)
    problems: list[Problem] = []

    def problem(at: tuple[str, ...], msg: str) -> None:
        problems.append(Problem(file, *doc.locate(at), ".".join(at), msg))

    tb = TouchBoardParams.model_validate(r.capacitive.params)
    rdt = AtiRdtParams.model_validate(r.force_torque.params)
    if "://" in tb.port:
        problem(("capacitive", "params", "port"), "the emulator's pty link needs a file path")
    if rdt.host not in LOCAL_HOSTS:
        problem(("force_torque", "params", "host"), "the RDT emulator serves 127.0.0.1 only")
    if problems:
        raise InputError(problems)
    return Endpoints(
        link=Path(tb.port),
        electrode=tb.electrode,
        touchboard_rate_hz=tb.nominal_rate_hz,
        rdt_port=rdt.port,
        rdt_rate_hz=rdt.rate_hz,
        counts_per_force=rdt.counts_per_force,
        counts_per_torque=rdt.counts_per_torque,
    )


def emulators_at(ends: Endpoints, ctx: SimContext, seed: int) -> dict[str, Emulator]:
    """The Touch Board and RDT emulators at ``ends``, reading the world of ``ctx`` on its
    clock (not started: the session starts them before the drivers connect)."""
    clock = ctx.clock
    board = TouchBoardEmulator(
        capacitance_source(ctx, ends.touchboard_rate_hz), electrode=ends.electrode,
        rate_hz=ends.touchboard_rate_hz, link=ends.link, clock=clock.now, seed=seed,
    )  # fmt: skip
    box = AtiRdtEmulator(
        wrench_source(ctx, ends.rdt_rate_hz), port=ends.rdt_port, rate_hz=ends.rdt_rate_hz,
        counts_per_force=ends.counts_per_force, counts_per_torque=ends.counts_per_torque,
        clock=clock.now, seed=seed,
    )  # fmt: skip
    return {"touchboard": board, "ati-rdt": box}
