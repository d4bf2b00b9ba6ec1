"""Loading the three input files — protocol, participant registry, rig — from disk.

Each loader reads UTF-8 text, parses it strictly (``yamlio``), checks the ``format``
line first (a rig given where a protocol is expected gets one clear message, not
twenty), validates against the model and raises :class:`InputError` with every
problem of the file as ``FILE:LINE:COL: field.path: message``.

``check_against_rig`` holds the rules that need both a protocol and a rig: a protocol
can never set a force limit or a speed above the rig's hard maxima.
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar, get_args

from pydantic import BaseModel

from trialrunner.devices.registry import Role, available
from trialrunner.errors import InputError, Problem
from trialrunner.participant import (
    DEFAULT_ID_PATTERN,
    PARTICIPANT_FORMAT,
    PARTICIPANT_PATTERN_HELP,
    SIM_ID_PATTERN,
    Participant,
    simulated_participant,
)
from trialrunner.protocol.model import FORMAT, ControllerSpec, Protocol, TrialBlock, merge
from trialrunner.protocol.plan import canonical_sha256
from trialrunner.protocol.validate import pattern_help, validate_document
from trialrunner.rig import RIG_FORMAT, Rig
from trialrunner.yamlio import FieldPath, YamlDocument, format_path, load_yaml

M = TypeVar("M", bound=BaseModel)

KNOWN_FORMATS = {FORMAT: "protocol", PARTICIPANT_FORMAT: "participant", RIG_FORMAT: "rig"}
NO_IDENTIFYING_DATA = (
    "the registry holds no identifying data (names, e-mails, birth dates, notes are not "
    "accepted; the key linking pseudonyms to people is kept outside this tool)"
)
pattern_help.update(PARTICIPANT_PATTERN_HELP)


@dataclass(frozen=True, slots=True)
class LoadedProtocol:
    protocol: Protocol
    text: str  # exactly as read: recordings embed it
    sha256: str  # canonical_sha256(protocol): what the plan and recordings carry
    path: Path
    document: YamlDocument = field(default_factory=lambda: YamlDocument(None), repr=False)


@dataclass(frozen=True, slots=True)
class LoadedRig:
    rig: Rig
    text: str
    path: Path
    document: YamlDocument = field(default_factory=lambda: YamlDocument(None), repr=False)


def read_text(path: Path) -> str:
    """The file's text, or an InputError that says why it cannot be read."""
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError([Problem(str(path), 0, 0, "", "no such file")]) from None
    except IsADirectoryError:
        raise InputError([Problem(str(path), 0, 0, "", "is a directory, not a file")]) from None
    except UnicodeDecodeError as exc:
        raise InputError(
            [Problem(str(path), 0, 0, "", f"not UTF-8 text (byte {exc.start})")]
        ) from None
    except OSError as exc:
        raise InputError([Problem(str(path), 0, 0, "", f"cannot read: {exc.strerror}")]) from None


def _parse(model: type[M], text: str, file: str, reason: str = "") -> tuple[M, YamlDocument]:
    doc = load_yaml(text, file)
    _check_format(doc, file, _format_of(model))
    return validate_document(model, doc, file, unknown_field_reason=reason), doc


def _format_of(model: type[BaseModel]) -> str:
    return str(get_args(model.model_fields["format"].annotation)[0])


def _check_format(doc: YamlDocument, file: str, expected: str) -> None:
    what = KNOWN_FORMATS[expected]
    if not isinstance(doc.data, dict):
        raise InputError(
            [Problem(file, 1, 1, "", f"a {what} file is a mapping of fields (key: value lines)")]
        )
    found = doc.data.get("format")
    if found == expected:
        return
    if found is None:
        line, col = 1, 1
        message = f"required field is missing: the first line of a {what} is 'format: {expected}'"
    else:
        line, col = doc.locate(("format",))
        other = KNOWN_FORMATS.get(str(found))
        message = (
            f"this is a {other} file ({found}), not a {what} ({expected})"
            if other
            else f"unknown format {found!r}; this trialrunner reads {expected}"
        )
    raise InputError([Problem(file, line, col, "format", message)])


# --- protocols ------------------------------------------------------------------------


def load_protocol(path: str | Path) -> LoadedProtocol:
    """Read and validate a protocol file."""
    path = Path(path)
    return protocol_from_text(read_text(path), path)


def protocol_from_text(text: str, path: str | Path = "<protocol>") -> LoadedProtocol:
    """Validate protocol text (e.g. the copy embedded in a recording)."""
    path = Path(path)
    protocol, doc = _parse(Protocol, text, str(path))
    return LoadedProtocol(protocol, text, canonical_sha256(protocol), path, doc)


# --- participants ---------------------------------------------------------------------


def _participant(path: Path, id_pattern: str) -> tuple[Participant, YamlDocument]:
    participant, doc = _parse(Participant, read_text(path), str(path), NO_IDENTIFYING_DATA)
    problems: list[Problem] = []

    def problem(at: FieldPath, message: str) -> None:
        problems.append(Problem(str(path), *doc.locate(at), format_path(at), message))

    if re.fullmatch(SIM_ID_PATTERN, participant.id):
        problem(("id",), f"{participant.id} is reserved for simulated participants")
    elif not re.fullmatch(id_pattern, participant.id):
        problem(
            ("id",),
            f"{participant.id!r} does not follow the registry's pattern: "
            f"{pattern_help.get(id_pattern, id_pattern)}",
        )
    if path.suffix == ".yaml" and path.stem != participant.id:
        problem(("id",), f"the file is named {path.name}; name it {participant.id}.yaml")
    if problems:
        raise InputError(problems)
    return participant, doc


def load_participant(path: str | Path, *, id_pattern: str = DEFAULT_ID_PATTERN) -> Participant:
    """Read and validate one registry entry (``<ID>.yaml``)."""
    return _participant(Path(path), id_pattern)[0]


REGISTRY_DOCS = frozenset({"README.md"})


def _registry_files(directory: Path) -> Iterator[Path]:
    for p in sorted(directory.iterdir()):
        if p.is_file() and not p.name.startswith(".") and p.name not in REGISTRY_DOCS:
            yield p


def load_registry(
    directory: str | Path, *, id_pattern: str = DEFAULT_ID_PATTERN
) -> dict[str, Participant]:
    """Every participant in ``directory`` by id; all problems of all files at once."""
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError([Problem(str(directory), 0, 0, "", "no such directory")])
    problems: list[Problem] = []
    found: dict[str, Participant] = {}
    by_number: dict[int, str] = {}
    for path in _registry_files(directory):
        if path.suffix == ".yml":
            problems.append(Problem(str(path), 0, 0, "", "name registry files <ID>.yaml"))
            continue
        if path.suffix != ".yaml":
            # A stray spreadsheet here may well be the pseudonym key: say so loudly.
            problems.append(
                Problem(
                    str(path),
                    0,
                    0,
                    "",
                    "not a registry file: this folder holds only <ID>.yaml entries and "
                    "README.md; keep anything else, above all the pseudonym key, outside it",
                )
            )
            continue
        try:
            participant, doc = _participant(path, id_pattern)
        except InputError as exc:
            problems += exc.problems
            continue
        if participant.id in found:
            problems.append(
                Problem(str(path), *doc.locate(("id",)), "id", f"duplicate id {participant.id}")
            )
        elif participant.number in by_number:
            problems.append(
                Problem(
                    str(path),
                    *doc.locate(("number",)),
                    "number",
                    f"enrollment number {participant.number} is already "
                    f"{by_number[participant.number]}'s; each participant has their own",
                )
            )
        else:
            found[participant.id] = participant
            by_number[participant.number] = participant.id
    if problems:
        raise InputError(problems)
    return found


def resolve_participant(pid: str, registry: str | Path) -> Participant:
    """The participant to plan for: a simulated one (SIM01 …) or a registry entry."""
    if re.fullmatch(SIM_ID_PATTERN, pid):
        return simulated_participant(pid)
    entries = load_registry(registry)
    if pid not in entries:
        known = ", ".join(sorted(entries)) or "none"
        raise InputError(
            [
                Problem(
                    "--participant",
                    0,
                    0,
                    "",
                    f"no participant {pid!r} in {registry} (registered: {known}; simulated "
                    "participants are SIM01, SIM02, …)",
                )
            ]
        )
    return entries[pid]


# --- rigs -----------------------------------------------------------------------------

ROLES: tuple[Role, ...] = ("robot", "capacitive", "force_torque")


def load_rig(path: str | Path) -> LoadedRig:
    """Read and validate a rig file, including that each driver is a known backend."""
    path = Path(path)
    text = read_text(path)
    rig, doc = _parse(Rig, text, str(path))
    problems: list[Problem] = []
    for role in ROLES:
        driver = getattr(rig, role).driver
        known = available(role)
        if driver not in known:
            problems.append(
                Problem(
                    str(path),
                    *doc.locate((role, "driver")),
                    f"{role}.driver",
                    f"no {role} driver named {driver!r}; known: {', '.join(sorted(known))}",
                )
            )
    sim = [role for role in ROLES if getattr(rig, role).driver == "sim"]
    if sim and not rig.simulated:
        problems.append(
            Problem(
                str(path),
                *doc.locate(("simulated",), prefer_key=True),
                "simulated",
                f"{' and '.join(sim)} {'uses' if len(sim) == 1 else 'use'} the 'sim' driver: "
                "set simulated: true (a rig that is partly simulated is a dry-run rig)",
            )
        )
    if problems:
        raise InputError(problems)
    return LoadedRig(rig, text, path, doc)


def check_against_rig(loaded: LoadedProtocol, rig: LoadedRig) -> list[Problem]:
    """Where the protocol asks for more than the rig allows (empty when it fits)."""
    p, limits = loaded.protocol, rig.rig.limits
    problems: list[Problem] = []

    def problem(at: FieldPath, message: str) -> None:
        line, col = loaded.document.locate(at)
        if at not in loaded.document.positions:
            message += f" (the built-in default: write {format_path(at)} in the protocol)"
        problems.append(Problem(str(loaded.path), line, col, format_path(at), message))

    def force(at: FieldPath, value: float) -> None:
        if value > limits.force_limit_n:
            problem(
                at,
                f"{value:g} N is above the hard maximum of rig {rig.rig.id!r} "
                f"({limits.force_limit_n:g} N, {rig.path}); use at most that",
            )

    def speed(at: FieldPath, value: float, what: str) -> None:
        if value > limits.max_speed_cm_s:
            problem(
                at,
                f"{what} of {value:g} cm/s is above the speed limit of rig {rig.rig.id!r} "
                f"({limits.max_speed_cm_s:g} cm/s, {rig.path})",
            )

    force(("safety", "force_limit_n"), p.safety.force_limit_n)
    speed(("controller",), _arm_speed(p.controller), "the speed along the arm")
    for i, block in enumerate(p.blocks):
        here: FieldPath = ("blocks", i)
        if block.safety is not None and "force_limit_n" in block.safety.model_fields_set:
            force((*here, "safety", "force_limit_n"), block.safety.force_limit_n)
        controller = merge(p.controller, block.controller)
        if block.controller is not None:
            speed((*here, "controller"), _arm_speed(controller), "the speed along the arm")
        if isinstance(block, TrialBlock):
            for m in block.methods:
                override = p.methods[m].controller
                if override is not None:
                    speed(
                        ("methods", m, "controller"),
                        _arm_speed(merge(controller, override)),
                        f"block {block.id!r}: the speed along the arm",
                    )
        else:
            speed((*here, "speed_cm_s"), block.speed_cm_s, "the sweep speed")
    unique = {str(x): x for x in problems}
    return list(unique.values())


def _arm_speed(controller: ControllerSpec) -> float:
    """How fast the robot moves along the arm: one step per control period."""
    return controller.step_along_arm_cm * controller.rate_hz
