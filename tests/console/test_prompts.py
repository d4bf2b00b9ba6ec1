"""Prompts: one key per answer, text entry, and the worker↔UI bridge."""

from __future__ import annotations

import threading

import pytest

from trialrunner.console.keys import Key, Kind, decode
from trialrunner.console.prompts import ENTER, Bridge, Choice, Option, TextEntry
from trialrunner.console.view import STOP_TITLES
from trialrunner.types import StopReason

from .term import plain


def press(prompt: Choice | TextEntry, data: bytes) -> None:
    for key in decode(data, text_mode=prompt.text_mode):
        prompt.handle(key)


def outcome() -> Choice:
    options = [Option("s", "success", "yes"), Option("c", "caught", "caught"),
               Option("m", "missed", "missed")]  # fmt: skip
    return Choice("Are the arm and shoulder both in the sleeve?", options,
                  marked={"caught": "suggested by the data (force stop)"})  # fmt: skip


def test_one_key_answers() -> None:
    p = outcome()
    press(p, b"x")
    assert not p.done and "'x' is not one of the keys" in p.error
    press(p, b"C")
    assert p.done and p.result == "caught"


def test_enter_option_and_duplicate_keys() -> None:
    p = Choice("Ready?", [Option(ENTER, "go", "start"), Option("q", "quit", "end")])
    press(p, b"\r")
    assert p.result == "go"
    with pytest.raises(ValueError, match="duplicate"):
        Choice("bad", [Option("a", "1", "x"), Option("A", "2", "y")])


def test_suggestion_is_shown_next_to_its_answer() -> None:
    text = plain(outcome().render())
    line = next(line for line in text.splitlines() if "[c]" in line)
    assert "suggested by the data (force stop)" in line


def test_text_entry() -> None:
    p = TextEntry("Note:")
    press(p, b"\r")
    assert not p.done and "type some text" in p.error
    press(p, b"sleeve  twistedd\x7f \r")
    assert p.done and p.result == "sleeve  twisted"


def test_text_entry_cancel() -> None:
    p = TextEntry("Why?")
    press(p, b"abc")
    p.handle(Key(Kind.CANCEL))
    assert p.done and p.cancelled


def test_bridge_round_trip_and_close_cancels() -> None:
    bridge = Bridge()
    answers: list[object] = []
    worker = threading.Thread(target=lambda: answers.append(bridge.ask(outcome())))
    worker.start()
    shown = bridge.next(timeout=2.0)
    assert isinstance(shown, Choice)
    press(shown, b"s")
    worker.join(2.0)
    assert answers == ["success"]

    blocked = threading.Thread(target=lambda: answers.append(bridge.ask(TextEntry("Note:"))))
    blocked.start()
    assert bridge.next(timeout=2.0) is not None
    bridge.close()  # Ctrl-C: every open prompt is cancelled
    blocked.join(2.0)
    assert answers == ["success", None]
    assert bridge.ask(outcome()) is None  # and no new ones are shown


def test_every_stop_reason_has_a_title() -> None:
    assert set(STOP_TITLES) == set(StopReason) - {StopReason.COMPLETED}
