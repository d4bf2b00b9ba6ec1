"""``trialrunner recover FILE [-o OUT]``: rewrite a torn recording into a clean one.

The output holds the same schemas, channels, messages, metadata and attachments
as the readable part of FILE, plus a ``recovery`` metadata record, and opens with
any MCAP reader. Every damaged record (a chunk, a metadata record, an attachment,
an unchecked record when the data-section CRC fails) is left out, never rewritten
with fresh CRCs: where it was and why are printed and kept in the ``recovery``
record, and the exit code is 1 (also for a damaged summary, which OUT gets fresh
from the records). FILE itself is never modified; OUT is never overwritten; an
empty (0-byte) FILE is refused (exit code 2).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from trialrunner.cli.helptext import plain
from trialrunner.cli.output import check_output_file
from trialrunner.errors import InputError, Problem
from trialrunner.recording.reader import (
    EmptyRecordingError,
    ReaderError,
    recover,
)


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "recover",
        help="rewrite a torn MCAP recording into a clean file",
        description=plain(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "file", type=Path, metavar="FILE", help="the torn or damaged .mcap recording"
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        default=None,
        metavar="OUT",
        help="where to write (default: FILE with .recovered.mcap)",
    )
    parser.set_defaults(func=run)


def default_output(src: Path) -> Path:
    return src.with_name(f"{src.stem}.recovered.mcap")


def run(args: argparse.Namespace) -> int:
    src: Path = args.file
    dst: Path = args.output or default_output(src)
    if not src.is_file():
        why = "is not a regular file; give an MCAP file" if src.exists() else "no such file"
        raise InputError([Problem(str(src), 0, 0, "", why)])
    check_output_file(dst)
    try:
        result = recover(src, dst)  # an empty or wrong file is refused before OUT exists
    except EmptyRecordingError as exc:
        why = "empty (0 bytes): nothing was recorded in it, nothing to recover"
        raise InputError([Problem(str(src), 0, 0, "", why)]) from exc
    except ReaderError as exc:
        raise InputError([Problem(str(src), 0, 0, "", "not an MCAP file")]) from exc
    state = "torn" if result["torn"] else "complete (not torn; rewritten anyway)"
    if result["damage"]:
        state += f", DAMAGED in {len(result['damage'])} place(s), left out (OUT's summary is new)"
    sys.stdout.write(
        f"{src}: {state}\n"
        f"wrote {dst}: {result['messages']} messages, {result['metadata']} metadata records, "
        f"{result['attachments']} attachments\n"
    )
    for damage in result["damage"]:
        sys.stderr.write(f"{src}: {damage.describe()}\n")
    # The damage is listed in OUT's `recovery` record too; the exit code says data is lost.
    return 1 if result["damage"] else 0
