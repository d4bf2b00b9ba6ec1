"""The live view's words, bars and banner, and that every screen fits 80×24 in
plain text (no colour): what an operator over SSH actually reads."""

from __future__ import annotations

import math

import pytest
from rich.console import RenderableType

from trialrunner.console.view import (
    Glyphs,
    Snapshot,
    banner,
    bar,
    distance_text,
    elapsed_text,
    force_line,
    force_state,
    live_screen,
    prompt_screen,
)
from trialrunner.types import SafetyStop, StopReason

from .term import plain as plain_text


def plain(renderable: RenderableType, width: int = 80) -> list[str]:
    return plain_text(renderable, width).rstrip("\n").split("\n")


def snap(**kw: object) -> Snapshot:
    base: dict[str, object] = dict(
        study="erickson2018-dressing", participant="P07", session="session-01",
        trial_no=17, total=51, done=16, attempt=2, block="pose-error", kind="trial",
        method="capacitive", law="capacitive_pd", start_height_cm=15, phase="running",
        elapsed_s=7.25, distance_m=0.048, delta_c=12.9, force_n=2.4, force_limit_n=10,
        ee_z_m=0.912, running=True, started_t=100.0, along_m=0.3, along_total_m=0.75,
    )  # fmt: skip
    base.update(kw)
    return Snapshot(**base)  # type: ignore[arg-type]


def test_bar_uses_two_glyphs_and_clamps() -> None:
    assert bar(0.5, 10) == "█████░░░░░"
    assert bar(2.0, 4) == "████" and bar(-1, 4) == "░░░░" and bar(math.nan, 4) == "░░░░"
    assert bar(0.25, 4, Glyphs.for_encoding("ascii")) == "#..."


@pytest.mark.parametrize(
    ("force", "state"),
    [(0.0, "OK"), (6.9, "OK"), (7.0, "NEAR LIMIT"), (10.0, "NEAR LIMIT"), (10.01, "OVER LIMIT"),
     (math.inf, "OVER LIMIT"), (math.nan, "OVER LIMIT")],
)  # fmt: skip
def test_force_state_in_words(force: float, state: str) -> None:
    assert force_state(force, 10.0) == state
    assert force_line(force, 10.0).plain.endswith(state)


def test_force_line_shows_value_and_limit() -> None:
    line = force_line(4.2, 10.0, width=10).plain
    assert line.startswith("[████░░░░░░]") and "4.2 N of 10 N" in line


def test_distance_text() -> None:
    assert distance_text(None, 0.1).startswith("--")
    assert distance_text(0.0523, 0.1) == " 5.2 cm"
    assert "out of sensing range" in distance_text(0.18, 0.1)
    assert elapsed_text(75.25) == "01:15.2"


def test_banner_says_what_stopped_in_words() -> None:
    stop = SafetyStop(StopReason.FORCE_LIMIT, 107.5, "|F| = 12.31 N over the 10 N limit", 12.31)
    lines = plain(banner(stop, started_t=100.0))
    text = "\n".join(lines)
    assert "ROBOT STOPPED: FORCE LIMIT" in text
    assert "|F| = 12.31 N over the 10 N limit" in text
    assert "7.5 s into the attempt" in text
    assert lines[0].startswith("┏") and len(lines) == 5  # boxed, heavy, unmissable


def test_live_screen_fits_80x24_and_reads_without_colour() -> None:
    lines = plain(live_screen(snap(force_n=11.0, in_contact=True, contacts=1)))
    text = "\n".join(lines)
    assert len(lines) <= 24 and max(map(len, lines)) <= 80
    expected = ["Trial 17 of 51", "attempt 2", "16/51 done", "capacitive (capacitive PD)",
                "15 cm above the fist", "RUNNING along the arm", "4.8 cm", "12.9 counts",
                "OVER LIMIT", "0.912 m", "CONTACT", "00:07.2", "HALT NOW",
                "Along the arm     [████████░░░░░░░░░░░░] 30.0 of 75 cm"]  # fmt: skip
    for words in expected:
        assert words in text, words


def test_live_screen_with_a_stop_banner_still_fits() -> None:
    stop = SafetyStop(StopReason.STALE_FT, 101.0, "no F/T sample for 0.150 s", 0.15)
    lines = plain(live_screen(snap(stop=stop, notes_marked=2, pause_requested=True)))
    text = "\n".join(lines)
    assert len(lines) <= 24 and max(map(len, lines)) <= 80
    assert "ROBOT STOPPED: FAULT: FORCE SENSOR SILENT" in text
    assert "NOTES MARKED: 2" in text and "PAUSE after this trial" in text


def test_prompt_screen_between_trials() -> None:
    lines = plain(prompt_screen(snap(running=False), "Ready?"))
    assert "Between trials" in lines[1] and "Trial 17" not in lines[1]


def test_status_line_fits_one_row() -> None:
    from trialrunner.console.view import status_line

    line = status_line(snap(phase="sweep-down", force_n=10.5, in_contact=True))
    assert len(line) <= 80
    assert line == "Trial 17/51 00:07.2 sweep down | |F| 10.5 N OVER LIMIT | d 4.8 cm | CONTACT"
    worst = status_line(snap(trial_no=153, total=153, phase="transit", force_n=10.5))
    assert len(worst) <= 80 and "OVER LIMIT" in worst and "moving to start" in worst


def test_a_force_stop_reads_as_over_the_limit() -> None:
    stop = SafetyStop(StopReason.FORCE_LIMIT, 101.0, "|F| = 10.00 N over the 10 N limit", 10.004)
    text = "\n".join(plain(banner(stop, 100.0, limit_n=10.0)))
    assert "|F| reached 10.004 N, over the 10 N limit" in text
    assert "10.00 N over" not in text


def test_a_calibration_sweep_shows_where_it_is_not_a_start_height() -> None:
    text = "\n".join(plain(live_screen(snap(kind="calibration", method=None, location_cm=20.0))))
    assert "calibration sweep at 20 cm from the fist" in text
    assert "15 cm above the fist" not in text


def test_the_force_trace_is_a_sparkline_scaled_to_the_limit() -> None:
    from trialrunner.console.view import ASCII, UNICODE, sparkline

    assert sparkline((0.0, 5.0, 10.0, 12.0), 10.0, 6, UNICODE) == "  " + " ▄██"
    assert sparkline((0.0, 10.0), 10.0, 2, ASCII) == " #"
    text = "\n".join(plain(live_screen(snap(force_trace=(1.0, 6.5, 2.0), trace_s=5.0))))
    assert "|F| last 5 s" in text and "max  6.5 N" in text


def test_a_small_terminal_is_warned_and_the_force_line_stays_whole() -> None:
    s = snap(width=60, height=20, stop=SafetyStop(StopReason.OPERATOR, 101.0, "halt"))
    lines = plain(live_screen(s), width=60)
    assert len(lines) <= 20
    assert any("smaller than 80×24" in line for line in lines)
    (force,) = [line for line in lines if line.startswith("|F|  ")]
    assert force.rstrip().endswith("N of 10 N  OK")


def test_between_trials_the_stop_is_timed_by_the_clock_not_the_last_attempt() -> None:
    stop = SafetyStop(StopReason.OPERATOR, 119.3, "the operator pressed the halt key")
    text = "\n".join(plain(prompt_screen(snap(running=False, stop=stop, stop_at="15:00:01"), "R")))
    assert "at 15:00:01" in text and "into the attempt" not in text


def test_factor_values_and_the_clock_are_on_the_live_screen() -> None:
    s = snap(factors="distance 10 · speed 5 · side right", clock="15:00:01", run_s=751.0,
             left_s=540.0)  # fmt: skip
    text = "\n".join(plain(live_screen(s)))
    assert "Factors" in text and "distance 10 · speed 5 · side right" in text
    assert "15:00:01 · session 0:12:31 · about 9 min left at this pace" in text


def test_the_plan_printout_says_where_calibration_sweeps_are_as_the_screen_does() -> None:
    import io
    from pathlib import Path

    import yaml
    from rich.console import Console

    from trialrunner.console.printouts import print_plan
    from trialrunner.inputs.protocol.model import Protocol
    from trialrunner.inputs.protocol.plan import plan_session

    doc = Path(__file__).parents[2] / "protocols/erickson2018-dressing.yaml"
    plan = plan_session(Protocol.model_validate(yaml.safe_load(doc.read_text())), "SIM02", 2, 1)
    out = io.StringIO()
    print_plan(Console(file=out, width=120, color_system=None), plan, None)
    sweeps = sorted({t.location_cm for t in plan.trials if t.kind == "calibration"})
    row = next(line for line in out.getvalue().splitlines() if "calibration" in line)
    assert "sweeps at " + ", ".join(f"{x:g}" for x in sweeps) + " from the fist" in row, row
