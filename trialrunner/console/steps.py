"""Console screens for what a format /2 session does besides trials: instructions to
read out, a break with a countdown, and participant measures (one screen per item).

``ConsoleAnswers`` is the console's ``AnswerSource``: the conductor asks it on the
session's worker thread; each screen is a prompt on the UI thread's ``Bridge``.
Keys: instructions — Enter when read out; a break — it ends by itself, Enter ends
it early (journaled with how long it lasted); a rating — its point's digit (scales
of up to 9 points) or the number and Enter; a choice — its key; a number or text —
type, Enter. Nothing pressed by mistake costs an answer:

- Esc in a measure cancels that field only (the robot, holding still, is held):
  then Enter asks it again, ``b`` goes back to the previous item, ``d`` records it
  as declined (journaled ``measure_missing`` with the reason), ``q`` ends the
  session (confirmed, with a reason). Arrow keys are ignored.
- After the last item of a measure its answers are shown for ``CONFIRM_S`` before
  they are saved: ``u`` goes back to change them. A Ctrl-C before they are saved
  saves nothing: the measure is asked again on resume.
- ``q`` on the instructions and break screens ends the session only once confirmed
  with a reason; the step is asked again on resume.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from rich.console import Group, RenderableType
from rich.text import Text

from trialrunner.console.keys import Key, Kind
from trialrunner.console.prompts import ENTER, Bridge, Choice, Option, Prompt, TextEntry
from trialrunner.inputs.protocol.measures import Item
from trialrunner.recording.measures import Asked, Value
from trialrunner.session.answers import AnswerSource, Missing, StepEnd

DONE, EARLY, QUIT = "done", "early", "quit"
CONFIRM_S = 4.0  # a measure's answers can be changed this long before they are saved
DECLINED = "declined by the participant"
FIELD_KEYS = "Esc: back, decline or end the session (the robot holds still)"


class Countdown(Prompt[str]):
    """A timed break: the remaining time counts down and the prompt ends by itself."""

    def __init__(
        self,
        title: str,
        seconds: float,
        body: RenderableType | None = None,
        deadline: float | None = None,
    ) -> None:
        super().__init__(title, body)
        self.seconds = seconds
        self.deadline = time.monotonic() + seconds if deadline is None else deadline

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
        lines.append(Text("  [Enter] end the break now · [q] end the session here (you confirm)",
                          style="dim"))  # fmt: skip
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
        typed, self.text = self.text, ""  # a refused value is cleared: type it anew
        try:
            value = float(typed)
        except ValueError:
            self.error = f"type a number from {self.item.low:g} to {self.item.high:g}"
            return
        problem = self.item.check(value)
        if problem is not None:
            self.error = f"{typed} is not {problem}"
            return
        self.text = typed
        self.finish(typed)


class ConsoleAnswers(AnswerSource):
    answered_by = "participant"

    def __init__(self, bridge: Bridge, confirm_end: Callable[[], bool] | None = None) -> None:
        self.bridge = bridge
        # asks the operator to confirm ending the session, and why (journaled); without
        # one (a test), a plain yes/no
        self.confirm_end = confirm_end or self._confirm_plain

    def _confirm_plain(self) -> bool:
        options = [Option("y", "yes", "yes, end the session"), Option("n", "no", "no, go on")]
        return self.bridge.ask(Choice("End the session?", options)) == "yes"

    # ---- instructions and breaks -------------------------------------------------------
    def show(self, kind: str, title: str, text: str, duration_s: float) -> StepEnd:
        began = time.monotonic()
        try:
            return self._show(kind, title, text, duration_s, began)
        finally:
            self.shown_s = time.monotonic() - began

    def _show(self, kind: str, title: str, text: str, duration_s: float, began: float) -> StepEnd:
        body = Text(text) if text else None
        while True:
            if kind == "break":
                got = self.bridge.ask(
                    Countdown(title or "Break", duration_s, body, deadline=began + duration_s)
                )
            else:
                options = [Option(ENTER, DONE, "read out: continue"),
                           Option("q", QUIT, "end the session here (you confirm)")]  # fmt: skip
                got = self.bridge.ask(Choice(title or "Read this out to the participant",
                                             options, body))  # fmt: skip
            if got is None:
                return "end_session"  # the session was interrupted (Ctrl-C)
            if got != QUIT:
                return "ended_early" if got == EARLY else "done"
            if self.confirm_end():
                return "end_session"
            if self.bridge.closed:
                return "end_session"

    # ---- measures ------------------------------------------------------------------------
    def answer(
        self, items: Sequence[Item], asked: Asked, before: Sequence[Value | Missing] = ()
    ) -> list[Value | Missing] | None:
        got: list[Value | Missing | None] = [*before] if before else [None] * len(items)
        i = 0
        while True:
            if i == len(items):
                decision = self._confirm(items, got, asked)
                if decision is None:
                    return None  # interrupted before they were saved: asked on resume
                if decision:
                    return [v for v in got if v is not None]
                i = len(items) - 1  # change: back to the last item
            item = items[i]
            value = self._one(item, self._where(items, i, asked, got[i]))
            if value is not None:
                got[i], i = value, i + 1
                continue
            if self.bridge.closed:
                return None  # Ctrl-C: nothing of this measure is saved
            action = self._cancelled(item, first=i == 0)
            if action is None:
                return None
            if action == "back":
                i -= 1
            elif action == "decline":
                reason = self.bridge.ask(
                    TextEntry(f"Why is {item.measure} {item.item!r} missing?",
                              Text(f"Enter alone records: {DECLINED}"), default=DECLINED)
                )  # fmt: skip
                if reason is not None:
                    got[i], i = Missing(reason), i + 1
                elif self.bridge.closed:
                    return None
            elif (action == "end" and self.confirm_end()) or self.bridge.closed:
                return None

    def _where(
        self, items: Sequence[Item], i: int, asked: Asked, before: Value | Missing | None
    ) -> RenderableType:
        item = items[i]
        where = f"{item.measure} ({i + 1} of {len(items)})" if len(items) > 1 else item.measure
        if asked.index:
            where += f" · after trial {asked.index} attempt {asked.attempt}"
        lines: list[RenderableType] = [Text(where, style="dim")]
        if asked.late:
            lines.append(Text("Asked now: the session was interrupted before this was answered.",
                              style="bold"))  # fmt: skip
        if before is not None:
            lines.append(Text(f"(answered before: {_shown(before)}; answer again)"))
        return Group(*lines)

    def _cancelled(self, item: Item, *, first: bool) -> str | None:
        """The field was cancelled (Esc): what now? None only if interrupted."""
        options = [Option(ENTER, "again", "answer it again")]
        if not first:
            options.append(Option("b", "back", "back to the previous item"))
        options += [
            Option("d", "decline", "the participant declines (recorded as missing, with why)"),
            Option("q", "end", "end the session here (you confirm; resumable)"),
        ]
        body = Text(f"{item.measure} {item.item!r}: the entry was cancelled; nothing is lost.")
        choice = self.bridge.ask(_field(Choice("Cancelled", options, body)))
        return "again" if choice is None and not self.bridge.closed else choice

    def _confirm(
        self, items: Sequence[Item], got: list[Value | Missing | None], asked: Asked
    ) -> bool | None:
        """The measure's answers for ``CONFIRM_S`` before they are saved: True saved,
        False change them, None interrupted (nothing saved)."""
        shown = " · ".join(f"{q.item}: {_shown(v)}" for q, v in zip(items, got, strict=True))
        body = Text(f"{items[0].measure}: {shown}", style="bold")
        options = [Option(ENTER, "save", "save now"), Option("u", "undo", "change: go back")]
        choice = self.bridge.ask(
            Choice("Save these answers?", options, body, auto=("saved", CONFIRM_S))
        )
        if choice is None:
            return None
        return choice != "undo"

    def _one(self, item: Item, body: RenderableType) -> Value | Missing | None:
        if item.kind == "choice":
            options = [Option(label.split(":", 1)[0], value, label.split(": ", 1)[1])
                       for value, label in item.labels]  # fmt: skip
            return self.bridge.ask(_field(Choice(_question(item), options, body)))
        if item.kind == "likert" and item.high - item.low < 9 and item.step == 1:
            points = range(int(item.low), int(item.high) + 1)
            anchors = dict(item.labels)
            options = [Option(str(p), str(p), anchors.get(str(p), ""), inline=True)
                       for p in points]  # fmt: skip
            got = self.bridge.ask(_field(Choice(_question(item), options, body)))
            return None if got is None else float(got)
        if item.kind in ("likert", "number"):
            got = self.bridge.ask(NumberEntry(item, body))
            return None if got is None else float(got)
        return self.bridge.ask(TextEntry(_question(item), body, max_len=item.max_length))


def _field(choice: Choice) -> Choice:
    """A measure's one-key field: Esc cancels it (never ends anything)."""
    choice.esc_cancels = True
    choice.hints.setdefault("esc", FIELD_KEYS)
    return choice


def _shown(value: Value | Missing | None) -> str:
    if isinstance(value, Missing):
        return f"missing ({value.reason})"
    if isinstance(value, float) and value.is_integer():
        return f"{value:g}"
    return "-" if value is None else str(value)


def _question(item: Item) -> str:
    if item.kind == "likert" and item.labels:
        ends = " · ".join(f"{p} = {label}" for p, label in item.labels)
        return f"{item.prompt} ({ends})"
    if item.kind == "number":
        unit = f" {item.unit}" if item.unit else ""
        return f"{item.prompt} ({item.low:g} to {item.high:g}{unit})"
    return item.prompt
