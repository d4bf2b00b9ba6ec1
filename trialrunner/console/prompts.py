"""Prompts the worker thread asks and the UI thread shows: one key, or a line of text.

A prompt is posted to the ``Bridge`` by the worker, which then blocks until the
operator answers (or the session is interrupted, which cancels every prompt). The
UI thread is the only one that shows prompts and feeds them keys.
"""

from __future__ import annotations

import queue
import threading
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Generic, TypeVar

from rich.console import Console, ConsoleOptions, Group, RenderableType, RenderResult
from rich.text import Text

from trialrunner.console.keys import Key, Kind

T = TypeVar("T")
ENTER = "enter"  # Option.key for the Enter key


@dataclass(frozen=True, slots=True)
class Option:
    key: str  # one character, or ENTER
    value: str
    label: str
    inline: bool = False  # shown with the other inline options on one line (saves rows)

    @property
    def shown(self) -> str:
        return "Enter" if self.key == ENTER else self.key


class Prompt(ABC, Generic[T]):
    """Base: a title and body, a result once answered, cancellable.

    ``shown_at`` is when the UI first put the prompt on screen: keys read before
    then were typed for an earlier screen (typeahead) and never answer it."""

    text_mode = False
    # Esc cancels this prompt (holding the robot still, no latched stop) instead of
    # latching a halt: a field the operator backs out of (see ``keys``)
    esc_cancels = False

    def __init__(self, title: str, body: RenderableType | None = None) -> None:
        self.title = title
        self.body = body
        self.result: T | None = None
        self.cancelled = False
        self.error = ""  # why the last key was not accepted (shown to the operator)
        self.shown_at: float | None = None
        self._done = threading.Event()
        self._lock = threading.Lock()  # the UI answers, the worker may cancel or time out

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def finish(self, value: T) -> bool:
        """Answer the prompt; the first answer or cancel wins (returns whether this did)."""
        with self._lock:
            if self._done.is_set():
                return False
            self.result = value
            self._done.set()
            return True

    def cancel(self) -> None:
        with self._lock:
            if self._done.is_set():
                return
            self.cancelled = True
            self._done.set()

    def fresh(self, key: Key) -> bool:
        """Whether ``key`` was typed while this prompt was on screen."""
        return self.shown_at is not None and key.at >= self.shown_at

    def tick(self, now: float) -> None:
        """Called by the UI every frame (a prompt with a time window acts here)."""

    def wait(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)

    @abstractmethod
    def handle(self, key: Key) -> None:
        """React to one key (answer, edit, cancel)."""

    @abstractmethod
    def controls(self) -> RenderableType:
        """The question and how to answer it (always shown whole)."""

    def render(self) -> RenderableType:
        """What the prompt shows now: its body (context), then its controls."""
        if self.body is None:
            return self.controls()
        return Group(self.body, self.controls())


class Choice(Prompt[str]):
    """Press one of the listed keys. ``marked`` options carry a note (a suggestion).

    With ``auto`` = (value, seconds) the prompt answers itself with ``value`` once it
    has been on screen that long (a confirmation window the operator can interrupt).
    ``hints`` explain keys that are not options (e.g. why Enter does not start)."""

    def __init__(
        self,
        title: str,
        options: list[Option],
        body: RenderableType | None = None,
        marked: dict[str, str] | None = None,
        *,
        auto: tuple[str, float] | None = None,
        hints: dict[str, str] | None = None,
    ) -> None:
        super().__init__(title, body)
        keys = [o.key.lower() for o in options]
        if len(set(keys)) != len(keys):
            raise ValueError(f"duplicate keys in prompt {title!r}: {keys}")
        self.options = options
        self.marked = marked or {}
        self.auto = auto
        self.hints = hints or {}
        self._now = 0.0

    def handle(self, key: Key) -> None:
        if key.kind is Kind.CANCEL and self.esc_cancels:
            self.cancel()
            return
        if key.kind is Kind.NAV:
            self.error = self.hints.get("esc", "arrow keys do nothing here")
            return
        for option in self.options:
            if (option.key == ENTER and key.kind is Kind.ENTER) or (
                option.key != ENTER and key.is_char(option.key.lower())
            ):
                self.finish(option.value)
                return
        if key.kind in (Kind.CHAR, Kind.ENTER):
            shown = "Enter" if key.kind is Kind.ENTER else repr(key.char)
            hint = self.hints.get(ENTER if key.kind is Kind.ENTER else key.char.lower())
            self.error = hint or f"{shown} is not one of the keys listed"

    def tick(self, now: float) -> None:
        self._now = now
        if self.auto is not None and self.shown_at is not None:
            value, seconds = self.auto
            if now - self.shown_at >= seconds:
                self.finish(value)

    def remaining_s(self) -> float | None:
        """Seconds left in the ``auto`` window (None without one, or before shown)."""
        if self.auto is None or self.shown_at is None:
            return None
        return max(0.0, self.auto[1] - (max(self._now, self.shown_at) - self.shown_at))

    def controls(self) -> RenderableType:
        lines: list[RenderableType] = []
        title = self.title
        left = self.remaining_s()
        if left is not None and self.auto is not None:
            title += f"  ({self.auto[0]} in {left:.0f} s)"
        lines.append(Text(title, style="bold"))
        inline = [o for o in self.options if o.inline]
        for o in self.options:
            if o.inline:
                continue
            line = Text.assemble(
                ("  [", "bold"), (o.shown, "bold reverse"), ("] ", "bold"), o.label
            )
            if o.value in self.marked:
                line.append(f"   <- {self.marked[o.value]}", style="bold")
            lines.append(line)
        if inline:
            lines.append(Packed([_inline(o) for o in inline]))
        if self.error:
            lines.append(Text(self.error, style="italic"))
        return Group(*lines)


def _inline(o: Option) -> Text:
    return Text.assemble(("[", "bold"), (o.shown, "bold reverse"), ("] ", "bold"), o.label)


class Packed:
    """Short texts laid out left to right, wrapped between items, never inside one
    (a narrow terminal must never cut an option in two)."""

    def __init__(self, items: list[Text], indent: int = 2, gap: int = 3) -> None:
        self.items = items
        self.indent = indent
        self.gap = gap

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        width = options.max_width
        line = Text(" " * self.indent)
        used = self.indent
        for item in self.items:
            need = item.cell_len + (self.gap if used > self.indent else 0)
            if used > self.indent and used + need > width:
                yield line
                line, used = Text(" " * self.indent), self.indent
                need = item.cell_len
            if used > self.indent:
                line.append(" " * self.gap)
            line.append_text(item)
            used += need
        yield line


class TextEntry(Prompt[str]):
    """A line of text; Enter submits, Esc cancels (and holds the robot: see ``keys``).
    Arrow keys do nothing (the typed text stays). With ``default``, Enter on an empty
    line submits the default."""

    text_mode = True
    esc_cancels = True

    def __init__(
        self,
        title: str,
        body: RenderableType | None = None,
        max_len: int = 300,
        default: str | None = None,
    ) -> None:
        super().__init__(title, body)
        self.text = ""
        self.max_len = max_len
        self.default = default

    def handle(self, key: Key) -> None:
        if key.kind is Kind.CHAR and len(self.text) < self.max_len:
            self.text += key.char
        elif key.kind is Kind.BACKSPACE:
            self.text = self.text[:-1]
        elif key.kind is Kind.ENTER:
            if self.text.strip():
                self.finish(self.text.strip())
            elif self.default is not None:
                self.finish(self.default)
            else:
                self.error = "type some text first (Esc cancels)"
        elif key.kind is Kind.CANCEL:
            self.cancel()
        elif key.kind is Kind.NAV:
            self.error = "arrow keys do nothing here: Backspace deletes, Esc cancels"

    def controls(self) -> RenderableType:
        lines: list[RenderableType] = []
        lines.append(Text(self.title, style="bold"))
        lines.append(Text.assemble("  > ", self.text, ("_", "blink")))
        lines.append(Text("  Enter saves · Esc cancels (and holds the robot still)", style="dim"))
        if self.error:
            lines.append(Text(self.error, style="italic"))
        return Group(*lines)


class Bridge:
    """The queue between the worker (asks, blocks) and the UI thread (shows, answers)."""

    def __init__(self) -> None:
        self._queue: queue.Queue[Prompt[object]] = queue.Queue()
        self._closed = threading.Event()
        self._open: list[Prompt[object]] = []
        self._lock = threading.Lock()

    @property
    def closed(self) -> bool:
        return self._closed.is_set()

    def ask(self, prompt: Prompt[T]) -> T | None:
        """Worker side: post ``prompt`` and wait for the answer (None if cancelled)."""
        with self._lock:
            if self.closed:
                prompt.cancel()
                return None
            self._open.append(prompt)  # type: ignore[arg-type]
        self._queue.put(prompt)  # type: ignore[arg-type]
        prompt.wait()
        with self._lock:
            self._open.remove(prompt)  # type: ignore[arg-type]
        return None if prompt.cancelled else prompt.result

    def next(self, timeout: float) -> Prompt[object] | None:
        """UI side: the next prompt to show, if one is waiting."""
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            return None

    def close(self) -> None:
        """Cancel every open prompt and refuse new ones (the session is ending)."""
        with self._lock:
            self._closed.set()
            for prompt in self._open:
                prompt.cancel()
