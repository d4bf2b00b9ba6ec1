"""The queued tap: a stalled output drops and counts, never blocks the caller."""

from __future__ import annotations

import itertools
import logging
import threading
from collections.abc import Mapping
from typing import Any

import pytest

from trialrunner.live.tap_queue import QueuedTap


class Stalled:
    """An output whose thread hangs until released (a viewer that stopped reading)."""

    def __init__(self) -> None:
        self.release = threading.Event()
        self.seen: list[tuple[str, float, Any]] = []
        self.closed = False

    def handle(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        self.release.wait()
        self.seen.append((topic, t, dict(message)))

    def close(self) -> None:
        self.closed = True


def test_a_stalled_output_drops_and_counts_without_blocking_the_caller() -> None:
    out = Stalled()
    tap = QueuedTap("stalled", out, capacity=10)

    def produce() -> None:
        for i in range(1000):
            tap("/capacitance", i * 0.02, {"raw_counts": i})

    caller = threading.Thread(target=produce)
    caller.start()
    caller.join(timeout=30)
    assert not caller.is_alive()  # a blocking put would hang here while the output is stuck
    stats = tap.stats
    assert stats.accepted + stats.dropped == 1000
    assert 10 <= stats.accepted <= 11  # the queue's 10, plus the one the thread holds
    assert stats.dropped >= 989
    out.release.set()
    tap.close()
    assert out.closed
    seen = [m[2]["raw_counts"] for m in out.seen]
    assert len(seen) == stats.accepted and seen == sorted(seen)  # every accepted one, in order
    assert seen[:10] == list(range(10))  # the first ones got in; later ones were dropped
    assert tap.stats.sent == stats.accepted


def test_messages_keep_their_order() -> None:
    out = Stalled()
    out.release.set()
    tap = QueuedTap("ordered", out)
    for i in range(50):
        tap("/ft", float(i), {"fz": float(i)})
    tap.close()
    assert [(m[1], m[2]["fz"]) for m in out.seen] == [(float(i), float(i)) for i in range(50)]
    assert tap.stats.dropped == 0


class Failing:
    def __init__(self) -> None:
        self.good: list[int] = []

    def handle(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        if message["i"] % 2:
            raise ValueError("cannot send this one")
        self.good.append(message["i"])

    def close(self) -> None:
        pass


def test_an_output_error_is_logged_once_counted_and_the_tap_goes_on(
    caplog: pytest.LogCaptureFixture,
) -> None:
    out = Failing()
    tap = QueuedTap("failing", out)
    with caplog.at_level(logging.WARNING, logger="trialrunner.live.tap_queue"):
        for i in range(10):
            tap("/events", float(i), {"i": i})
        tap.close()
    assert out.good == [0, 2, 4, 6, 8]
    assert tap.stats.errors == 5 and tap.stats.sent == 5
    warnings = [r for r in caplog.records if "cannot send this one" in r.getMessage()]
    assert len(warnings) == 1


def test_after_close_the_tap_ignores_messages_and_its_thread_is_gone() -> None:
    out = Stalled()
    out.release.set()
    tap = QueuedTap("closed", out)
    tap("/ft", 0.0, {})
    tap.close()
    tap("/ft", 1.0, {})
    tap.close()  # idempotent
    assert len(out.seen) == 1
    assert not any(t.name == "live-closed" for t in threading.enumerate())


def test_counts_are_exact_with_several_calling_threads() -> None:
    out = Stalled()
    tap = QueuedTap("threads", out, capacity=500)

    def produce(k: int) -> None:
        for i in range(2000):
            tap("/ft", float(i), {"k": k, "i": i})

    callers = [threading.Thread(target=produce, args=(k,)) for k in range(4)]
    for c in callers:
        c.start()
    for c in callers:
        c.join(timeout=30)
    stats = tap.stats
    assert stats.accepted + stats.dropped == 8000
    out.release.set()
    tap.close()
    assert len(out.seen) == stats.accepted == tap.stats.sent


def test_a_tap_for_some_topics_queues_only_those() -> None:
    out = Stalled()
    out.release.set()
    tap = QueuedTap("some", out, topics={"/ft", "/trial"})
    for topic in ("/ft", "/command", "/ee_pose", "/trial"):
        tap(topic, 0.0, {})
    tap.close()
    assert [m[0] for m in out.seen] == ["/ft", "/trial"]
    assert tap.stats.accepted == 2


def test_a_rate_cap_thins_a_fast_topic_and_passes_one_at_the_cap() -> None:
    out = Stalled()
    out.release.set()
    tap = QueuedTap("thin", out, rate_caps={"/ft": 100.0, "/capacitance": 100.0})
    for i in range(1000):  # 1 s of a 1 kHz stream and of a 100 Hz one
        tap("/ft", i * 0.001, {})
        if i % 10 == 0:
            tap("/capacitance", i * 0.001, {})
        if i in (500, 501):
            tap("/trial", 0.5, {})  # not capped: two at the same time both pass
    tap.close()
    ft = [m[1] for m in out.seen if m[0] == "/ft"]
    cap = [m[1] for m in out.seen if m[0] == "/capacitance"]
    assert len(cap) == 100  # at the cap: every one
    assert 95 <= len(ft) <= 112  # about 100 of the 1000
    assert min(b - a for a, b in itertools.pairwise(ft)) >= 0.009 - 1e-9
    assert tap.stats.thinned == 1000 - len(ft)
    assert [m[0] for m in out.seen].count("/trial") == 2
