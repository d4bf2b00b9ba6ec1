"""What the simulator can stand in for, checked before a dry run starts.

The simulated world is one arm, a single-electrode capacitive plate and a garment
pulled along the arm (``sim/world.py``). A protocol asking for anything else — a
wiping task, a leg, a multi-electrode sensor, a declared variable the simulator
cannot model, or answers the simulator's results do not map onto — is refused with
its field's location (exit 2), instead of being simulated as a sleeve on an arm.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedProtocol
from trialrunner.inputs.protocol.model import FORMAT, TrialBlock, Variable, block_levels
from trialrunner.inputs.yamlio import FieldPath, format_path

PHYSICAL_RESULTS = ("success", "caught", "missed")  # what the simulator can tell apart


def sim_problems(loaded: LoadedProtocol) -> list[Problem]:
    p = loaded.protocol
    out: list[Problem] = []

    def refuse(at: FieldPath, message: str) -> None:
        line, col = loaded.document.locate(at)
        out.append(Problem(str(loaded.path), line, col, format_path(at), message))

    if p.capacitive_sensor.electrodes > 1:
        refuse(("capacitive_sensor", "electrodes"),
               f"the simulator has a single-electrode sensor, not {p.capacitive_sensor.electrodes}"
               " electrodes; dry runs cannot stand in for this protocol")  # fmt: skip
    # A /1 protocol cannot declare the mapping: its dry runs record the physical result
    # as they always did; a /2 protocol must map every result onto one of its answers
    # (in /2.1, of each block's own question too).
    ids = [b.id for b in p.blocks]
    for name, q, _ in p.questions() if p.format != FORMAT else []:
        unmapped = [r for r in PHYSICAL_RESULTS if q.simulated(r) is None]
        if unmapped:
            at: FieldPath = ("outcome_question",)
            if name != "outcome_question":
                at = ("blocks", ids.index(name), "outcome_question")
            refuse(at, f"the simulator's result {', '.join(unmapped)} is not one of the "
                   f"answers ({', '.join(a.outcome for a in q.answers)}); map each of success, "
                   f"caught, missed to an answer in {format_path(at)}.from_simulation")  # fmt: skip
    for i, b in enumerate(p.blocks):
        if isinstance(b, TrialBlock):
            _block(p.variables, i, b, refuse)
    return out


def sim_notes(loaded: LoadedProtocol) -> list[str]:
    """What ``protocol check`` says (a note, not an error) about a protocol the
    simulator cannot dry-run: each refusal a dry run would give, in one line."""
    problems = sim_problems(loaded)
    p = loaded.protocol
    unmapped = [r for r in PHYSICAL_RESULTS if p.outcome_question.simulated(r) is None]
    if p.format == FORMAT and unmapped:  # /1 cannot map: its dry runs use the simulator's words
        return [f"note: {loaded.path}: a dry run records the simulator's results "
                f"({', '.join(PHYSICAL_RESULTS)}), and {', '.join(unmapped)} is no answer of "
                "this protocol's, so simulated trials do not count as they would; "
                "'trialrunner protocol upgrade' it and map them in "
                "outcome_question.from_simulation"]  # fmt: skip
    if not problems:
        return []
    head = f"note: {loaded.path}: checked and plannable, but a dry run cannot simulate it:"
    return [head, *(f"  {x.line}:{x.col}: {x.path}: {x.message}" for x in problems)]


Refuse = Callable[[FieldPath, str], None]


def _block(variables: Mapping[str, Variable], i: int, b: TrialBlock, refuse: Refuse) -> None:
    here: FieldPath = ("blocks", i)
    if b.task != "dressing":
        refuse((*here, "task"), f"the simulator dresses a sleeve; it cannot simulate {b.task!r}")
    for name, at in (("limb", "leg"),):
        if at in block_levels(b, name):
            refuse(_where(b, here, name), "the simulator has an arm, not a leg")
    for name in b.factor_names():
        var = variables.get(name)
        if var is not None and var.in_simulation == "refuse":
            refuse(_where(b, here, name),
                   f"variable {name!r} is not modelled by the simulator; set its "
                   "in_simulation: ignore to dry-run every level alike")  # fmt: skip


def _where(b: TrialBlock, here: FieldPath, name: str) -> FieldPath:
    if name in b.factors:
        return (*here, "factors", name)
    if b.conditions_file is not None:
        return (*here, "conditions_file")
    for j, row in enumerate(b.conditions):
        if name in row:
            return (*here, "conditions", j, name)
    return here


def require_simulable(loaded: LoadedProtocol) -> None:
    problems = sim_problems(loaded)
    if problems:
        raise InputError(problems)
