"""Key decoding and the reader thread on a real pseudo-terminal pair."""

from __future__ import annotations

import contextlib
import os
import queue
import termios
import threading
import time
from collections.abc import Iterator

import pytest

from trialrunner.console.keys import Key, KeyReader, Kind, decode


def kinds(keys: list[Key]) -> list[tuple[Kind, str]]:
    return [(k.kind, k.char) for k in keys]


def test_space_and_esc_halt_outside_text_entry() -> None:
    assert kinds(decode(b" \x1b", text_mode=False)) == [(Kind.HALT, ""), (Kind.HALT, "")]


def test_in_text_entry_space_is_a_character_and_esc_cancels() -> None:
    got = kinds(decode(b"a b\x1b", text_mode=True))
    assert got == [(Kind.CHAR, "a"), (Kind.CHAR, " "), (Kind.CHAR, "b"), (Kind.CANCEL, "")]


def test_an_arrow_key_halts_once_and_leaves_no_stray_characters() -> None:
    assert kinds(decode(b"\x1b[Aq", text_mode=False)) == [(Kind.HALT, ""), (Kind.CHAR, "q")]
    assert kinds(decode(b"\x1bOB", text_mode=False)) == [(Kind.HALT, "")]


def test_in_a_field_an_arrow_edits_nothing_and_esc_backs_out() -> None:
    # text entry: an arrow key is NAV (it holds the robot; the typed text stays)
    assert kinds(decode(b"ok\x1b[D", text_mode=True)) == [
        (Kind.CHAR, "o"), (Kind.CHAR, "k"), (Kind.NAV, "")
    ]  # fmt: skip
    # a one-key measure field: Esc backs out (CANCEL), space still halts and latches
    got = kinds(decode(b"\x1b \x1b[A", text_mode=False, esc_cancels=True))
    assert got == [(Kind.CANCEL, ""), (Kind.HALT, ""), (Kind.NAV, "")]


def test_reader_holds_on_esc_and_arrows_in_a_field() -> None:
    halts: list[str] = []
    reader = KeyReader(on_halt=lambda: halts.append("latch"), on_hold=lambda: halts.append("hold"),
                       fd=0)  # fmt: skip
    reader.esc_cancels.set()
    reader.feed(b"\x1b\x1b[B ")
    assert halts == ["hold", "hold", "latch"]


def test_enter_backspace_and_unicode() -> None:
    got = kinds(decode("\r\n\x7f\x08é".encode(), text_mode=True))
    assert got == [(Kind.ENTER, ""), (Kind.ENTER, ""), (Kind.BACKSPACE, ""),
                   (Kind.BACKSPACE, ""), (Kind.CHAR, "é")]  # fmt: skip


def test_command_keys_match_either_case() -> None:
    (key,) = decode(b"N", text_mode=False)
    assert key.is_char("n") and not key.is_char("p")


class Calls:
    def __init__(self) -> None:
        self.halts: list[float] = []
        self.holds: list[float] = []
        self.event = threading.Event()
        self.reader: KeyReader | None = None
        self.queued_at_halt: list[int] = []

    def halt(self) -> None:
        self.halts.append(time.monotonic())
        if self.reader is not None:
            self.queued_at_halt.append(self.reader.keys.qsize())
        self.event.set()

    def hold(self) -> None:
        self.holds.append(time.monotonic())
        self.event.set()


@pytest.fixture
def pty_pair() -> Iterator[tuple[int, int]]:
    master, slave = os.openpty()
    try:
        yield master, slave
    finally:
        for fd in (master, slave):
            with contextlib.suppress(OSError):
                os.close(fd)


def drain(q: queue.Queue[Key], n: int) -> list[Key]:
    return [q.get(timeout=2.0) for _ in range(n)]


def test_reader_halts_from_its_own_thread_and_restores_the_terminal(
    pty_pair: tuple[int, int],
) -> None:
    master, slave = pty_pair
    before = termios.tcgetattr(slave)
    calls = Calls()
    reader = KeyReader(calls.halt, calls.hold, fd=slave)
    calls.reader = reader
    assert reader.raw
    with reader:
        assert termios.tcgetattr(slave)[3] & termios.ICANON == 0  # cbreak: no line buffering
        os.write(master, b" ")
        assert calls.event.wait(2.0)
        assert drain(reader.keys, 1)[0].kind is Kind.HALT
    assert len(calls.halts) == 1
    assert calls.queued_at_halt == [0]  # halted before the key reached the UI's queue
    assert termios.tcgetattr(slave) == before


def test_reader_in_text_mode_holds_on_esc_without_latching(pty_pair: tuple[int, int]) -> None:
    master, slave = pty_pair
    calls = Calls()
    with KeyReader(calls.halt, calls.hold, fd=slave) as reader:
        reader.text_mode.set()
        os.write(master, b"a b\x1b")
        got = drain(reader.keys, 4)
    assert [k.kind for k in got] == [Kind.CHAR, Kind.CHAR, Kind.CHAR, Kind.CANCEL]
    assert calls.halts == [] and len(calls.holds) == 1


def test_reader_treats_a_closed_terminal_as_an_interrupt(pty_pair: tuple[int, int]) -> None:
    master, slave = pty_pair
    calls = Calls()
    with KeyReader(calls.halt, calls.hold, fd=slave) as reader:
        os.close(master)  # the SSH session went away
        key = reader.keys.get(timeout=2.0)
    assert key.kind is Kind.EOF
    assert len(calls.halts) == 1
