"""User-facing input errors: every problem names its file, line, column and field.

A user's mistake is reported as ``FILE:LINE:COL: <field path>: <message>`` lines on
stderr with exit code 2 and no traceback; nothing is written.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Problem:
    file: str
    line: int  # 1-based; 0 when unknown
    col: int  # 1-based; 0 when unknown
    path: str  # dotted field path, e.g. blocks[1].start_heights_cm[0]; "" for the file
    message: str

    def __str__(self) -> str:
        # A problem with the file as a whole (missing, unreadable) has no position, and
        # one with an argument rather than a file has no file.
        where = f"{self.file}:{self.line}:{self.col}" if self.line else self.file
        parts = [p for p in (where, self.path, self.message) if p]
        return ": ".join(parts)


class InputError(Exception):
    """One or more problems in a user's input (a file or an argument)."""

    def __init__(self, problems: list[Problem] | str) -> None:
        if isinstance(problems, str):
            problems = [Problem("", 0, 0, "", problems)]
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


class SessionError(Exception):
    """A session cannot go on safely (e.g. its files cannot be written). The robot has
    been halted; the message says what happened and how to continue (exit code 1)."""


def report_input_error(exc: InputError) -> None:
    for problem in exc.problems:
        sys.stderr.write(f"{problem}\n")
