"""What several commands do the same way: check where they write, print summaries,
and end quietly when the reader of their output goes away.

Every command that writes checks its output path first (before any device opens or
any session starts), so an unwritable ``--out`` is one line naming the path and the
reason with exit code 2, never a traceback halfway through a session.
"""

from __future__ import annotations

import errno
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from rich.console import Console

from trialrunner.errors import InputError, Problem

EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE: what `cat` reports when `head` stops reading


def new_run_dir(kind: str) -> Path:
    """The next free ``runs/<kind>-NNN`` folder: the default ``--out`` of a run."""
    root = Path("runs")
    n = 1
    while (root / f"{kind}-{n:03d}").exists():
        n += 1
    return root / f"{kind}-{n:03d}"


def _refuse(path: Path, option: str, reason: str) -> InputError:
    return InputError([Problem(str(path), 0, 0, option, reason)])


def _nearest_existing(path: Path) -> Path:
    probe = path.absolute()
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    return probe


def _probe_writable(folder: Path) -> str | None:
    """Why no file can be created in ``folder``, or None if one can.

    Actually creates (and at once discards) an unnamed file: permission bits say
    nothing when running as root, on a read-only mount or in a pseudo-filesystem.
    """
    try:
        with tempfile.TemporaryFile(dir=folder) as probe:
            probe.write(b"\0")  # a byte too: a full disk still lets a file be created
            probe.flush()
            os.fsync(probe.fileno())
            return None
    except OSError as exc:
        if exc.errno in (errno.ENOENT, errno.EACCES, errno.EPERM):
            return "no permission to create files there"
        if exc.errno == errno.EROFS:
            return "the file system is read-only"
        if exc.errno == errno.ENOSPC:
            return "the disk is full"
        return exc.strerror or str(exc)


def _why_not_a_folder(path: Path, name: str) -> str | None:
    """Why files cannot be created in folder ``path`` (made as needed), or None;
    ``name`` is how the reason refers to ``path``."""
    existing = _nearest_existing(path)
    if existing == path.absolute() and not existing.is_dir():
        return f"{name} is a file, not a folder"
    if not existing.is_dir():
        return f"{name} cannot be created: {existing} is a file, not a folder"
    why = _probe_writable(existing)
    return None if why is None else f"{name} cannot be written in {existing}: {why}"


def check_output_dir(path: Path, option: str = "--out") -> Path:
    """``path`` if the command can create files in it (making it as needed), else an
    InputError naming the path, the option and the reason. Creates nothing."""
    why = _why_not_a_folder(path, "it")
    if why is not None:
        raise _refuse(path, option, why)
    return path


def check_output_file(path: Path, option: str = "-o") -> Path:
    """``path`` if it does not exist yet and its (existing) folder can take it, else
    InputError."""
    if path.exists() or path.is_symlink():
        raise _refuse(path, option, "already exists (nothing is overwritten); pick another name")
    why = _why_not_a_folder(path.parent, f"its folder {path.parent}")
    if why is not None:
        raise _refuse(path, option, why)
    if not path.parent.is_dir():  # a file's folder is not made (unlike --out's)
        raise _refuse(path, option, f"its folder {path.parent} does not exist; create it first "
                      "or pick another path")  # fmt: skip
    return path


def absolute_input(path: Path, option: str) -> Path:
    """``path`` made absolute with its links resolved, or an InputError if they loop
    (``resolve`` raises RuntimeError for a loop before Python 3.13, OSError after)."""
    try:
        return path.resolve()
    except (RuntimeError, OSError):
        raise _refuse(path, option, "is a symlink loop (the link leads back to itself); give "
                      "the file itself") from None  # fmt: skip


def _pipe_closed(console: Console) -> None:
    """rich's hook for a closed pipe (its default exits with code 1): raise, so that
    ``guard_broken_pipe`` ends the command like any other write to a closed pipe."""
    console.quiet = True
    raise BrokenPipeError(errno.EPIPE, "the reader of the output went away")


def guard_broken_pipe(run: Callable[[], int]) -> int:
    """``run()``, but a reader that stops early (``protocol plan … | head``, ``inspect
    --json X | head``) ends the command quietly with exit code 141 instead of a
    BrokenPipeError traceback or rich's exit code 1. The one place every command's
    output goes through: plain writes raise BrokenPipeError themselves, and rich's
    consoles are told to (``Console.on_broken_pipe``, the hook rich provides)."""
    Console.on_broken_pipe = _pipe_closed  # type: ignore[method-assign,assignment]
    try:
        try:
            code = run()
        finally:  # also on SystemExit (--help): a late failure would print at exit
            sys.stdout.flush()
        return code
    except BrokenPipeError:
        # Python's advice: point stdout at devnull so the flush at exit cannot fail again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def print_summary(sessions: list[Path], *, as_json: bool) -> None:
    """The summary of ``sessions`` from their recordings: rich tables, or the
    ``summarize --json`` document on stdout."""
    from trialrunner.analysis.render import output_console
    from trialrunner.analysis.summary import render_summary, summarize_sessions

    doc = summarize_sessions(sessions)
    if as_json:
        json.dump(doc, sys.stdout, indent=2, sort_keys=True)
        sys.stdout.write("\n")
    else:
        render_summary(doc, output_console())
