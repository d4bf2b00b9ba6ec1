"""The priority layout on small terminals (issue 25 item 11), in tmux: what must never
be dropped stays on screen at 40×12 and 60×15, and below the smallest size that can
show it the screen says "terminal too small" while the halt key still halts."""

from __future__ import annotations

from collections.abc import Callable

from .test_terminals import TmuxRun, tmux_run  # noqa: F401  (the fixture)


def lines_fit(shown: str, w: int, h: int) -> None:
    rows = shown.rstrip("\n").splitlines()
    assert len(rows) <= h and all(len(r) <= w for r in rows), shown


def test_what_is_never_dropped_and_too_small(
    tmux_run: Callable[[tuple[int, int]], TmuxRun],  # noqa: F811
) -> None:
    t = tmux_run((40, 12))
    t.wait_for("Start the session?")
    t.send("y")
    ready = t.wait_for("Ready?")
    for words in ("Next: trial 1 of 3", "Method", "open_loop", "Start height", "5 cm above",
                  "[g] the participant is ready", "Space/Esc: halt"):  # fmt: skip
        assert words in ready, (words, ready)
    lines_fit(ready, 40, 12)
    t.resize(60, 15)
    wider = t.wait_for("Fist height")
    assert "Arm motion" in wider and "Start height" in wider, wider
    lines_fit(wider, 60, 15)
    t.resize(40, 12)
    t.wait_for("terminal 40×12")
    t.send("g")
    live = t.wait_for("|F| [")
    force = next(line for line in live.splitlines() if line.startswith("|F| ["))
    assert force.rstrip().endswith(("OK", "NEAR LIMIT", "OVER LIMIT")), live
    assert "SPACE or Esc: HALT" in live and "Method" in live and "Start height" in live, live
    lines_fit(live, 40, 12)
    t.send("Space")
    stopped = t.wait_for("[a] acknowledge")
    assert "ROBOT STOPPED" in stopped and "[q] end the session" in stopped, stopped
    lines_fit(stopped, 40, 12)
    t.send("a")
    t.wait_for("Ready?")
    t.resize(28, 8)
    small = t.wait_for("TERMINAL TOO SMALL")
    assert "SPACE or Esc: HALT" in small
    t.send("Space")  # halts, though nothing else is shown
    t.resize(80, 24)
    back = t.wait_for("ROBOT STOPPED: HALTED BY OPERATOR")
    assert "Ready?" in back or "Acknowledge" in back
