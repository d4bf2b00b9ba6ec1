"""Console screens for what a format /2 session does besides trials: instructions to
read out, a break with a countdown, and participant measures (one screen per item).

``ConsoleAnswers`` is the console's ``AnswerSource``: the conductor asks it on the
session's worker thread; each screen is a prompt on the UI thread's ``Bridge``.
Keys: instructions — Enter when read out; a break — it ends by itself, Enter ends
it early (journaled); a rating — its point's digit (scales of up to 9 points) or
the number and Enter; a choice — its key; a number or text — type, Enter. Esc (or
``q`` on the instructions and break screens) ends the session here, resumably: the
step is asked again on resume.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from rich.console import Group, RenderableType
from rich.text import Text

from trialrunner.console.keys import Key, Kind
from trialrunner.console.prompts import ENTER, Bridge, Choice, Option, Prompt, TextEntry
from trialrunner.inputs.protocol.measures import Item
from trialrunner.recording.measures import Asked, Value
from trialrunner.session.answers import AnswerSource, StepEnd

DONE, EARLY, QUIT = "done", "early", "quit"


class Countdown(Prompt[str]):
    """A timed break: the remaining time counts down and the prompt ends by itself."""

    def __init__(self, title: str, seconds: float, body: RenderableType | None = None) -> None:
        super().__init__(title, body)
        self.seconds = seconds
        self.deadline = time.monotonic() + seconds

    def remaining(self) -> float:
        return max(0.0, self.deadline - time.monotonic())

    def wait(self, timeout: float | None = None) -> bool:
        # The worker waits here: the break ends when its time is up, or on a key.
        if not self._done.wait(self.remaining()):
            self.finish(DONE)
        return True

    def handle(self, key: Key) -> None:
        if not self.fresh(key):  # typed for an earlier screen
            return
        if key.kind is Kind.ENTER:
            self.finish(EARLY)
        elif key.is_char("q"):
            self.finish(QUIT)

    def controls(self) -> RenderableType:
        left = self.remaining()
        minutes, seconds = divmod(int(left + 0.999), 60)
        lines: list[RenderableType] = [Text(self.title, style="bold")]
        lines.append(Text(f"  BREAK: {minutes}:{seconds:02d} left", style="bold reverse"))
        lines.append(Text("  [Enter] end the break now · [q] end the session here", style="dim"))
        return Group(*lines)


class NumberEntry(TextEntry):
    """A number within an item's bounds; refused (with why) until it fits."""

    def __init__(self, item: Item, body: RenderableType | None = None) -> None:
        super().__init__(_question(item), body, max_len=12)
        self.item = item

    def handle(self, key: Key) -> None:
        if not self.fresh(key):
            return
        if key.kind is Kind.CHAR and not (key.char.isdigit() or key.char in ".-"):
            self.error = "digits only"
            return
        if key.kind is not Kind.ENTER:
            super().handle(key)
            return
        try:
            value = float(self.text)
        except ValueError:
            self.error = f"type a number from {self.item.low:g} to {self.item.high:g}"
            return
        problem = self.item.check(value)
        if problem is not None:
            self.error = f"{self.text} is not {problem}"
            return
        self.finish(self.text)


class ConsoleAnswers(AnswerSource):
    answered_by = "participant"

    def __init__(self, bridge: Bridge) -> None:
        self.bridge = bridge

    def show(self, kind: str, title: str, text: str, duration_s: float) -> StepEnd:
        body = Text(text) if text else None
        if kind == "break":
            got = self.bridge.ask(Countdown(title or "Break", duration_s, body))
        else:
            options = [Option(ENTER, DONE, "read out: continue"),
                       Option("q", QUIT, "end the session here")]  # fmt: skip
            got = self.bridge.ask(Choice(title or "Read this out to the participant",
                                         options, body))  # fmt: skip
        if got is None or got == QUIT:
            return "end_session"
        return "ended_early" if got == EARLY else "done"

    def answer(self, items: Sequence[Item], asked: Asked) -> list[Value] | None:
        out: list[Value] = []
        for n, item in enumerate(items, start=1):
            where = f"{item.measure} ({n} of {len(items)})" if len(items) > 1 else item.measure
            value = self._one(item, Text(where, style="dim"))
            if value is None:
                return None
            out.append(value)
        return out

    def _one(self, item: Item, body: RenderableType) -> Value | None:
        if item.kind == "choice":
            options = [Option(label.split(":", 1)[0], value, label.split(": ", 1)[1])
                       for value, label in item.labels]  # fmt: skip
            return self.bridge.ask(Choice(_question(item), options, body))
        if item.kind == "likert" and item.high - item.low < 9 and item.step == 1:
            points = range(int(item.low), int(item.high) + 1)
            anchors = dict(item.labels)
            options = [Option(str(p), str(p), anchors.get(str(p), ""), inline=True)
                       for p in points]  # fmt: skip
            got = self.bridge.ask(Choice(_question(item), options, body))
            return None if got is None else float(got)
        if item.kind in ("likert", "number"):
            got = self.bridge.ask(NumberEntry(item, body))
            return None if got is None else float(got)
        return self.bridge.ask(TextEntry(_question(item), body, max_len=item.max_length))


def _question(item: Item) -> str:
    if item.kind == "likert" and item.labels:
        ends = " · ".join(f"{p} = {label}" for p, label in item.labels)
        return f"{item.prompt} ({ends})"
    if item.kind == "number":
        unit = f" {item.unit}" if item.unit else ""
        return f"{item.prompt} ({item.low:g} to {item.high:g}{unit})"
    return item.prompt
