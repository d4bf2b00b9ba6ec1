"""Progress of a long command, on stderr: a rich progress bar on a terminal, a plain
line every ``PERIOD_S`` otherwise (a log file or a pipe gets a record, not escape
codes) — on time, whether or not anything finished since — and nothing with
``quiet`` (e.g. ``--json`` output for a program)."""

from __future__ import annotations

import threading
import time
from types import TracebackType

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

PERIOD_S = 10.0


class Reporter:
    """``with Reporter("export", total) as r: ... r.update(done)``."""

    def __init__(
        self,
        what: str,
        total: int,
        unit: str,
        *,
        console: Console | None = None,
        quiet: bool = False,
        period_s: float = PERIOD_S,
    ) -> None:
        self.what, self.total, self.unit = what, total, unit
        self.console = console or Console(stderr=True)
        self.quiet = quiet
        self.period_s = period_s
        self.done = 0
        self._bar: Progress | None = None
        self._task: object = None
        self._started = self._said = 0.0
        self._stop = threading.Event()
        self._ticker: threading.Thread | None = None
        self._lock = threading.Lock()  # one line at a time from the ticker and the caller

    @property
    def terminal(self) -> bool:
        return bool(self.console.is_terminal and not self.console.is_dumb_terminal)

    def __enter__(self) -> Reporter:
        self._started = self._said = time.monotonic()
        if self.quiet:
            return self
        if self.terminal:
            columns = (TextColumn(self.what), BarColumn(), MofNCompleteColumn(),
                       TextColumn(self.unit), TimeElapsedColumn())  # fmt: skip
            self._bar = Progress(*columns, console=self.console, transient=True)
            self._bar.start()
            self._task = self._bar.add_task(self.what, total=self.total)
        else:
            of = f"0 of {self.total} " if self.total else "0 "
            self._print(f"{self.what}: {of}{self.unit} ...")
            if self.period_s > 0:  # a line on time even while nothing finishes
                self._ticker = threading.Thread(target=self._tick, name="progress", daemon=True)
                self._ticker.start()
        return self

    def update(self, done: int, total: int | None = None) -> None:
        """``done`` of ``total`` (which may grow, e.g. attempts repeated) so far."""
        self.done = done
        learned = total is not None and total > 0 and self.total == 0  # "0 …" said first
        if total is not None:
            self.total = total
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(self._task, completed=done, total=self.total)  # type: ignore[arg-type]
            return
        if learned:  # the total is known now: say it at once
            self._print(self._line(time.monotonic()))
        else:
            self._print_if_due()

    def update_of(self, done: int, total: int) -> None:
        """``update`` as a ``(done, total)`` callback, for library functions."""
        self.update(done, total)

    def _tick(self) -> None:
        while not self._stop.wait(self.period_s / 4):
            self._print_if_due()

    def _print_if_due(self) -> None:
        now = time.monotonic()
        if now - self._said >= self.period_s:
            self._print(self._line(now))

    def _print(self, line: str) -> None:
        with self._lock:
            self._said = time.monotonic()
            self.console.print(line, highlight=False, markup=False)

    def _line(self, now: float) -> str:
        took = now - self._started
        if not self.total:
            return f"{self.what}: {self.done} {self.unit}, {took:.0f} s"
        pct = 100 * self.done / self.total
        return f"{self.what}: {self.done} of {self.total} {self.unit} ({pct:.0f} %), {took:.0f} s"

    def __exit__(
        self,
        kind: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join()
        if self._bar is not None:
            self._bar.stop()
        if not self.quiet and kind is None and self._bar is None:
            self._print(self._line(time.monotonic()) + " — done")
