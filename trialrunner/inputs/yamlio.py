"""Safe, strict YAML reading for the tool's input files (protocols, participants, rigs).

Built on PyYAML's ``SafeLoader`` (no object construction from tags), with what plain
``yaml.safe_load`` lacks for files that people write by hand and trust with a study:

- a duplicate key is an error at the second key (``safe_load`` silently keeps the last);
- alias expansion is bounded: a document whose aliases would expand to more than
  ``MAX_NODES`` nodes ("billion laughs"), nests deeper than ``MAX_DEPTH`` or refers to
  itself is refused in time linear in the text, before anything is expanded;
- scalars resolve as in YAML 1.2's core schema: only ``true``/``false`` are booleans
  (``on``, ``yes``, ``no``, ``off`` stay text: the "Norway problem"), ``010`` is ten,
  ``1:30`` is text, dates are text, ``1e3`` is a number;
- merge keys (``<<``) and tags other than the core ones are refused;
- the data comes back with the line and column of every value and key, addressed by
  field path (a tuple of keys and list indices), so later validation errors can point
  at ``FILE:LINE:COL``;
- syntax errors become :class:`~trialrunner.errors.Problem` values, never tracebacks;
- :func:`read_input_text` reads only a regular file, at most ``MAX_FILE_BYTES``,
  checked before reading (``/dev/zero`` or a FIFO is refused, never read or waited
  on), and names the line and column of a byte that is not UTF-8 or of a control
  character YAML does not allow (a NUL).
"""

from __future__ import annotations

import math
import os
import re
import stat
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from trialrunner.errors import InputError, Problem

FieldPath = tuple[str | int, ...]
Mark = tuple[int, int]  # 1-based (line, column)

# Far above any real file (the paper's protocol has about 300 values and keys), far
# below what hurts.
MAX_NODES = 100_000
MAX_DEPTH = 64
MAX_TEXT_CHARS = 2_000_000
MAX_FILE_BYTES = 2_000_000  # a protocol is a few KB; a bigger "protocol" is a wrong file

_TAG = "tag:yaml.org,2002:"
NULL, BOOL, INT, FLOAT, STR = (_TAG + t for t in ("null", "bool", "int", "float", "str"))
SEQ, MAP, MERGE = _TAG + "seq", _TAG + "map", _TAG + "merge"

# YAML 1.2 core schema (https://yaml.org/spec/1.2.2/#1032-tag-resolution).
_CORE_RESOLVERS: list[tuple[str, str, str]] = [
    (NULL, r"^(?:~|null|Null|NULL|)$", "~nN"),
    (BOOL, r"^(?:true|True|TRUE|false|False|FALSE)$", "tTfF"),
    (INT, r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$", "-+0123456789"),
    (
        FLOAT,
        r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
        r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$",
        "-+0123456789.",
    ),
    (MERGE, r"^(?:<<)$", "<"),
]


class _CoreLoader(yaml.SafeLoader):
    """SafeLoader used only to compose nodes, with YAML 1.2 core-schema tag resolution.

    Its constructor is never called: ``_Builder`` turns the checked nodes into data.
    """


def _core_resolvers() -> dict[Any, list[tuple[str, re.Pattern[str]]]]:
    table: dict[Any, list[tuple[str, re.Pattern[str]]]] = {}
    for tag, pattern, first in _CORE_RESOLVERS:
        regexp = re.compile(pattern)
        for ch in [*first, ""] if tag == NULL else first:  # "" : the empty scalar is null
            table.setdefault(ch, []).append((tag, regexp))
    return table


# Replaces (does not extend) SafeLoader's YAML 1.1 table, for this subclass only.
_CoreLoader.yaml_implicit_resolvers = _core_resolvers()


@dataclass(frozen=True, slots=True)
class YamlDocument:
    """Plain data (dict, list, str, int, float, bool, None) and where each part is written."""

    data: Any
    positions: Mapping[FieldPath, Mark] = field(default_factory=dict)  # where a value starts
    key_positions: Mapping[FieldPath, Mark] = field(default_factory=dict)  # its key, if any

    def value(self, path: FieldPath) -> Any:
        """The data at ``path`` (None if there is nothing written there)."""
        node = self.data
        for part in path:
            if not isinstance(node, (dict, list)):
                return None
            try:
                node = node[part]  # type: ignore[index]
            except (KeyError, IndexError, TypeError):
                return None
        return node

    def is_collection(self, path: FieldPath) -> bool:
        return isinstance(self.value(path), (dict, list))

    def locate(self, path: FieldPath, *, prefer_key: bool = False) -> Mark:
        """The position of ``path``, or of its nearest written ancestor (1:1 at worst).

        A list or mapping is located at its key (the line that names it), a scalar at
        its value; ``prefer_key`` points at the key of a scalar too.
        """
        for n in range(len(path), -1, -1):
            p = path[:n]
            key_first = self.is_collection(p) or (prefer_key and n == len(path))
            if key_first and p in self.key_positions:
                return self.key_positions[p]
            if p in self.positions:
                return self.positions[p]
        return (1, 1)


def format_path(path: FieldPath) -> str:
    """``("blocks", 1, "start_heights_cm", 0)`` → ``blocks[1].start_heights_cm[0]``."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _where(data: bytes, offset: int) -> Mark:
    """1-based line and column (in characters) of byte ``offset``."""
    line_start = data.rfind(b"\n", 0, offset) + 1
    column = len(data[line_start:offset].decode("utf-8", errors="replace")) + 1
    return data.count(b"\n", 0, offset) + 1, column


def read_input_text(path: Path) -> str:
    """The UTF-8 text of input file ``path``, or InputError saying why it cannot be read.

    Only a regular file is read (a device, FIFO or socket is refused before it is
    opened for reading, so ``/dev/zero`` cannot fill memory and a FIFO cannot hang
    the command), and only up to ``MAX_FILE_BYTES``."""
    file = str(path)

    def refuse(message: str, mark: Mark = (0, 0)) -> InputError:
        return InputError([Problem(file, *mark, "", message)])

    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise refuse("is a directory, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise refuse("is not a regular file (a device, FIFO or socket); give a YAML file")
        if info.st_size > MAX_FILE_BYTES:
            raise refuse(f"is {info.st_size} bytes; an input file is at most {MAX_FILE_BYTES}")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)  # never waits, even if swapped
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise refuse("is not a regular file; give a YAML file")
            data = f.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise refuse("no such file") from None
    except OSError as exc:
        raise refuse(f"cannot read: {exc.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise refuse(f"is larger than {MAX_FILE_BYTES} bytes (it grew while being read)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        byte = data[exc.start]
        raise refuse(
            f"not UTF-8 text: byte 0x{byte:02x} cannot start or continue a character "
            "(save the file as UTF-8)",
            _where(data, exc.start),
        ) from None


def load_yaml(text: str, file: str) -> YamlDocument:
    """Parse one YAML document strictly; raise InputError with every problem found."""
    if len(text) > MAX_TEXT_CHARS:
        raise InputError([Problem(file, 1, 1, "", f"file is larger than {MAX_TEXT_CHARS} chars")])
    node = _compose(text, file)
    if node is None:
        raise InputError([Problem(file, 1, 1, "", "file is empty (no YAML document)")])
    _check_size(node, file)
    builder = _Builder(file)
    data = builder.build(node, ())
    if builder.problems:
        raise InputError(sorted(builder.problems, key=lambda p: (p.line, p.col)))
    return YamlDocument(data, builder.positions, builder.key_positions)


def _mark(node: Node) -> Mark:
    return (node.start_mark.line + 1, node.start_mark.column + 1)


def _compose(text: str, file: str) -> Node | None:
    try:
        loader = _CoreLoader(text)  # its reader rejects NUL and other controls at once
    except yaml.reader.ReaderError as exc:
        raise InputError([_reader_problem(exc, text, file)]) from None
    try:
        node: Node | None = loader.get_single_node()
        return node
    except yaml.reader.ReaderError as exc:
        raise InputError([_reader_problem(exc, text, file)]) from None
    except yaml.MarkedYAMLError as exc:
        raise InputError([_syntax_problem(exc, file)]) from None
    except yaml.YAMLError as exc:  # e.g. a reader error without a mark
        raise InputError([Problem(file, 1, 1, "", f"YAML error: {exc}")]) from None
    except RecursionError:
        raise InputError([Problem(file, 1, 1, "", "YAML nesting is too deep")]) from None
    finally:
        loader.dispose()


def _reader_problem(exc: yaml.reader.ReaderError, text: str, file: str) -> Problem:
    """A character YAML does not allow (NUL, other control characters), located."""
    at = min(max(exc.position, 0), len(text))
    line = text.count("\n", 0, at) + 1
    col = at - (text.rfind("\n", 0, at) + 1) + 1
    code = exc.character if isinstance(exc.character, int) else ord(str(exc.character)[:1] or " ")
    return Problem(
        file,
        line,
        col,
        "",
        f"character U+{code:04X} is not allowed in YAML (a control character); "
        'remove it or quote it as an escape such as "\\x00"',
    )


def _syntax_problem(exc: yaml.MarkedYAMLError, file: str) -> Problem:
    mark = exc.problem_mark or exc.context_mark
    line, col = (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)
    message = exc.problem or "syntax error"
    if isinstance(exc, yaml.composer.ComposerError) and "another document" in message:
        message = "a file holds one YAML document, but a second one starts here ('---')"
    elif "'\\t'" in message:
        message += " (YAML does not allow tabs for indentation; indent with spaces)"
    elif exc.context and exc.context_mark is not None and exc.context_mark is not mark:
        cm = exc.context_mark
        message += f" ({exc.context} at {cm.line + 1}:{cm.column + 1})"
    if _needs_quotes(exc, message):
        message += (
            "; a plain value that holds ': ' or starts with '?' must be quoted, "
            'e.g. label: "no: the fist caught"'
        )
    return Problem(file, line, col, "", f"YAML syntax error: {message}")


def _needs_quotes(exc: yaml.MarkedYAMLError, message: str) -> bool:
    """A scalar YAML read as a second key (': ') or a complex key ('?'): say to quote it."""
    if "mapping values are not allowed" in message or "got '?'" in message:
        return True
    mark = exc.problem_mark
    buffer = getattr(mark, "buffer", None)
    if mark is None or not isinstance(buffer, str):
        return False
    line = buffer.splitlines()[mark.line] if mark.line < len(buffer.splitlines()) else ""
    return re.search(r"(^|[:,\[{-])\s*\?\S", line) is not None


def _short_tag(tag: str) -> str:
    return "!!" + tag[len(_TAG) :] if tag.startswith(_TAG) else tag


def _children(node: Node) -> list[Node]:
    if isinstance(node, MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, SequenceNode):
        return list(node.value)
    return []


def _check_size(root: Node, file: str) -> None:
    """Refuse alias bombs, self-reference and deep nesting without expanding anything.

    Each node's expanded size is computed once (memoized by identity), so the check is
    linear in the text however many times aliases multiply it.
    """
    _check_written_size(root, file)
    size: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[Node, bool, int]] = [(root, False, 1)]
    while stack:
        node, done, depth = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in _children(node))
            if size[key] > MAX_NODES:
                raise InputError(
                    [
                        Problem(
                            file,
                            *_mark(node),
                            "",
                            f"aliases expand this document to more than {MAX_NODES} values "
                            "(an alias bomb?); write the data out or use fewer nested aliases",
                        )
                    ]
                )
            continue
        if key in size:
            continue
        if key in on_path:
            raise InputError([Problem(file, *_mark(node), "", "an alias refers to itself")])
        if depth > MAX_DEPTH:
            raise InputError(
                [Problem(file, *_mark(node), "", f"nesting is deeper than {MAX_DEPTH} levels")]
            )
        on_path.add(key)
        stack.append((node, True, depth))
        stack.extend((c, False, depth + 1) for c in _children(node))


def _check_written_size(root: Node, file: str) -> None:
    """Refuse a document that itself holds more than MAX_NODES values (no aliases
    involved: a data dump or a generated list, not an input file)."""
    seen: set[int] = set()
    stack: list[tuple[Node, Node]] = [(root, root)]  # (node, the collection holding it)
    while stack:
        node, holder = stack.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        if len(seen) > MAX_NODES:
            raise InputError(
                [
                    Problem(
                        file,
                        *_mark(holder),
                        "",
                        f"this file holds more than {MAX_NODES} values; an input file "
                        "(protocol, rig, participant) needs a few hundred: is it the right file?",
                    )
                ]
            )
        stack.extend((child, node) for child in _children(node))


class _Builder:
    """Turns a checked node tree into plain data, recording positions and problems."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.problems: list[Problem] = []
        self.positions: dict[FieldPath, Mark] = {}
        self.key_positions: dict[FieldPath, Mark] = {}

    def _problem(self, node: Node, path: FieldPath, message: str) -> None:
        self.problems.append(Problem(self.file, *_mark(node), format_path(path), message))

    def build(self, node: Node, path: FieldPath) -> Any:
        self.positions.setdefault(path, _mark(node))
        if isinstance(node, MappingNode):
            return self._mapping(node, path)
        if isinstance(node, SequenceNode):
            if node.tag != SEQ:
                self._problem(node, path, f"unsupported YAML tag {_short_tag(node.tag)}")
            return [self.build(item, (*path, i)) for i, item in enumerate(node.value)]
        assert isinstance(node, ScalarNode)
        return self._scalar(node, path)

    def _mapping(self, node: MappingNode, path: FieldPath) -> dict[str, Any]:
        if node.tag != MAP:
            self._problem(node, path, f"unsupported YAML tag {_short_tag(node.tag)}")
        out: dict[str, Any] = {}
        first_seen: dict[str, Mark] = {}
        for key_node, value_node in node.value:
            if key_node.tag == MERGE:
                self._problem(
                    key_node,
                    path,
                    "merge keys (<<) are not supported (they are not part of YAML 1.2); "
                    "write the fields out, or alias a whole value",
                )
                continue
            key = self._scalar(key_node, path) if isinstance(key_node, ScalarNode) else None
            if not isinstance(key, str):
                shown = key_node.value if isinstance(key_node, ScalarNode) else "a collection"
                self._problem(
                    key_node, path, f'keys must be text, not {shown!r}; quote it: "{shown}"'
                )
                continue
            sub = (*path, key)
            if key in first_seen:
                line, col = first_seen[key]
                self._problem(
                    key_node,
                    sub,
                    f"duplicate key {key!r} (first at line {line}, column {col}); "
                    "YAML would silently keep only one value: write it once",
                )
                continue
            first_seen[key] = _mark(key_node)
            self.key_positions[sub] = _mark(key_node)
            out[key] = self.build(value_node, sub)
        return out

    def _scalar(self, node: ScalarNode, path: FieldPath) -> Any:
        value: str = node.value
        try:
            if node.tag == STR:
                return value
            if node.tag == NULL:
                return None
            if node.tag == BOOL:
                if value.lower() not in ("true", "false"):
                    raise ValueError("a boolean is true or false")
                return value.lower() == "true"
            if node.tag == INT:
                return _to_int(value)
            if node.tag == FLOAT:
                return _to_float(value)
        except ValueError as exc:
            shown = (
                repr(value) if len(value) <= 40 else f"{value[:20]!r}… ({len(value)} characters)"
            )
            self._problem(node, path, f"cannot read {shown} as {_short_tag(node.tag)}: {exc}")
            return None
        self._problem(node, path, f"unsupported YAML tag {_short_tag(node.tag)}")
        return None


MAX_INT_DIGITS = 30  # no value in these files comes near (an int64 has 19 digits)


def _to_int(text: str) -> int:
    digits = sum(c.isalnum() for c in text)
    if digits > MAX_INT_DIGITS:  # before int(), whose own message is about Python
        raise ValueError(f"a whole number of {digits} digits; none here needs more than "
                         f"{MAX_INT_DIGITS}")  # fmt: skip
    if text.startswith(("0o", "0x")):
        return int(text[2:], 8 if text[1] == "o" else 16)
    return int(text, 10)


def _to_float(text: str) -> float:
    lowered = text.lower()
    if lowered.endswith(".inf"):
        return -math.inf if lowered.startswith("-") else math.inf
    if lowered == ".nan":
        return math.nan
    return float(text)
