"""The console's UI thread: the live view, key routing, and the session's worker thread.

The engine and session run in a worker thread. This thread owns the terminal: it
redraws at most 10 times a second, routes keys (to the prompt on screen, else to
the running-trial commands) and shows the prompts the worker posts. The halt keys
never pass through here: the key thread calls ``Engine.abort`` directly. Ctrl-C,
SIGTERM and SIGHUP (an SSH session dropping) halt the robot first, then end the
session cleanly: the attempt in progress ends as ``interrupted`` (``Engine.interrupt``:
run again on resume, as in every mode), every open prompt is cancelled, and the
journal is left resumable.
"""

from __future__ import annotations

import queue
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from types import FrameType
from typing import Any

from rich.console import Console, RenderableType
from rich.live import Live
from rich.text import Text

from trialrunner.console.flow import factors_text
from trialrunner.console.keys import Key, KeyReader, Kind, is_halt
from trialrunner.console.prompts import Bridge, Prompt, TextEntry
from trialrunner.console.session import LiveTap
from trialrunner.console.status import SessionStatus
from trialrunner.console.view import (
    Glyphs,
    Snapshot,
    flags_line,
    live_screen,
    prompt_screen,
    status_line,
)
from trialrunner.engine import Engine

FRAME_S = 0.1  # ≤ 10 Hz redraw
TRACE_S = 5.0  # the |F| sparkline's window
PULL_PHASE = "running"  # the pull along the arm (before it, the distance means nothing)
WORKER_GRACE_S = 10.0  # after an interrupt, how long the worker may take to wind down
INTERRUPT_DETAIL = "Ctrl-C: the operator interrupted the session"


@dataclass(frozen=True, slots=True)
class Labels:
    study: str
    participant: str
    session: str
    simulated: bool
    resumed: str = ""  # e.g. "RESUMED at trial 2 · 1 of 3 done before"


class LiveUI:
    def __init__(
        self,
        console: Console,
        keys: KeyReader,
        bridge: Bridge,
        status: SessionStatus,
        engine: Engine,
        tap: LiveTap,
        labels: Labels,
    ) -> None:
        self.console = console
        self.keys = keys
        self.bridge = bridge
        self.status = status
        self.engine = engine
        self.tap = tap
        self.labels = labels
        self.glyphs = Glyphs.for_encoding(console.encoding)
        self.prompt: Prompt[Any] | None = None
        self.error: BaseException | None = None
        self._interrupted_at: float | None = None
        self._screen_at = 0.0  # when the screen last changed meaning (typeahead before it)
        self._shown: tuple[object, ...] | None = None
        self._trace: deque[float] = deque(maxlen=round(TRACE_S / FRAME_S))
        self._trace_of: tuple[object, ...] | None = None
        self._pulled = False  # this attempt's pull has begun
        self._last_peak = 0.0  # the attempt's peak |F| as of the last frame
        self._resized = False  # a SIGWINCH since the last frame
        self._began = time.monotonic()  # this run of the session (the clock line)
        self._done_at_start: int | None = None  # trials done before this run

    # ---- stopping ------------------------------------------------------------------
    def interrupt(self, detail: str = INTERRUPT_DETAIL) -> None:
        """Halt first, then wind the session down (safe to call repeatedly)."""
        self.engine.interrupt(detail)
        if not self.status.interrupted:
            self.status.interrupt_reason = detail
        self.status.interrupted = True
        if self._interrupted_at is None:
            self._interrupted_at = time.monotonic()
        self.bridge.close()

    @contextmanager
    def signals(self) -> Iterator[None]:
        """Ctrl-C, SIGTERM and SIGHUP interrupt the session instead of killing it;
        SIGWINCH (the terminal was resized) makes the next frame a clean redraw."""

        def handler(signum: int, frame: FrameType | None) -> None:
            # A handler runs between two bytecodes of this thread, which may hold the
            # monitor's lock right now (an SSH drop brings SIGHUP and EOF together):
            # halting from a fresh thread cannot deadlock, and starts at once.
            detail = f"{signal.Signals(signum).name}: the session was interrupted"
            threading.Thread(target=self.interrupt, args=(detail,), daemon=True).start()

        def resized(signum: int, frame: FrameType | None) -> None:
            self._resized = True

        wanted = [signal.SIGINT, signal.SIGTERM] + (
            [signal.SIGHUP] if hasattr(signal, "SIGHUP") else []
        )
        saved = {s: signal.signal(s, handler) for s in wanted}
        if hasattr(signal, "SIGWINCH"):
            saved[signal.SIGWINCH] = signal.signal(signal.SIGWINCH, resized)
            signal.siginterrupt(signal.SIGWINCH, False)  # other threads' calls restart
        try:
            yield
        finally:
            for s, h in saved.items():
                signal.signal(s, h)

    # ---- the loop ------------------------------------------------------------------------
    def run(self, work: Callable[[], object]) -> BaseException | None:
        """Run ``work`` in the worker thread while this thread drives the terminal;
        returns the worker's exception, if it raised one."""

        def worker() -> None:
            try:
                work()
            except BaseException as exc:  # shown to the operator, after the halt
                self.engine.abort(f"internal error: {exc!r}")
                self.error = exc

        thread = threading.Thread(target=worker, name="session", daemon=True)
        with self.signals(), self._screen() as draw:
            thread.start()
            try:
                self._loop(thread, draw)
            except BaseException:
                self.interrupt("the console failed: halted")  # never leave the robot running
                thread.join(WORKER_GRACE_S)  # let the attempt close and journal before we go
                raise
        return self.error

    @contextmanager
    def _screen(self) -> Iterator[Callable[[], None]]:
        """How frames reach the terminal: redrawn in place (rich Live), or, on a
        terminal without cursor control (TERM=dumb, a pipe), printed as they change."""
        if self.plain:
            yield PlainScreen(self).draw
            return
        self.console.clear()  # nothing stale above the live view (the checks are in scrollback)
        size = [self.console.size]
        with Live(self.render(), console=self.console, auto_refresh=False) as live:

            def draw() -> None:
                # After a resize the terminal may have rewrapped the old frame or brought
                # rows back from its history above it: Live erases only its own last
                # frame's rows, so start from a clear screen. The size alone misses a
                # resize and back between two frames (tmux sends both to force a redraw).
                resized, self._resized = self._resized, False
                if resized or self.console.size != size[0]:
                    size[0] = self.console.size
                    self.console.clear()
                live.update(self.render(), refresh=True)

            yield draw

    def _loop(self, thread: threading.Thread, draw: Callable[[], None]) -> None:
        next_frame = time.monotonic()
        while thread.is_alive():
            self._pump_keys(max(0.0, next_frame - time.monotonic()))
            now = time.monotonic()
            if now >= next_frame or self._meaning() != self._shown:
                self._next_prompt()
                self._frame(draw)
                next_frame = time.monotonic() + FRAME_S
            if self._stuck():
                break
        self._next_prompt()
        self._frame(draw)

    def _meaning(self) -> tuple[object, ...]:
        """What the screen is for: a change is a state change (typeahead is discarded)."""
        prompt = self.prompt if self.prompt is not None and not self.prompt.done else None
        return (id(prompt), self.status.running, self.status.trial, self.status.attempt)

    def _frame(self, draw: Callable[[], None]) -> None:
        prompt = self.prompt
        if prompt is not None and not prompt.done:
            prompt.tick(time.monotonic())
        self._sample_force()
        meaning = self._meaning()
        if meaning != self._shown:
            # stamped as the new screen is written: a key read before it was meant
            # for the screen before
            self._shown, self._screen_at = meaning, time.monotonic()
            if prompt is not None and not prompt.done:
                prompt.shown_at = self._screen_at
        draw()

    def _sample_force(self) -> None:
        st = self.status
        attempt = (st.trial, st.attempt, st.started_t)
        if attempt != self._trace_of:
            self._trace_of = attempt
            self._trace.clear()
            self._pulled = False
            self._last_peak = 0.0
        self._pulled = self._pulled or self.engine.phase == PULL_PHASE
        if st.running:
            self._trace.append(self._frame_force())

    def _frame_force(self) -> float:
        """|F| for this frame of the trace: the latest sample, or a new peak of the
        attempt reached since the last frame (a spike between frames still shows)."""
        streams = self.engine.streams
        value, peak = streams.live.force_n, streams.peak_force_n
        if peak > self._last_peak:
            value = max(value, peak)
        self._last_peak = peak
        return value

    def _stuck(self) -> bool:
        t = self._interrupted_at
        return t is not None and time.monotonic() - t > WORKER_GRACE_S

    def _pump_keys(self, timeout: float) -> None:
        try:
            key = self.keys.keys.get(timeout=timeout)
        except queue.Empty:  # nothing typed this frame
            return
        self.on_key(key)

    def _next_prompt(self) -> None:
        if self.prompt is None or self.prompt.done:
            self.prompt = self.bridge.next(timeout=0)
            if self.prompt is not None and self.prompt.shown_at is None:
                self.prompt.shown_at = time.monotonic()  # re-stamped once drawn
        shown = self.prompt if self.prompt is not None and not self.prompt.done else None
        modes = ((self.keys.text_mode, shown is not None and shown.text_mode),
                 (self.keys.esc_cancels, shown is not None and shown.esc_cancels))  # fmt: skip
        for flag, on in modes:
            if on:
                flag.set()
            else:
                flag.clear()

    # ---- keys -------------------------------------------------------------------------------
    def on_key(self, key: Key) -> None:
        """Route one key (the halt itself already happened in the key thread)."""
        if key.kind is Kind.EOF:
            self.interrupt("the terminal closed: the session was interrupted")
            return
        prompt = self.prompt
        if key.kind is not Kind.HALT and key.at < self._screen_at:
            self.status.message = "a key typed before this screen appeared was ignored"
            return
        if prompt is not None and not prompt.done:
            if key.kind is Kind.HALT:
                self.status.message = "HALT pressed"
                return
            if not prompt.fresh(key):
                self.status.message = "a key typed before this screen appeared was ignored"
                return
            prompt.handle(key)
            if prompt.done:
                self._next_prompt()
            return
        if is_halt(key):
            self.status.message = "HALT pressed"
        elif key.is_char("n"):
            if self.status.running:
                n = self.status.mark_note(self.engine.clock.now())
                self.status.message = f"note {n} marked"
            else:
                self.status.message = "n: notes are taken at the prompts between trials"
        elif key.is_char("p"):
            self.status.pause_requested = not self.status.pause_requested
            if not self.status.pause_requested:
                self.status.message = "pause cancelled"
        elif key.is_char("q"):
            self.status.quit_requested = not self.status.quit_requested
            if not self.status.quit_requested:
                self.status.message = "end of session cancelled"
        elif key.is_char("r"):
            self.status.message = "r: redo is offered at the ready prompt, after this trial"

    # ---- rendering -------------------------------------------------------------------------
    def snapshot(self) -> Snapshot:
        st, e = self.status, self.engine
        live, trial = e.streams.live, st.trial
        running = st.running
        return Snapshot(
            study=self.labels.study,
            participant=self.labels.participant,
            session=self.labels.session,
            trial_no=trial.index if trial is not None else 0,
            total=st.total,
            done=st.done,
            attempt=st.attempt,
            block=trial.block if trial else "",
            kind=trial.kind if trial else "",
            method=trial.method if trial else None,
            law=trial.law if trial else None,
            start_height_cm=trial.start_height_cm if trial else 0.0,
            location_cm=trial.location_cm if trial else None,
            phase=e.phase,
            elapsed_s=e.clock.now() - st.started_t if running else 0.0,
            started_t=st.started_t if st.trial is not None else None,
            distance_m=live.distance_m,
            range_m=e.streams.model.range_m,
            delta_c=live.delta_c,
            force_n=live.force_n,
            force_limit_n=e.monitor.force_limit_n,
            ee_z_m=self.tap.ee_z_m,
            along_m=self._along(),
            along_total_m=st.along[1] if st.along else None,
            in_contact=live.in_contact,
            contacts=len(live.contacts),
            stop=e.monitor.stopped,
            running=running,
            notes_marked=st.marks,
            pause_requested=st.pause_requested,
            quit_requested=st.quit_requested,
            message=st.message,
            simulated=self.labels.simulated,
            glyphs=self.glyphs,
            force_trace=tuple(self._trace),
            trace_s=TRACE_S,
            resumed=self.labels.resumed,
            factors=factors_text(trial.factors) if trial is not None and trial.factors else "",
            clock=time.strftime("%H:%M:%S"),
            run_s=time.monotonic() - self._began,
            left_s=self._left_s(),
            stop_at=self._stop_at(),
            prompt_kind=self._prompt_kind(),
            width=self.console.width,
            height=None if self.plain else self.console.height,
        )

    def _left_s(self) -> float | None:
        """The remaining trials at the mean pace of the trials done in this run."""
        st = self.status
        if self._done_at_start is None:
            self._done_at_start = st.done
        done_here = st.done - self._done_at_start
        if done_here <= 0 or st.done >= st.total:
            return None
        return (time.monotonic() - self._began) / done_here * (st.total - st.done)

    def _stop_at(self) -> str:
        stop = self.engine.monitor.stopped
        if stop is None:
            return ""
        return time.strftime("%H:%M:%S", time.localtime(self.engine.clock.to_ns(stop.t) / 1e9))

    def _prompt_kind(self) -> str:
        prompt = self.prompt
        if prompt is None or prompt.done:
            return "choice"
        return "text" if prompt.text_mode else "field" if prompt.esc_cancels else "choice"

    @property
    def plain(self) -> bool:
        """A terminal that cannot redraw in place (TERM=dumb, a pipe)."""
        return bool(self.console.is_dumb_terminal or not self.console.is_terminal)

    def _along(self) -> float | None:
        x, along = self.tap.ee_x_m, self.status.along
        if x is None or along is None or not self.status.running:
            return None
        if not (self._pulled or self.engine.phase == PULL_PHASE):
            return 0.0  # still moving to the start: the recorded x means nothing yet
        return min(max(x - along[0], 0.0), along[1])

    def render(self) -> RenderableType:
        s = self.snapshot()
        prompt = self.prompt
        if prompt is not None and not prompt.done:
            return prompt_screen(s, prompt.controls(), prompt.body)
        if s.running:
            return live_screen(s)
        waiting = (
            "interrupted: halting and closing the session ..."
            if self.status.interrupted
            else "working ..."
        )
        return prompt_screen(s, Text(waiting, style="italic"))


class PlainScreen:
    """Frames for a terminal that cannot redraw in place: the whole screen when its
    meaning changes (a new prompt, a stop, a trial starting or ending), a one-line
    status every ``STATUS_S`` while a trial runs, and typed text as it changes."""

    STATUS_S = 2.0

    def __init__(self, ui: LiveUI) -> None:
        self.ui = ui
        self._shown: tuple[object, ...] | None = None
        self._typed = ""
        self._status_at = 0.0
        self._flags = ""

    def draw(self) -> None:
        ui = self.ui
        prompt = ui.prompt if ui.prompt is not None and not ui.prompt.done else None
        stop = ui.engine.monitor.stopped
        meaning = (id(prompt), prompt.error if prompt else "", id(stop), ui.status.running)
        now = time.monotonic()
        flags = flags_line(ui.snapshot()).plain
        if meaning != self._shown:
            self._shown, self._typed, self._status_at = meaning, "", now
            self._flags = flags
            ui.console.print(ui.render())
        elif flags != self._flags:  # a key's effect (p, n, q …): said at once, in words
            self._flags = flags
            if flags:
                ui.console.print(f"  * {flags}")
        elif isinstance(prompt, TextEntry) and prompt.text != self._typed:
            self._typed = prompt.text
            ui.console.print(f"  > {prompt.text}")
        elif prompt is None and ui.status.running and now - self._status_at >= self.STATUS_S:
            self._status_at = now
            ui.console.print(status_line(ui.snapshot()))
