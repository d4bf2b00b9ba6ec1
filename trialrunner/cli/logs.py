"""Logging, configured once by the command line (``-v``, ``--log-file``).

Library code logs through ``logging.getLogger(__name__)`` and never configures it.
On screen (stderr): warnings and errors, plus the messages the operator must see
(logged with ``extra={"operator": True}``: a robot connected, a stopping rule that
ends a block); ``-v`` shows every info message, ``-vv`` debug as well. ``--log-file``
gets everything from debug up, with times, whatever the screen shows.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Any

from trialrunner.errors import InputError
from trialrunner.live import liblsl_log

PACKAGE = "trialrunner"
SCREEN_FORMAT = "%(levelname)s %(name)s: %(message)s"
FILE_FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


class _Screen(logging.Filter):
    """Warnings and up, and operator messages; everything from ``level`` when verbose."""

    def __init__(self, level: int) -> None:
        super().__init__()
        self.level = level

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno >= self.level:
            return True
        return record.levelno >= logging.INFO and bool(getattr(record, "operator", False))


class _Stderr(logging.StreamHandler):  # type: ignore[type-arg]
    """Whatever ``sys.stderr`` is when a record is written (it may be replaced)."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    @property
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, value: Any) -> None:
        pass


def remove() -> None:
    """Take the CLI's handlers off again (closing the log file)."""
    liblsl_log.reset()
    logger = logging.getLogger(PACKAGE)
    for old in list(logger.handlers):
        if getattr(old, "_trialrunner_cli", False):
            logger.removeHandler(old)
            old.close()
            logger.setLevel(logging.NOTSET)


def configure(verbose: int = 0, log_file: Path | None = None) -> list[logging.Handler]:
    """Install the handlers on the ``trialrunner`` logger (replacing earlier ones);
    returns them. A log file that cannot be opened is bad input (exit 2)."""
    remove()
    logger = logging.getLogger(PACKAGE)
    level = logging.WARNING if verbose <= 0 else logging.INFO if verbose == 1 else logging.DEBUG
    screen = _Stderr()
    screen.setFormatter(logging.Formatter(SCREEN_FORMAT))
    screen.addFilter(_Screen(level))
    handlers: list[logging.Handler] = [screen]
    if log_file is not None:
        try:
            file = logging.FileHandler(log_file, encoding="utf-8")
        except OSError as exc:
            raise InputError(f"--log-file {log_file}: cannot be written ({exc.strerror})") from None
        file.setFormatter(logging.Formatter(FILE_FORMAT))
        handlers.append(file)
    liblsl_log.configure(verbose, log_file)  # liblsl's own lines follow the same choice
    for handler in handlers:
        handler._trialrunner_cli = True  # type: ignore[attr-defined]
        logger.addHandler(handler)
    logger.setLevel(logging.DEBUG)  # the handlers choose what they show
    return handlers
