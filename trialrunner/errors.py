"""trialrunner's exceptions: one root, three families (as python-can separates
``CanInitializationError`` from ``CanOperationError``).

- ``TrialrunnerError``: everything trialrunner raises on purpose; catch it to catch all.
- ``InputError``: a user's mistake in a file or an argument. Every problem names its
  file, line, column and field (``FILE:LINE:COL: <field path>: <message>`` on stderr),
  exit code 2, no traceback, nothing written.
- ``InitializationError``: something could not be set up (a device that does not
  open, a live output whose port is taken); nothing ran. ``DeviceError`` is one.
- ``OperationError``: something failed while running (a session that cannot go on,
  a recorder or journal that cannot write, a recording that cannot be read, a robot
  connection lost mid-session). ``SessionError`` is one. Exit code 1.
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


class TrialrunnerError(Exception):
    """The root of every exception trialrunner raises on purpose."""


class InitializationError(TrialrunnerError):
    """Something could not be set up (a device, an output, a folder); nothing ran."""


class OperationError(TrialrunnerError):
    """Something failed while running; the robot has been halted where one moved."""


class InputError(TrialrunnerError):
    """One or more problems in a user's input (a file or an argument)."""

    def __init__(self, problems: list[Problem] | str) -> None:
        if isinstance(problems, str):
            problems = [Problem("", 0, 0, "", problems)]
        self.problems = problems
        super().__init__("\n".join(str(p) for p in problems))


class SessionError(OperationError):
    """A session cannot go on safely (e.g. its files cannot be written). The robot has
    been halted; the message says what happened and how to continue (exit code 1)."""


def report_input_error(exc: InputError) -> None:
    for problem in exc.problems:
        sys.stderr.write(f"{problem}\n")


__all__ = [
    "InitializationError", "InputError", "OperationError", "Problem", "SessionError",
    "TrialrunnerError", "report_input_error",
]  # fmt: skip
