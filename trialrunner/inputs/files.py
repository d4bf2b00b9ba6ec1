"""Reading an input file: UTF-8 text, strict YAML, the ``format`` line, the model.

Shared by every loader of a file a person writes: protocol, rig, participant
(``parse_file``), campaign and sweep files (``load_file``). The ``format`` line is
checked before anything else, so a rig given where a protocol is expected gets one
clear message instead of twenty unknown fields. Every problem is an ``InputError``
located at its file, line and field (the CLI's exit 2).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Generic, TypeVar, get_args

from pydantic import BaseModel

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.participant import PARTICIPANT_FORMAT
from trialrunner.inputs.protocol.model import FORMAT, FORMAT_2, FORMAT_21
from trialrunner.inputs.protocol.validate import validate_document
from trialrunner.inputs.rig import RIG_FORMAT
from trialrunner.inputs.yamlio import YamlDocument, load_yaml, read_input_text

M = TypeVar("M", bound=BaseModel)

KNOWN_FORMATS = {
    FORMAT: "protocol",
    FORMAT_2: "protocol",
    FORMAT_21: "protocol",
    PARTICIPANT_FORMAT: "participant",
    RIG_FORMAT: "rig",
}


def read_text(path: Path) -> str:
    """The file's text, or an InputError that says why it cannot be read (bounded:
    only a regular file, only so big; see ``yamlio.read_input_text``)."""
    return read_input_text(path)


@dataclass(frozen=True, slots=True)
class LoadedFile(Generic[M]):
    """A validated input file: its model, the document (for later located checks)
    and the text exactly as read."""

    model: M
    document: YamlDocument
    text: str


def load_file(model: type[M], path: Path, what: str) -> LoadedFile[M]:
    """Read ``path`` (bounded), parse it as strict YAML, check its ``format`` line and
    validate it as ``model`` (a ``what`` file: "campaign", "sweep" in messages)."""
    text = read_text(path)
    parsed, doc = parse_file(model, text, str(path), what=what)
    return LoadedFile(parsed, doc, text)


def parse_file(
    model: type[M], text: str, file: str, reason: str = "", *, what: str | None = None
) -> tuple[M, YamlDocument]:
    """The validated model and the document it came from (for later located checks).

    ``reason`` is added to every unknown-field message (why the format is closed);
    ``what`` names the kind of file in messages (default: by its format).
    """
    doc = load_document(model, text, file, what=what)
    return validate_document(model, doc, file, unknown_field_reason=reason), doc


def load_document(
    model: type[BaseModel], text: str, file: str, *, what: str | None = None
) -> YamlDocument:
    """The parsed document, its ``format`` line checked (not yet validated)."""
    doc = load_yaml(text, file)
    _check_format(doc, file, _formats_of(model), what)
    return doc


def _formats_of(model: type[BaseModel]) -> tuple[str, ...]:
    return tuple(str(a) for a in get_args(model.model_fields["format"].annotation))


def _check_format(
    doc: YamlDocument, file: str, formats: tuple[str, ...], what: str | None = None
) -> None:
    expected = formats[-1]  # the newest this trialrunner writes
    what = what or KNOWN_FORMATS[expected]
    if not isinstance(doc.data, dict):
        raise InputError(
            [Problem(file, 1, 1, "", f"a {what} file is a mapping of fields (key: value lines)")]
        )
    found = doc.data.get("format")
    if found in formats:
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
            else f"unknown format {found!r}; this trialrunner reads {', '.join(formats)}"
        )
    raise InputError([Problem(file, line, col, "format", message)])
