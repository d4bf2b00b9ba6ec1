"""``trialrunner inspect FILE.mcap|SESSION_DIR [--json]``: what a recording holds.

For a file: streams (schema, count, rate), duration, metadata, attachments,
whether it is torn (read linearly up to the last complete chunk) and every damaged
record (a chunk, a metadata record, an attachment, a message index, the summary:
where it is, why, and the time range lost; exit code 1). An empty (0-byte) file or
one that is not an MCAP is refused (exit code 2). For a session folder: the
manifest, a journal summary (attempts per trial, the attempt a crash interrupted,
whether the session ended), one line per attempt file, and whether the journal is
missing or contradicts the files (exit code 1); a damaged journal line is an error
naming its line (exit code 2).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from trialrunner.cli.helptext import plain
from trialrunner.errors import InputError, Problem
from trialrunner.recording.journal import JournalError, contradictions, read_journal, replay
from trialrunner.recording.reader import Damage, EmptyRecordingError, ReaderError, file_info
from trialrunner.recording.store import JOURNAL, MANIFEST, attempt_files

EMPTY = "empty (0 bytes): nothing was recorded in it; not an MCAP recording"
_MAX_VALUE = 100  # characters of a metadata value shown in text output


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "inspect",
        help="show what a recording or a session folder holds",
        description=plain(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "path", type=Path, metavar="FILE.mcap|SESSION_DIR", help="a recording or a session folder"
    )
    parser.add_argument("--json", action="store_true", help="print JSON instead of text")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    path: Path = args.path
    if path.is_dir():
        report = _session_report(path)
        text = _session_text(report)
    elif path.is_file():
        report = _file_report(path)
        text = _file_text(report)
    elif path.exists():
        raise _problem(path, "is not a regular file (a device, FIFO or socket); give an MCAP file")
    else:
        raise _problem(path, "no such file or session folder")
    if args.json:
        json.dump(report, sys.stdout, indent=2, sort_keys=True)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(text)
    files = report["files"] if path.is_dir() else [report]
    problems = report["journal"]["problems"] if path.is_dir() else []
    for problem in problems:
        sys.stderr.write(f"{path / JOURNAL}: {problem}\n")
    # damaged data, or a journal that cannot account for the files: not "fine"
    return 1 if problems or any(f["corrupt"] for f in files) else 0


def _problem(path: Path, message: str) -> InputError:
    return InputError([Problem(str(path), 0, 0, "", message)])


def _file_report(path: Path) -> dict[str, Any]:
    try:
        return file_info(path)
    except EmptyRecordingError as exc:
        raise _problem(path, EMPTY) from exc
    except ReaderError as exc:
        raise _problem(path, "not an MCAP file") from exc


def _session_report(path: Path) -> dict[str, Any]:
    manifest_path = path / MANIFEST
    if not manifest_path.is_file():
        raise _problem(path, f"not a session folder (no {MANIFEST})")
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
    except ValueError as exc:
        raise _problem(manifest_path, f"not valid JSON: {exc}") from exc
    journal_path = path / JOURNAL
    problems: list[str] = []
    if not journal_path.exists() and not journal_path.is_symlink():
        entries: list[dict[str, Any]] = []
        problems.append("the session's journal is missing: without it the attempts cannot be "
                        "told apart or resumed; restore journal.jsonl from a backup")  # fmt: skip
    else:
        try:
            entries = read_journal(journal_path)
        except JournalError as exc:
            raise exc.as_input_error() from exc
        problems += contradictions(path, entries)
    state = replay(entries)
    events: dict[str, int] = {}
    for entry in entries:
        events[entry["event"]] = events.get(entry["event"], 0) + 1
    in_progress = state.in_progress
    return {
        "session": str(path),
        "manifest": manifest,
        "journal": {
            "entries": len(entries),
            "events": events,
            "started": state.started,
            "ended": state.ended,
            "resumes": state.resumes,
            "problems": problems,
            "in_progress": None
            if in_progress is None
            else {"index": in_progress.index, "attempt": in_progress.attempt},
            "trials": {
                str(index): [
                    {
                        "attempt": a.attempt,
                        "outcome": a.outcome,
                        "stop_reason": a.stop_reason,
                        "file": a.file,
                    }
                    for a in attempts
                ]
                for index, attempts in sorted(state.attempts.items())
            },
        },
        "files": [_attempt_report(p) for p in _session_files(path)],
    }


def _session_files(folder: Path) -> list[Path]:
    """Every recording of a session: the attempts', then each run's between-attempts
    and measures files."""
    runs = sorted(folder.glob("session-run*.mcap"), key=_run_number)
    measures = sorted(folder.glob("measures-*.mcap"), key=_run_number)
    return [*attempt_files(folder), *runs, *measures]


def _run_number(path: Path) -> int:
    digits = "".join(c for c in path.stem.rsplit("-", 1)[-1] if c.isdigit())
    return int(digits or 0)


def _attempt_report(path: Path) -> dict[str, Any]:
    """An attempt file's report; a 0-byte one is an attempt that recorded nothing."""
    try:
        return file_info(path)
    except EmptyRecordingError:
        return {"path": str(path), "empty": True, "torn": False, "corrupt": False,
                "damage": [], "messages": 0, "duration_s": 0.0}  # fmt: skip
    except ReaderError as exc:
        raise _problem(path, "not an MCAP file") from exc


def _file_text(info: dict[str, Any]) -> str:
    lines = [f"{info['path']}"]
    status = "TORN (no footer): read up to the last complete chunk" if info["torn"] else "complete"
    if info["corrupt"]:
        status += f"; DAMAGED ({len(info['damage'])} place(s) skipped, exit code 1)"
    lines.append(f"  status     {status}")
    lines.append(f"  messages   {info['messages']}")
    lines.append(f"  duration   {info['duration_s']:.3f} s")
    if info["torn"]:
        lost = info["bytes"] - info["bytes_readable"]
        lines.append(f"  unreadable {lost} bytes at the end (the open chunk)")
    for damage in info["damage"]:
        lines.append(f"  DAMAGED    {Damage(**damage).describe()}")
    lines.append("  streams")
    width = max((len(t) for t in info["streams"]), default=0)
    for topic, stream in info["streams"].items():
        rate = _rate(stream["rate_hz"])
        lines.append(f"    {topic:<{width}}  {stream['count']:>8}  {rate:>10}  {stream['schema']}")
    lines.append("  metadata")
    for name, record in info["metadata"].items():
        lines.append(f"    {name}")
        for key, value in record.items():
            shown = value if len(value) <= _MAX_VALUE else value[:_MAX_VALUE] + "…"
            lines.append(f"      {key}: {shown}")
    lines.append("  attachments")
    for attachment in info["attachments"]:
        lines.append(
            f"    {attachment['name']} ({attachment['media_type']}, {attachment['bytes']} bytes)"
        )
    return "\n".join(lines) + "\n"


def _rate(rate_hz: float | None) -> str:
    if rate_hz is None:
        return "-"
    return f"{rate_hz:.1f} Hz" if rate_hz >= 10 else f"{rate_hz:.3g} Hz"


def _session_text(report: dict[str, Any]) -> str:
    journal = report["journal"]
    manifest = report["manifest"]
    lines = [f"session {report['session']}"]
    for key in sorted(manifest):
        value = json.dumps(manifest[key], sort_keys=True)
        shown = value if len(value) <= _MAX_VALUE else value[:_MAX_VALUE] + "…"
        lines.append(f"  {key}: {shown}")
    state = "ended" if journal["ended"] else "not ended (resume it with `trialrunner resume`)"
    lines.append(f"journal: {journal['entries']} entries, {state}, {journal['resumes']} resumes")
    for problem in journal["problems"]:
        lines.append(f"  JOURNAL PROBLEM: {problem}")
    if journal["in_progress"] is not None:
        current = journal["in_progress"]
        lines.append(f"  interrupted: trial {current['index']} attempt {current['attempt']}")
    for index, attempts in journal["trials"].items():
        shown = ", ".join(f"a{a['attempt']} {a['outcome']} ({a['stop_reason']})" for a in attempts)
        lines.append(f"  trial {int(index):>3}: {shown}")
    ended = {
        a["file"]: f"{a['outcome']} ({a['stop_reason']})"
        for attempts in journal["trials"].values()
        for a in attempts
        if a["file"]
    }
    lines.append(f"files: {len(report['files'])}")
    for info in report["files"]:
        name = Path(info["path"]).name
        torn = ("  TORN" if info["torn"] else "") + ("  DAMAGED" if info["corrupt"] else "")
        torn += "  EMPTY (0 bytes: nothing was recorded)" if info.get("empty") else ""
        how = ended.get(name) or _other_file(name)
        lines.append(
            f"  {name}  {info['messages']:>8} messages  {info['duration_s']:8.2f} s  {how}{torn}"
        )
    return "\n".join(lines) + "\n"


def _other_file(name: str) -> str:
    if name.startswith("session-run"):
        return "between attempts (this run of the session)"
    if name.startswith("measures-"):
        return "the participant's answers (this run)"
    return "in progress when the journal ends"
