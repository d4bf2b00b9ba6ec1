"""``trialrunner sweep``: run a protocol over parameter axes for simulated participants."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Any, TextIO

from trialrunner.cli.output import check_output_dir
from trialrunner.errors import InputError

EPILOG = """\
The sweep file (format trialrunner.sweep/1, docs/sweeps.md) names a protocol, the
axes (protocol fields by dotted path, simulation constants), the design (grid,
random or one_at_a_time), the participants per point, the seed and what to record. Every point ×
participant is a whole dry-run session. DIR gets table.parquet, table.csv, a figure
per axis and summary.md; rerunning the same command skips finished points.
Ctrl-C or SIGTERM cancels the sessions in flight (their points run again on a rerun)
and ends every worker process.
Exit codes: 0 done, 1 some points failed (rerun to retry), 2 bad input, 130 Ctrl-C,
143 SIGTERM.
"""


class Terminated(BaseException):
    """SIGTERM arrived: unwind like Ctrl-C (a BaseException, so no ``except Exception``
    in a session running in this process swallows it), ending the workers too."""


_TERM = threading.Event()  # SIGTERM arrived (its exception may have been swallowed)


def _terminated(signum: int, frame: object) -> None:
    _TERM.set()
    raise Terminated


def _checked(progress: Any) -> Any:
    """The progress callback, which also ends the sweep if SIGTERM came: the signal's
    exception is raised wherever the main thread is, and where that is a finalizer
    (``__del__``, at garbage collection) Python ignores it and the sweep went on."""

    def report(p: Any) -> None:
        if _TERM.is_set():
            raise Terminated
        progress(p)

    return report


def register(sub: Any) -> None:
    p = sub.add_parser(
        "sweep",
        help="run a protocol over parameter axes for simulated participants (table + figures)",
        description="Run every point of a sweep (protocol fields and simulation constants\n"
        "as a grid, random samples or one at a time) for simulated participants, on\n"
        "local processes or Ray, and write one tidy table, a figure per axis and a summary.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("sweep", type=Path, nargs="?", help="sweep YAML file (trialrunner.sweep/1)")
    p.add_argument("--out", type=Path, metavar="DIR", help="output folder (required to run)")
    p.add_argument(
        "--workers", type=int, metavar="K",
        help="local processes (default: one per core); with --ray local, its CPUs",
    )  # fmt: skip
    p.add_argument(
        "--ray", metavar="local|ADDRESS",
        help="run the tasks on Ray: 'local' starts a local instance, an address "
        "(e.g. ray://head:10001 or auto) joins a cluster (extra: ray)",
    )  # fmt: skip
    p.add_argument("--check", action="store_true", help="validate the sweep and list its points")
    p.add_argument("--schema", action="store_true", help="print the sweep file's JSON Schema")
    p.add_argument("--json", action="store_true", help="print the result as JSON on stdout")
    p.set_defaults(func=run)


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _duration(s: float | None) -> str:
    if s is None:
        return "–"
    s = round(s)
    return (
        f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"
    )


class _Lines:
    """Progress as plain lines (a pipe, a log file, CI)."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def __call__(self, p: Any) -> None:
        rate = f"{p.rate:.2f} points/s" if p.rate else "– points/s"
        left = _duration(p.remaining_s)
        done = f" ({p.skipped} from an earlier run)" if p.skipped else ""
        self.stream.write(f"sweep: {p.done}/{p.total} points{done} · {rate} · {left} left\n")
        self.stream.flush()


def _executor(args: argparse.Namespace, tasks_hint: int) -> Any:
    from trialrunner.sweep.executors import LocalExecutor, RayExecutor

    if args.workers is not None and args.workers < 1:
        raise InputError("--workers must be at least 1")
    workers = args.workers or _cores()
    if args.ray:
        return RayExecutor(args.ray, workers)
    return LocalExecutor(max(1, min(workers, tasks_hint)))


def run(args: argparse.Namespace) -> int:
    from trialrunner.sweep.model import json_schema, load_sweep
    from trialrunner.sweep.runner import prepare, run_sweep

    if args.schema:
        sys.stdout.write(json.dumps(json_schema(), indent=2, ensure_ascii=False) + "\n")
        return 0
    if args.sweep is None:
        raise InputError("give a sweep file: trialrunner sweep SWEEP.yaml --out DIR")
    prepared = prepare(load_sweep(args.sweep))
    if args.check:
        return _print_check(prepared, as_json=args.json)
    if args.out is None:
        raise InputError("--out DIR is required to run a sweep (or use --check)")
    check_output_dir(args.out)
    executor = _executor(args, len(prepared.points) * prepared.loaded.sweep.participants)
    progress = _progress()
    _TERM.clear()
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        outcome = run_sweep(prepared, args.out, executor, _checked(progress))
        if _TERM.is_set():  # after the last point: still a SIGTERM, not a finished sweep
            raise Terminated
    except (KeyboardInterrupt, Terminated) as exc:
        getattr(progress, "close", lambda: None)()
        cancelled = getattr(executor, "cancelled", 0)
        sys.stderr.write(
            f"sweep interrupted: {cancelled} session(s) in flight were cancelled, not "
            f"waited for; the finished points are kept in {args.out}/points/; rerun the "
            "same command to continue\n"
        )
        return 143 if isinstance(exc, Terminated) else 130
    finally:
        signal.signal(signal.SIGTERM, previous)
        getattr(progress, "close", lambda: None)()
    _print_outcome(outcome, executor.name, as_json=args.json)
    return 1 if outcome.failed else 0


def _progress() -> Any:
    if sys.stderr.isatty():
        return _Bar()
    return _Lines(sys.stderr)


class _Bar:
    """A rich progress bar on a terminal: points done, rate, time left."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

        self.bar = Progress(
            TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("points"),
            TextColumn("{task.fields[rate]}"), TextColumn("{task.fields[left]} left"),
            console=Console(stderr=True), transient=False,
        )  # fmt: skip
        self.task: Any = None

    def __call__(self, p: Any) -> None:
        rate = f"{p.rate:.2f}/s" if p.rate else "–/s"
        if self.task is None:
            self.bar.start()
            self.task = self.bar.add_task("sweep", total=p.total, rate=rate, left="–")
        self.bar.update(self.task, completed=p.done, rate=rate, left=_duration(p.remaining_s))

    def close(self) -> None:
        self.bar.stop()


def _print_check(prepared: Any, *, as_json: bool) -> int:
    s = prepared.loaded.sweep
    points = [{"point": p.index, "values": dict(p.values), "protocol_sha256": p.protocol.sha256}
              for p in prepared.points]  # fmt: skip
    sessions = len(points) * s.replicates * s.participants
    if as_json:
        doc = {"sweep": s.id, "participants": s.participants, "replicates": s.replicates,
               "points": points, "sessions": sessions}  # fmt: skip
        sys.stdout.write(json.dumps(doc, indent=2) + "\n")
        return 0
    reps = f" × {s.replicates} replicates" if s.replicates > 1 else ""
    print(f"{prepared.loaded.path}: ok, {len(points)} points{reps} × {s.participants} "
          f"participants = {sessions} sessions")  # fmt: skip
    alone = s.design == "one_at_a_time"
    for p in prepared.points:
        if alone:
            varied = ", ".join(f"{k}={v}" for k, v in p.values if k in p.varied)
            print(f"  point {p.index}: {varied or 'baseline (every axis at its default)'}")
        else:
            print(f"  point {p.index}: {p.label()}")
    return 0


def _print_outcome(outcome: Any, executor: str, *, as_json: bool) -> None:
    if as_json:
        doc = {
            "format": "trialrunner.sweep-result/1",
            "out": str(outcome.out),
            "executor": executor,
            "points": outcome.points_total,
            "finished": outcome.points_done,
            "skipped": outcome.skipped,
            "failed": {str(k): v for k, v in sorted(outcome.failed.items())},
            "rows": outcome.rows,
            "wall_s": outcome.wall_s,
            "files": [str(f) for f in outcome.files],
            "power": outcome.power,
        }
        sys.stdout.write(json.dumps(doc, indent=2) + "\n")
        return
    ran = outcome.points_done - outcome.skipped
    print(f"{outcome.points_done}/{outcome.points_total} points ({ran} run now, "
          f"{outcome.skipped} from an earlier run) on {executor} in {outcome.wall_s:.1f} s; "
          f"{outcome.rows} rows")  # fmt: skip
    for point, error in sorted(outcome.failed.items()):
        print(f"point {point} failed: {error}", file=sys.stderr)
    for r in outcome.power:
        print(f"power, point {r['point']}, {r['participants']} participants: "
              f"{r['detected']}/{r['studies']} studies detect ({100 * r['power']:.0f} %, "
              f"95 % {100 * r['power_low']:.0f}-{100 * r['power_high']:.0f} %)")  # fmt: skip
    print(f"table: {outcome.out}/table.parquet, {outcome.out}/table.csv; "
          f"summary: {outcome.out}/summary.md")  # fmt: skip
