"""The participant registry: one ``<ID>.yaml`` per pseudonymous participant.

Rules beyond the model: the file name is the ID, IDs follow the registry's pattern
(default ``P`` + digits), ``SIM…`` IDs are reserved for simulated participants, each
enrollment number belongs to one participant, and nothing but entries and the
README lives in the folder (a stray spreadsheet may be the pseudonym key).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.files import parse_file, read_text
from trialrunner.inputs.participant import (
    DEFAULT_ID_PATTERN,
    SIM_ID_PATTERN,
    Participant,
    simulated_participant,
)
from trialrunner.inputs.protocol.validate import PATTERNS
from trialrunner.inputs.yamlio import FieldPath, YamlDocument, format_path

NO_IDENTIFYING_DATA = (
    "the registry holds no identifying data (names, e-mails, birth dates, notes are not "
    "accepted; the key linking pseudonyms to people is kept outside this tool)"
)


def _participant(path: Path, id_pattern: str) -> tuple[Participant, YamlDocument]:
    participant, doc = parse_file(Participant, read_text(path), str(path), NO_IDENTIFYING_DATA)
    problems: list[Problem] = []

    def problem(at: FieldPath, message: str) -> None:
        problems.append(Problem(str(path), *doc.locate(at), format_path(at), message))

    if re.fullmatch(SIM_ID_PATTERN, participant.id):
        problem(("id",), f"{participant.id} is reserved for simulated participants")
    elif not re.fullmatch(id_pattern, participant.id):
        problem(
            ("id",),
            f"{participant.id!r} does not follow the registry's pattern: "
            f"{PATTERNS.get(id_pattern, id_pattern)}",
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
        if not p.name.startswith(".") and p.name not in REGISTRY_DOCS:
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
        if path.suffix != ".yaml" or not path.is_file():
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


def registry_entry(pid: str, directory: Path) -> Participant:
    """Participant ``pid`` of the registry ``directory`` (a live session's participant)."""
    registry = load_registry(directory)
    if pid not in registry:
        known = ", ".join(sorted(registry)) or "none"
        raise InputError(
            f"--participant {pid}: not in the registry {directory} (registered: {known})"
        )
    return registry[pid]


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
