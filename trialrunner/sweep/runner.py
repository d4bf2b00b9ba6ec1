"""Running a sweep: validate everything, skip finished points, run the rest, report.

Nothing is written until every point has been validated (a bad sweep leaves no
folder behind). Tasks are point × participant; a point's result file is written
atomically the moment its last participant finishes, so an interrupted sweep
loses only the points in flight. A task that fails (a bug, a full disk) leaves
its point unfinished — reported, rerun next time — and the sweep goes on.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedRig, load_protocol, load_rig
from trialrunner.modes.sweep import Task
from trialrunner.sim.seeds import derive_seed
from trialrunner.sweep import power, report, table
from trialrunner.sweep.design import Point, build_points
from trialrunner.sweep.executors import Executor
from trialrunner.sweep.model import LoadedSweep
from trialrunner.sweep.store import SweepDir

DEFAULT_RIG = Path("rigs/sim.yaml")


@dataclass(frozen=True, slots=True)
class Progress:
    done: int  # points finished, including those of earlier runs
    total: int
    skipped: int  # finished by an earlier run
    elapsed_s: float

    @property
    def rate(self) -> float | None:
        """Points per second in this run."""
        ran = self.done - self.skipped
        return ran / self.elapsed_s if ran and self.elapsed_s > 0 else None

    @property
    def remaining_s(self) -> float | None:
        rate = self.rate
        return (self.total - self.done) / rate if rate else None


@dataclass
class Prepared:
    loaded: LoadedSweep
    rig: LoadedRig
    points: list[Point]

    @property
    def axis_columns(self) -> list[str]:
        return [a.column for a in self.loaded.sweep.axes]


@dataclass
class Outcome:
    out: Path
    points_total: int
    points_done: int
    skipped: int
    failed: dict[int, str] = field(default_factory=dict)  # point → first error
    rows: int = 0
    wall_s: float = 0.0
    files: list[Path] = field(default_factory=list)
    power: list[dict[str, Any]] = field(default_factory=list)  # the power curve, if asked


def prepare(loaded: LoadedSweep) -> Prepared:
    """Load the protocol and rig the sweep names and build every point (validated)."""
    s = loaded.sweep
    protocol = load_protocol(loaded.relative(s.protocol))
    rig = load_rig(loaded.relative(s.rig) if s.rig is not None else DEFAULT_RIG)
    real = [
        r for r in ("robot", "capacitive", "force_torque") if getattr(rig.rig, r).driver != "sim"
    ]
    if real:
        line, col = loaded.document.locate(("rig",))
        why = f"{rig.path}: a sweep runs on a simulated rig ({', '.join(real)} not 'sim')"
        raise InputError([Problem(str(loaded.path), line, col, "rig", why)])
    return Prepared(loaded, rig, build_points(loaded, protocol, rig))


def replicate_seed(seed: int, replicate: int) -> int:
    """The seed of simulated study ``replicate``: the sweep's seed for the first (so a
    sweep without replicates runs what it always ran), a derived one for the others."""
    return seed if replicate == 1 else derive_seed(seed, "replicate", replicate)


def _tasks(p: Prepared, sweep_dir: SweepDir, todo: list[Point]) -> list[Task]:
    s = p.loaded.sweep
    full = s.record == "full"
    return [
        Task(
            point.index, number, replicate_seed(s.seed, r), point.protocol.text,
            str(point.protocol.path), p.rig.text, str(p.rig.path), point.sim,
            _sessions(sweep_dir, point.index, r, s.replicates) if full else None, r,
        )
        for point in todo
        for r in range(1, s.replicates + 1)
        for number in range(1, s.participants + 1)
    ]  # fmt: skip


def _sessions(sweep_dir: SweepDir, point: int, replicate: int, replicates: int) -> str:
    folder = sweep_dir.sessions_dir(point)
    return str(folder / f"replicate-{replicate}" if replicates > 1 else folder)


def _kept(result: dict[str, Any], record: str) -> dict[str, Any]:
    attempts = result["attempts"]
    if record == "none":
        attempts = [table.slim(e) for e in attempts]
    return {"participant": result["participant"], "number": result["number"],
            "replicate": result.get("replicate", 1), "seed": result.get("seed"),
            "dropped_out_before": result.get("dropped_out_before"),
            "attempts": attempts}  # fmt: skip


def run_sweep(
    p: Prepared,
    out: Path,
    executor: Executor,
    progress: Callable[[Progress], None] | None = None,
) -> Outcome:
    table.require_pyarrow()
    report.require_matplotlib()
    if p.loaded.sweep.power is not None and p.loaded.sweep.power.test == "gee":
        power.require_statsmodels()
    started = time.perf_counter()
    sweep_dir = SweepDir.open(out, p.loaded, p.points, p.rig.text)
    finished = sweep_dir.finished()
    todo = [pt for pt in p.points if pt.index not in finished]
    for pt in todo:
        sweep_dir.clear_partial(pt.index)
    outcome = Outcome(out, len(p.points), len(finished), len(finished))
    by_index = {pt.index: pt for pt in p.points}
    waiting: dict[int, list[dict[str, Any]]] = {pt.index: [] for pt in todo}
    record = p.loaded.sweep.record

    def tick() -> None:
        if progress is not None:
            elapsed = time.perf_counter() - started
            progress(Progress(outcome.points_done, outcome.points_total, outcome.skipped, elapsed))

    tick()
    per_point = p.loaded.sweep.participants * p.loaded.sweep.replicates
    # closing(): an interrupt (Ctrl-C, SIGTERM) ends the executor's run at once, which
    # cancels the sessions in flight instead of waiting for them
    with contextlib.closing(executor.run(_tasks(p, sweep_dir, todo))) as results:
        for task, result in results:
            if isinstance(result, BaseException):
                outcome.failed.setdefault(task.point, f"{type(result).__name__}: {result}")
                continue
            if task.point in outcome.failed:
                continue
            waiting[task.point].append(_kept(result, record))
            if len(waiting[task.point]) == per_point:
                sweep_dir.write_point(by_index[task.point], waiting.pop(task.point))
                outcome.points_done += 1
                tick()
    outcome.files = write_outputs(p, sweep_dir, outcome, executor.name)
    outcome.wall_s = time.perf_counter() - started
    return outcome


def _points_of(p: Prepared, column: str) -> set[int] | None:
    """The points an axis' figure uses: all, or in a one-at-a-time design the baseline
    and the points that vary this axis alone."""
    if p.loaded.sweep.design != "one_at_a_time":
        return None
    return {pt.index for pt in p.points if set(pt.varied) <= {column}}


def write_outputs(p: Prepared, sweep_dir: SweepDir, outcome: Outcome, executor: str) -> list[Path]:
    """The table (Parquet and CSV), a figure per axis and ``summary.md``, from every
    finished point's result file."""
    cols = p.axis_columns
    docs = sweep_dir.finished().values()
    rows = table.rows(docs, cols)
    outcome.rows = len(rows)
    root = sweep_dir.root
    measures = table.measure_columns(sweep_dir.finished().values())
    names = table.columns(cols, measures)
    table.write_parquet(rows, names, root / "table.parquet")
    table.write_csv(rows, names, root / "table.csv")
    (root / "columns.md").write_text(table.dictionary_markdown(cols, measures), encoding="utf-8")
    files = [root / "table.parquet", root / "table.csv", root / "columns.md"]
    limit = p.points[0].protocol.protocol.safety.force_limit_n if p.points else None
    cells = {c: report.axis_cells(rows, c, _points_of(p, c)) for c in cols}
    if rows:
        for c in cols:
            files.append(
                report.axis_figure(cells[c], c, limit, root / "figures" / report.figure_name(c))
            )
    s = p.loaded.sweep
    header = {
        "id": s.id,
        "title": s.title,
        "facts": {
            "sweep file": f"`{p.loaded.path}`",
            "protocol": f"`{p.loaded.relative(s.protocol)}`",
            "rig": f"`{p.rig.path}`",
            "design": f"{s.design}, {len(p.points)} points × {s.replicates} replicate(s) × "
            f"{s.participants} simulated participants, seed {s.seed}",
            "finished": f"{outcome.points_done} of {outcome.points_total} points"
            + (f" ({len(outcome.failed)} failed: rerun to retry)" if outcome.failed else ""),
            "record": s.record,
            "last run on": executor,
            "table": f"`table.parquet`, `table.csv` ({len(rows)} rows)",
        },
    }
    text = report.markdown(header, rows, cols, cells)
    if s.power is not None and rows:
        text += "\n".join(_power(p, rows, root, files, outcome)) + "\n"
    (root / "summary.md").write_text(text, encoding="utf-8")
    files.append(root / "summary.md")
    return files


def _power(
    p: Prepared, rows: list[table.Row], root: Path, files: list[Path], outcome: Outcome
) -> list[str]:
    """The power analysis of a replicated sweep: every simulated study, the curve."""
    spec = p.loaded.sweep.power
    assert spec is not None
    results = power.studies(rows, spec, p.loaded.sweep.seed)
    curve = power.curve(results)
    power.write_csv(results, root / "studies.csv")
    power.write_csv(curve, root / "power.csv")
    outcome.power = [asdict(r) for r in curve]
    labels = {pt.index: pt.label() for pt in p.points}
    files += [root / "studies.csv", root / "power.csv",
              power.figure(curve, labels, spec, root / "figures" / "power.png")]  # fmt: skip
    return power.markdown(curve, labels, spec)
