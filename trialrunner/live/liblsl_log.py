"""Where liblsl's own log lines go: the CLI's ``-v`` and ``--log-file``, not the screen.

liblsl (the C++ library under pylsl) logs through loguru straight to stderr, dated
INFO lines an operator cannot tell from trialrunner's. pylsl has no log callback,
but liblsl reads a ``[log]`` section from its configuration (``level``, loguru's
verbosity: -2 errors only, 0 info; ``file``: append there and keep stderr quiet).
``configure`` (called by the CLI) says what the command line asked; ``apply`` (called
before the first outlet opens) hands liblsl its lab configuration — the file liblsl
itself would load, found the same way — with that ``[log]`` section added. A lab
configuration that has a ``[log]`` section of its own is the lab's choice: left as is.
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path
from types import ModuleType

log = logging.getLogger(__name__)

ERRORS_ONLY = -2  # loguru verbosity
INFO = 0
_LOG_SECTION = re.compile(r"^\s*\[log\]\s*$", re.IGNORECASE | re.MULTILINE)

_asked: tuple[int, Path | None] | None = None  # (screen verbosity, log file); None: not asked


def configure(verbose: int, log_file: Path | None) -> None:
    """The command line's choice: errors only on screen, every line with ``-v``, and
    with ``--log-file`` every line into that file instead."""
    global _asked
    # the file gets every line, as it does trialrunner's own
    _asked = (INFO if verbose > 0 or log_file is not None else ERRORS_ONLY, log_file)


def reset() -> None:
    global _asked
    _asked = None


def lab_config() -> tuple[str, Path | None]:
    """The configuration liblsl would load, in its order: ``$LSLAPICFG``, then
    ``lsl_api.cfg`` here, ``~/lsl_api/lsl_api.cfg``, ``/etc/lsl_api/lsl_api.cfg``."""
    candidates = [os.environ.get("LSLAPICFG"), "lsl_api.cfg",
                  str(Path.home() / "lsl_api" / "lsl_api.cfg"),
                  "/etc/lsl_api/lsl_api.cfg"]  # fmt: skip
    for name in candidates:
        if not name:
            continue
        try:
            return Path(name).read_text(encoding="utf-8"), Path(name)
        except (OSError, UnicodeDecodeError):
            continue
    return "", None


def with_log_section(text: str, verbosity: int, log_file: Path | None) -> str:
    """``text`` with a ``[log]`` section saying ``verbosity`` (and ``log_file``)."""
    section = f"[log]\nlevel = {verbosity}\n"
    if log_file is not None:
        section += f"file = {Path(log_file).resolve()}\n"
    return (text.rstrip("\n") + "\n" if text.strip() else "") + section


def apply(pylsl: ModuleType) -> None:
    """Before liblsl's first use: route its log as ``configure`` asked (nothing when it
    was not asked, e.g. a library caller, or when the lab's file decides)."""
    if _asked is None:
        return
    text, path = lab_config()
    if _LOG_SECTION.search(text):
        log.debug("liblsl logs as %s says ([log] section)", path)
        return
    verbosity, log_file = _asked
    pylsl.set_config_content(with_log_section(text, verbosity, log_file))
