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

from rich.console import Group, RenderableType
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
    """Base: a title and body, a result once answered, cancellable."""

    text_mode = False

    def __init__(self, title: str, body: RenderableType | None = None) -> None:
        self.title = title
        self.body = body
        self.result: T | None = None
        self.cancelled = False
        self.error = ""  # why the last key was not accepted (shown to the operator)
        self._done = threading.Event()

    @property
    def done(self) -> bool:
        return self._done.is_set()

    def finish(self, value: T) -> None:
        self.result = value
        self._done.set()

    def cancel(self) -> None:
        self.cancelled = True
        self._done.set()

    def wait(self, timeout: float | None = None) -> bool:
        return self._done.wait(timeout)

    @abstractmethod
    def handle(self, key: Key) -> None:
        """React to one key (answer, edit, cancel)."""

    @abstractmethod
    def render(self) -> RenderableType:
        """What the prompt shows now."""


class Choice(Prompt[str]):
    """Press one of the listed keys. ``marked`` options carry a note (a suggestion)."""

    def __init__(
        self,
        title: str,
        options: list[Option],
        body: RenderableType | None = None,
        marked: dict[str, str] | None = None,
    ) -> None:
        super().__init__(title, body)
        keys = [o.key.lower() for o in options]
        if len(set(keys)) != len(keys):
            raise ValueError(f"duplicate keys in prompt {title!r}: {keys}")
        self.options = options
        self.marked = marked or {}

    def handle(self, key: Key) -> None:
        for option in self.options:
            if (option.key == ENTER and key.kind is Kind.ENTER) or (
                option.key != ENTER and key.is_char(option.key.lower())
            ):
                self.finish(option.value)
                return
        if key.kind in (Kind.CHAR, Kind.ENTER):
            shown = "Enter" if key.kind is Kind.ENTER else repr(key.char)
            self.error = f"{shown} is not one of the keys listed"

    def render(self) -> RenderableType:
        lines: list[RenderableType] = []
        if self.body is not None:
            lines.append(self.body)
        lines.append(Text(self.title, style="bold"))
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
            row = Text("  ")
            for o in inline:
                row.append_text(Text.assemble(("[", "bold"), (o.shown, "bold reverse"),
                                              ("] ", "bold"), o.label, "   "))  # fmt: skip
            lines.append(row)
        if self.error:
            lines.append(Text(self.error, style="italic"))
        return Group(*lines)


class TextEntry(Prompt[str]):
    """A line of text; Enter submits, Esc cancels (and halts: see ``keys``)."""

    text_mode = True

    def __init__(self, title: str, body: RenderableType | None = None, max_len: int = 300) -> None:
        super().__init__(title, body)
        self.text = ""
        self.max_len = max_len

    def handle(self, key: Key) -> None:
        if key.kind is Kind.CHAR and len(self.text) < self.max_len:
            self.text += key.char
        elif key.kind is Kind.BACKSPACE:
            self.text = self.text[:-1]
        elif key.kind is Kind.ENTER:
            if self.text.strip():
                self.finish(self.text.strip())
            else:
                self.error = "type some text first (Esc cancels)"
        elif key.kind is Kind.CANCEL:
            self.cancel()

    def render(self) -> RenderableType:
        lines: list[RenderableType] = []
        if self.body is not None:
            lines.append(self.body)
        lines.append(Text(self.title, style="bold"))
        lines.append(Text.assemble("  > ", self.text, ("_", "blink")))
        lines.append(Text("  Enter saves · Esc cancels (Esc also halts the robot)", style="dim"))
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
