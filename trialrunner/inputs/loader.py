"""Loading protocols and rigs, and the rules that need both.

``load_protocol`` and ``load_rig`` raise :class:`InputError` with every problem of
the file as ``FILE:LINE:COL: field.path: message``. ``check_against_rig`` holds what
needs a protocol and a rig together: a protocol can never set a force limit or a
speed above the rig's hard maxima. The participant loaders live in ``registry`` and
are re-exported here, so callers have one place to load input files from.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from trialrunner.devices.registry import Role, UnknownBackend, available, backend_class
from trialrunner.errors import InputError, Problem
from trialrunner.inputs.files import load_document, parse_file, read_text
from trialrunner.inputs.protocol.factors import (
    TableError,
    cell_columns,
    parse_conditions,
    safe_relative,
)
from trialrunner.inputs.protocol.model import (
    ControllerSpec,
    Protocol,
    SensorModelSpec,
    Step,
    TrialBlock,
    block_levels,
    merge,
)
from trialrunner.inputs.protocol.plan import canonical_sha256
from trialrunner.inputs.protocol.validate import validate_document
from trialrunner.inputs.registry import load_participant, load_registry, resolve_participant
from trialrunner.inputs.rig import Rig
from trialrunner.inputs.yamlio import FieldPath, YamlDocument, format_path

__all__ = [
    "LoadedProtocol",
    "LoadedRig",
    "check_against_rig",
    "load_participant",
    "load_protocol",
    "load_registry",
    "load_rig",
    "protocol_from_text",
    "read_text",
    "require_fits_rig",
    "resolve_participant",
]


@dataclass(frozen=True, slots=True)
class LoadedProtocol:
    protocol: Protocol
    text: str  # exactly as read: recordings embed it
    sha256: str  # canonical_sha256(protocol): what the plan and recordings carry
    path: Path
    document: YamlDocument = field(default_factory=lambda: YamlDocument(None), repr=False)
    tables: dict[str, str] = field(default_factory=dict)  # conditions files: name -> text


@dataclass(frozen=True, slots=True)
class LoadedRig:
    rig: Rig
    text: str
    path: Path
    document: YamlDocument = field(default_factory=lambda: YamlDocument(None), repr=False)


# --- protocols ------------------------------------------------------------------------


def load_protocol(path: str | Path) -> LoadedProtocol:
    """Read and validate a protocol file."""
    path = Path(path)
    return protocol_from_text(read_text(path), path)


def protocol_from_text(
    text: str, path: str | Path = "<protocol>", tables: Mapping[str, str] | None = None
) -> LoadedProtocol:
    """Validate protocol text (e.g. the copy embedded in a recording).

    A block's ``conditions_file`` is read from ``tables`` when given, else from the
    protocol's folder; its rows become the block's ``conditions``, and a problem in a
    row is reported at the table's file and line."""
    path = Path(path)
    doc = load_document(Protocol, text, str(path))
    read, lines = _read_tables(doc, path, tables)
    try:
        protocol = validate_document(Protocol, doc, str(path))
    except InputError as exc:
        raise InputError([_explain(_relocate(p, lines), doc) for p in exc.problems]) from None
    return LoadedProtocol(protocol, text, canonical_sha256(protocol), path, doc, read)


_BLOCK_PATH = re.compile(r"^blocks\[(\d+)\]")
_DUPLICATE_OF = re.compile(r"blocks\[(\d+)\](?= already has it)")
HEIGHTS_FROM = "start heights are measured up from the top of the participant's fist, in cm"


def _explain(p: Problem, doc: YamlDocument) -> Problem:
    """Name the block a problem is in by its id (as the rig check does), and say what
    start heights are measured from wherever one is wrong."""
    message = _DUPLICATE_OF.sub(lambda m: _with_line(m, doc), p.message)
    heights = "start_heights_cm" in p.path or "start_height_cm" in p.path
    if heights and "measured" not in message:
        message += f" ({HEIGHTS_FROM})"
    m = _BLOCK_PATH.match(p.path)
    block_id = doc.value(("blocks", int(m.group(1)), "id")) if m else None
    if isinstance(block_id, str) and not message.startswith("block "):
        message = f"block {block_id!r}: {message}"
    return Problem(p.file, p.line, p.col, p.path, message)


@dataclass(frozen=True, slots=True)
class _Table:
    file: str  # the table's path, as reported
    name: str  # as the protocol names it (its suffix says the delimiter)
    text: str
    lines: list[int]  # line of each row
    columns: list[str]  # the header's names

    def column(self, line: int, name: str) -> int:
        """The 1-based column where cell ``name`` starts on ``line`` (1 if unknown)."""
        starts = cell_columns(self.text, self.name, line)
        k = self.columns.index(name) if name in self.columns else -1
        return starts[k] if 0 <= k < len(starts) else 1


def _with_line(m: re.Match[str], doc: YamlDocument) -> str:
    """``blocks[3]`` with the line it starts on, so the first of two ids is found."""
    return f"{m.group(0)} (line {doc.locate(('blocks', int(m.group(1))))[0]})"


TableLines = dict[int, _Table]  # block index -> the table its rows came from


def _read_tables(
    doc: YamlDocument, path: Path, given: Mapping[str, str] | None
) -> tuple[dict[str, str], TableLines]:
    """Put each conditions file's rows into its block (in ``doc.data``)."""
    blocks = doc.data.get("blocks") if isinstance(doc.data, dict) else None
    read: dict[str, str] = {}
    lines: TableLines = {}
    problems: list[Problem] = []
    for i, block in enumerate(blocks if isinstance(blocks, list) else []):
        name = block.get("conditions_file") if isinstance(block, dict) else None
        if not isinstance(name, str) or safe_relative(name) is not None:
            continue  # the model reports a bad name at its line
        at: FieldPath = ("blocks", i, "conditions_file")
        file = path.parent / name
        if "conditions" in block:
            problems.append(Problem(str(path), *doc.locate(at), format_path(at),
                                    "write the rows inline (conditions) or in a file "
                                    "(conditions_file), not both"))  # fmt: skip
            continue
        try:
            table = given[name] if given is not None else file.read_text(encoding="utf-8")
            rows = parse_conditions(table, name)
        except KeyError:
            problems.append(Problem(str(path), *doc.locate(at), format_path(at),
                                    f"no copy of {name!r} was kept"))  # fmt: skip
            continue
        except (OSError, UnicodeDecodeError) as exc:
            why = "no such file" if isinstance(exc, FileNotFoundError) else str(exc)
            problems.append(Problem(str(path), *doc.locate(at), format_path(at),
                                    f"cannot read the conditions file {file}: {why}"))  # fmt: skip
            continue
        except TableError as exc:
            problems.append(Problem(str(file), exc.line, 1 if exc.line else 0,
                                    exc.column, str(exc)))  # fmt: skip
            continue
        read[name] = table
        block["conditions"] = [row for _, row in rows]
        header = list(rows[0][1]) if rows else []
        lines[i] = _Table(str(file), name, table, [line for line, _ in rows], header)
    if problems:
        raise InputError(problems)
    return read, lines


def _relocate(p: Problem, lines: TableLines) -> Problem:
    """A problem inside rows read from a table points at the table's line."""
    m = re.match(r"blocks\[(\d+)\]\.conditions\[(\d+)\](?:\.(\w+))?", p.path)
    if m is None or int(m.group(1)) not in lines:
        return p
    table = lines[int(m.group(1))]
    row = int(m.group(2))
    column = m.group(3) or ""
    line = table.lines[row] if row < len(table.lines) else 0
    return Problem(table.file, line, table.column(line, column) if line else 0, column or p.path,
                   p.message)  # fmt: skip


# --- rigs -----------------------------------------------------------------------------

ROLES: tuple[Role, ...] = ("robot", "capacitive", "force_torque")


def load_rig(path: str | Path) -> LoadedRig:
    """Read and validate a rig file, including that each driver is a known backend."""
    path = Path(path)
    text = read_text(path)
    rig, doc = parse_file(Rig, text, str(path))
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
        else:
            problems += _driver_params(path, doc, role, driver, getattr(rig, role).params)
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


def _driver_params(
    path: Path, doc: YamlDocument, role: str, driver: str, params: dict[str, Any]
) -> list[Problem]:
    """Validate a device's parameters with its backend's own model (``Cls.Params``)
    now, so a bad port or bitrate points at the rig's line before anything opens."""
    try:
        cls = backend_class(role, driver)  # type: ignore[arg-type]
    except UnknownBackend as exc:
        return [Problem(str(path), *doc.locate((role, "driver")), f"{role}.driver", str(exc))]
    model = getattr(cls, "Params", None)
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        return []
    try:
        model.model_validate(params)
    except ValidationError as exc:
        out = []
        for err in exc.errors():
            loc = tuple(err["loc"])
            where = (role, "params", *loc)
            field = ".".join(str(p) for p in ("params", *loc))
            out.append(Problem(str(path), *doc.locate(where), f"{role}.{field}", err["msg"]))
        return out
    return []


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

    def sensor(at: FieldPath, base: SensorModelSpec) -> None:
        merged = merge(base, rig.rig.calibration)
        for _, message in merged.pole_problems():
            problem(
                at, f"with the calibration of rig {rig.rig.id!r}: delta_c_floor_counts {message}"
            )

    # What no rig can run: the engine pulls along the limb with one distance estimate.
    if p.capacitive_sensor.electrodes > 1:
        problem(("capacitive_sensor", "electrodes"),
                f"the engine controls on one distance estimate (a single electrode), not "
                f"{p.capacitive_sensor.electrodes}; no rig can run this protocol yet")  # fmt: skip
    for i, block in enumerate(p.blocks):
        if isinstance(block, TrialBlock) and block.task != "dressing":
            problem(("blocks", i, "task"), f"the engine runs dressing pulls; {block.task!r} "
                    "has no motion in it yet, on any rig")  # fmt: skip
    force(("safety", "force_limit_n"), p.safety.force_limit_n)
    sensor(("sensor_model",), p.sensor_model)
    speed(("controller",), _arm_speed(p.controller), "the speed along the arm")
    for i, block in enumerate(p.blocks):
        here: FieldPath = ("blocks", i)
        if isinstance(block, Step):
            continue
        if block.safety is not None and "force_limit_n" in block.safety.model_fields_set:
            force((*here, "safety", "force_limit_n"), block.safety.force_limit_n)
        if block.sensor_model is not None:
            sensor((*here, "sensor_model"), merge(p.sensor_model, block.sensor_model))
        controller = merge(p.controller, block.controller)
        if block.controller is not None:
            speed((*here, "controller"), _arm_speed(controller), "the speed along the arm")
        if isinstance(block, TrialBlock):
            for level in block_levels(block, "speed_cm_s"):
                if isinstance(level, int | float):
                    at: FieldPath = (*here, "factors", "speed_cm_s")
                    if "speed_cm_s" not in block.factors:
                        at = (*here, "conditions")
                    speed(at, float(level), "the speed_cm_s factor's level")
            for m in block_levels(block, "method"):
                override = p.methods[str(m)].controller
                if override is not None:
                    speed(
                        ("methods", str(m), "controller"),
                        _arm_speed(merge(controller, override)),
                        f"block {block.id!r}: the speed along the arm",
                    )
        else:
            speed((*here, "speed_cm_s"), block.speed_cm_s, "the sweep speed")
    unique = {str(x): x for x in (_explain(x, loaded.document) for x in problems)}
    return list(unique.values())


def require_fits_rig(loaded: LoadedProtocol, rig: LoadedRig) -> None:
    """Refuse (InputError, exit 2) a protocol that asks more than the rig allows.

    A session or dry run calls this before it plans: no trial may run with a force
    limit or a speed above the rig's hard maxima.
    """
    problems = check_against_rig(loaded, rig)
    if problems:
        raise InputError(problems)


def _arm_speed(controller: ControllerSpec) -> float:
    """How fast the robot moves along the arm: one step per control period."""
    return controller.step_along_arm_cm * controller.rate_hz
