"""Trial parameters a block may vary, and conditions tables (format ``/2``).

A block crosses named factors (``factors: {speed_cm_s: [5, 10]}``) or lists
conditions rows, written inline or read from a CSV/TSV file the way PsychoPy loops
read a conditions file: one column per factor, one row per condition. A factor is
either a trial parameter below (it changes what the robot does) or a variable the
protocol declares under ``variables`` (recorded with every trial, e.g. the
participant's elbow posture, which the operator instructs).
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import PurePosixPath
from typing import Annotated, Any, Literal

from pydantic import BeforeValidator

from trialrunner.errors import TrialrunnerError

Level = float | str


def _no_boolean(value: Any) -> Any:
    # A boolean would pass as 1.0 or be refused twice (as a number and as a name).
    if isinstance(value, bool):
        raise ValueError(f"expected a number or a name, not {str(value).lower()} (a boolean)")
    return value


# A level, cell or fixed value as a model field: a number or a name, never a boolean.
LevelValue = Annotated[float | str, BeforeValidator(_no_boolean)]

NAMED = "name"  # a key of one of the protocol's tables


@dataclass(frozen=True, slots=True)
class Parameter:
    """One trial parameter: its kind, bounds and what it means (for messages and docs)."""

    kind: Literal["number", "name", "choice"]
    description: str
    low: float | None = None  # inclusive bounds for numbers
    high: float | None = None
    choices: tuple[str, ...] = ()
    table: str = ""  # for names: the protocol table the value is a key of

    def check(self, value: object) -> str | None:
        """What is wrong with ``value`` for this parameter (None when it fits)."""
        if self.kind == "number":
            if isinstance(value, str) and _number_text(value):
                return f"must be a number, not the text {value!r}: write it without quotes"
            if isinstance(value, bool) or not isinstance(value, int | float):
                return f"must be a number ({self.description})"
            assert self.low is not None and self.high is not None
            if not self.low <= float(value) <= self.high:
                return f"{value:g} is outside {self.low:g} … {self.high:g} ({self.description})"
            return None
        if not isinstance(value, str):
            return f"must be a name, not {value!r} ({self.description})"
        if self.kind == "choice" and value not in self.choices:
            return f"{value!r} is not one of: {', '.join(self.choices)}"
        return None


PARAMETERS: dict[str, Parameter] = {
    "method": Parameter("name", "a key of `methods`", table="methods"),
    "start_height_cm": Parameter(
        "number",
        "start height of the plate in cm, measured up from the top of the fist "
        "(0 = level with it, negative = below it)",
        -30.0,
        100.0,
    ),
    "lateral_offset_cm": Parameter(
        "number",
        "start offset sideways from the limb's midline in cm (robot y, + to the robot's left)",
        -30.0,
        30.0,
    ),
    "pull_end_cm": Parameter(
        "number",
        "where the pull ends, in cm along the limb from the fist (default: the whole limb)",
        1.0,
        150.0,
    ),
    "speed_cm_s": Parameter(
        "number", "speed along the limb in cm/s (sets the step per control period)", 0.1, 50.0
    ),
    "d_desired_cm": Parameter("number", "distance kept between plate and limb in cm", 0.1, 50.0),
    "kp": Parameter("number", "proportional gain of the PD law (per step)", 0.0, 5.0),
    "kd": Parameter("number", "derivative gain of the PD law (per step)", 0.0, 5.0),
    "garment": Parameter("name", "a key of `garments`", table="garments"),
    "clothing": Parameter("name", "a key of `clothing`", table="clothing"),
    "motion": Parameter("name", "a key of `motions`", table="motions"),
    "limb": Parameter("choice", "the limb the robot works along", choices=("arm", "leg")),
    "side": Parameter("choice", "which side's limb", choices=("right", "left")),
}
UNITS = ("_cm_s", "_cm", "_s", "_hz", "_n")  # longest first: _cm_s is not _s


def unit_of(name: str) -> str:
    """The unit a field or parameter name carries in its suffix ("" for none)."""
    return next((u[1:] for u in UNITS if name.endswith(u)), "")


# Parameters the controller takes, with the controller field each one sets.
CONTROLLER_PARAMETERS = {"d_desired_cm": "d_desired_cm", "kp": "kp", "kd": "kd"}
MAX_CONDITIONS = 1000
CONDITIONS_SUFFIXES = {".csv": ",", ".tsv": "\t"}


class TableError(TrialrunnerError, ValueError):
    """A conditions table that cannot be read: line (1-based, 0 = whole file) and why."""

    def __init__(self, line: int, column: str, message: str) -> None:
        self.line, self.column = line, column
        super().__init__(message)


def safe_relative(name: str) -> str | None:
    """Why a conditions file name is refused (None when it is a plain relative path).

    The file is copied into every session folder next to the protocol, so it must
    stay inside the protocol's folder."""
    p = PurePosixPath(name)
    if p.is_absolute() or ".." in p.parts or "\\" in name:
        return "must be a path relative to the protocol's folder, without '..'"
    if p.suffix.lower() not in CONDITIONS_SUFFIXES:
        return f"must end in .csv or .tsv, not {p.suffix or 'nothing'!r}"
    return None


def parse_conditions(text: str, name: str) -> list[tuple[int, dict[str, Level]]]:
    """(line, row) of a CSV (``,``) or TSV (tab) conditions table; numbers become floats.

    The first row names the factors; blank lines are skipped; a cell that parses as
    a number is one (PsychoPy does the same)."""
    delimiter = CONDITIONS_SUFFIXES[PurePosixPath(name).suffix.lower()]
    text = text.removeprefix("\ufeff")  # Excel's "CSV UTF-8" starts with a byte-order mark
    reader = csv.reader(io.StringIO(text), delimiter=delimiter)
    rows = [(i, r) for i, r in enumerate(reader, start=1) if any(c.strip() for c in r)]
    if not rows:
        raise TableError(0, "", "the table is empty: its first row names the factors")
    header_line, header = rows[0]
    names = [h.strip() for h in header]
    for col, h in enumerate(names, start=1):
        if not h:
            raise TableError(header_line, "", f"column {col} has no name in the first row")
        if h in names[: col - 1]:
            raise TableError(header_line, h, f"column {h!r} is named twice")
    if len(rows) - 1 > MAX_CONDITIONS:
        raise TableError(0, "", f"more than {MAX_CONDITIONS} conditions")
    out: list[tuple[int, dict[str, Level]]] = []
    for line, row in rows[1:]:
        if len(row) != len(names):
            raise TableError(line, "", f"{len(row)} cells where the first row names {len(names)}")
        out.append((line, {n: _cell(c.strip()) for n, c in zip(names, row, strict=True)}))
    if not out:
        raise TableError(0, "", "the table has a header row but no conditions")
    return out


def _number_text(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def cell_columns(text: str, name: str, line: int) -> list[int]:
    """1-based character columns where each cell of ``line`` starts (1s when quoted)."""
    delimiter = CONDITIONS_SUFFIXES[PurePosixPath(name).suffix.lower()]
    lines = text.removeprefix("\ufeff").splitlines()
    raw = lines[line - 1] if 0 < line <= len(lines) else ""
    if '"' in raw:
        return []
    out, col = [], 1
    for cell in raw.split(delimiter):
        out.append(col + len(cell) - len(cell.lstrip()))
        col += len(cell) + 1
    return out


def _cell(text: str) -> Level:
    try:
        value = float(text)
    except ValueError:
        return text
    return value if value == value and abs(value) != float("inf") else text
