"""The screens the operator reads: pure functions from a snapshot to rich renderables.

Designed for a plain 80×24 terminal over SSH: at most ~22 lines, no signal carried
by colour alone (every state is also a word or a symbol: OK / NEAR LIMIT / OVER
LIMIT, CONTACT / no contact, a boxed STOPPED banner), bars drawn with two distinct
glyphs (or ``#`` and ``.`` where the terminal cannot show block characters).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from rich import box
from rich.console import Console, ConsoleOptions, Group, RenderableType, RenderResult
from rich.panel import Panel
from rich.segment import Segment
from rich.table import Table
from rich.text import Text

from trialrunner.types import SafetyStop, StopReason

WIDTH = 78
FULL_SIZE = (80, 24)  # the layout every line is designed for; smaller gets a warning
LABEL_W = 16  # the live view's label column
NEAR_LIMIT = 0.7  # of the force limit: 7 N at 10 N, above the paper's light contacts (< 5 N)

PHASES = {
    "idle": "idle",
    "transit": "moving to the start (above the arm)",
    "baseline": "taking the sensor baseline",
    "approach": "descending to the start height",
    "running": "RUNNING along the arm",
    "sweep-down": "sweep: descending to contact",
    "sweep-up": "sweep: rising",
    "retreat": "moving clear of the arm",
    "ended": "trial ended, robot holding still",
}
# the same, short enough for the one-line status of a terminal that cannot redraw
PLAIN_PHASES = {
    "idle": "idle",
    "transit": "moving to start",
    "baseline": "baseline",
    "approach": "descending",
    "running": "pulling",
    "sweep-down": "sweep down",
    "sweep-up": "sweep up",
    "retreat": "moving clear",
    "ended": "ended",
}

STOP_TITLES = {
    StopReason.FORCE_LIMIT: "FORCE LIMIT",
    StopReason.OPERATOR: "HALTED BY OPERATOR",
    StopReason.STALE_FT: "FAULT: FORCE SENSOR SILENT",
    StopReason.STALE_CAPACITANCE: "FAULT: CAPACITIVE SENSOR SILENT",
    StopReason.WORKSPACE: "FAULT: OUTSIDE THE WORKSPACE",
    StopReason.ORIENTATION: "FAULT: TOOL ORIENTATION",
    StopReason.FOLLOWING_ERROR: "FAULT: ROBOT NOT FOLLOWING",
    StopReason.FROZEN_FT: "FAULT: FORCE SENSOR FROZEN",
    StopReason.FROZEN_CAPACITANCE: "FAULT: CAPACITIVE SENSOR FROZEN",
    StopReason.FT_FAULT: "FAULT: FORCE SENSOR",
    StopReason.CAPACITANCE_FAULT: "FAULT: CAPACITIVE SENSOR",
    StopReason.ROBOT_FAULT: "FAULT: ROBOT",
    StopReason.ROBOT_CONNECTION: "FAULT: ROBOT CONNECTION LOST",
    StopReason.CONTROL_OVERRUN: "FAULT: CONTROL LOOP STALLED",
    StopReason.HALT_FAILED: "HALT FAILED: PRESS THE HARDWARE EMERGENCY STOP NOW",
    StopReason.ADAPTER_ERROR: "FAULT: ROBOT ADAPTER ERROR",
    StopReason.SENSOR_ERROR: "FAULT: SENSOR ERROR",
    StopReason.RECORDER_ERROR: "FAULT: RECORDING FAILED",
    StopReason.HOST_STALL: "FAULT: MACHINE OVERLOADED (THIS PROCESS WAS NOT SCHEDULED)",
    StopReason.INTERRUPTED: "SESSION INTERRUPTED",
}


@dataclass(frozen=True, slots=True)
class Glyphs:
    full: str
    empty: str
    levels: str = " ▁▂▃▄▅▆▇█"  # the sparkline's nine heights, lowest first

    @classmethod
    def for_encoding(cls, encoding: str) -> Glyphs:
        return UNICODE if "utf" in encoding.lower() else ASCII


UNICODE = Glyphs("█", "░")
ASCII = Glyphs("#", ".", " .,:-=+*#")


@dataclass(frozen=True, slots=True)
class Snapshot:
    """Everything one frame of the live view shows (read from the engine's live data)."""

    study: str
    participant: str
    session: str
    trial_no: int = 0  # the planned trial index being run (1-based); 0 before the first
    total: int = 0
    done: int = 0  # planned trials finished
    attempt: int = 0
    block: str = ""
    kind: str = ""
    method: str | None = None
    law: str | None = None
    start_height_cm: float = 0.0
    location_cm: float | None = None  # a calibration sweep: where along the arm
    phase: str = "idle"
    elapsed_s: float = 0.0
    started_t: float | None = None  # session time the attempt began (for the banner)
    distance_m: float | None = None
    range_m: float = 0.10
    delta_c: float | None = None
    force_n: float = 0.0
    force_limit_n: float = 10.0
    ee_z_m: float | None = None
    along_m: float | None = None  # how far the pull has come along the arm
    along_total_m: float | None = None
    in_contact: bool = False
    contacts: int = 0
    stop: SafetyStop | None = None
    running: bool = False
    notes_marked: int = 0
    pause_requested: bool = False
    quit_requested: bool = False
    message: str = ""
    simulated: bool = False
    glyphs: Glyphs = field(default=UNICODE)
    force_trace: tuple[float, ...] = ()  # |F| of the last seconds, oldest first
    trace_s: float = 0.0  # the seconds force_trace covers
    resumed: str = ""  # where a resumed session picked up ("" for a fresh one)
    width: int = FULL_SIZE[0]
    height: int | None = None  # rows to fit in (None: print it all, e.g. TERM=dumb)

    @property
    def small(self) -> bool:
        return self.width < FULL_SIZE[0] or (self.height or FULL_SIZE[1]) < FULL_SIZE[1]


# ---- small formatters ---------------------------------------------------------------
def bar(fraction: float, width: int, glyphs: Glyphs = UNICODE) -> str:
    """A text bar: filled then empty cells, two glyphs so it reads without colour."""
    f = 0.0 if not math.isfinite(fraction) else min(max(fraction, 0.0), 1.0)
    n = round(f * width)
    return glyphs.full * n + glyphs.empty * (width - n)


def force_state(force_n: float, limit_n: float) -> str:
    if not math.isfinite(force_n) or force_n > limit_n:
        return "OVER LIMIT"
    if force_n >= NEAR_LIMIT * limit_n:
        return "NEAR LIMIT"
    return "OK"


def bar_width(columns: int, text_w: int, most: int) -> int:
    """The widest bar (at most ``most``, at least 5 cells) that leaves ``text_w``
    columns for the words after it in a row of the live view."""
    return max(5, min(most, columns - LABEL_W - 2 - 2 - text_w))


FORCE_TEXT_W = len(" 10.0 N of 10 N  NEAR LIMIT") + 1


def force_line(force_n: float, limit_n: float, width: int = 30, glyphs: Glyphs = UNICODE) -> Text:
    state = force_state(force_n, limit_n)
    style = {"OK": "green", "NEAR LIMIT": "bold yellow", "OVER LIMIT": "bold red"}[state]
    shown = f"{force_n:5.1f}" if math.isfinite(force_n) else "  ???"
    return Text.assemble(
        ("[", "bold"),
        (bar(force_n / limit_n, width, glyphs), style),
        ("]", "bold"),
        f" {shown} N of {limit_n:g} N  ",
        (state, style if state == "OK" else f"{style} reverse"),
    )


def distance_text(distance_m: float | None, range_m: float) -> str:
    if distance_m is None:
        return "--   (no baseline yet)"
    if not math.isfinite(distance_m):
        return "??   (invalid reading)"
    if distance_m > range_m:
        return f"> {range_m * 100:.0f} cm (out of sensing range)"
    return f"{distance_m * 100:4.1f} cm"


def sparkline(values: tuple[float, ...], limit_n: float, width: int, glyphs: Glyphs) -> str:
    """|F| over time as one row of glyphs, scaled 0 … the force limit (a full cell is
    at or over the limit); the newest ``width`` values, right-aligned."""
    levels = glyphs.levels
    top = len(levels) - 1
    cells = []
    for v in values[-width:]:
        f = 1.0 if not math.isfinite(v) else min(max(v / limit_n, 0.0), 1.0)
        cells.append(levels[math.ceil(f * top) if f > 0 else 0])
    return "".join(cells).rjust(width, levels[0])


def force_value(value: float, limit_n: float) -> str:
    """A force over the limit with enough digits to read as over it (10.004, not 10.00)."""
    digits = 1
    while digits < 4 and round(value, digits) <= limit_n:
        digits += 1
    return f"{value:.{digits}f}"


def delta_c_text(delta_c: float | None) -> str:
    return "--" if delta_c is None else f"{delta_c:6.1f} counts"


def elapsed_text(seconds: float) -> str:
    seconds = max(seconds, 0.0)
    minutes, s = divmod(seconds, 60.0)
    return f"{int(minutes):02d}:{s:04.1f}"


def method_text(method: str | None, law: str | None) -> str:
    if method is None:
        return "calibration sweep"
    law_name = {"capacitive_pd": "capacitive PD", "fixed_height": "open loop, z fixed"}
    return f"{method} ({law_name.get(law or '', law or '?')})"


# ---- the parts of the screen ----------------------------------------------------------
def header(s: Snapshot) -> RenderableType:
    sim = "  [SIMULATED RIG]" if s.simulated else ""
    title = Text.assemble(
        ("trialrunner run", "bold"), f" · {s.study} · {s.participant} · {s.session}{sim}"
    )
    lines: list[RenderableType] = [title]
    if s.resumed:
        lines.append(Text(f" {s.resumed} ", style="bold reverse"))
    if s.small:
        size = f"{s.width}×{s.height}" if s.height else f"{s.width} columns"
        lines.append(
            Text(f"terminal {size}, smaller than 80×24: some lines are shortened", "italic")
        )
    if s.total:
        where = (
            Text.assemble(
                ("Trial ", "bold"),
                (f"{s.trial_no} of {s.total}", "bold"),
                f" · attempt {s.attempt}",
            )
            if s.running
            else Text("Between trials", style="bold")
        )
        done = f"] {s.done}/{s.total} done"
        width = max(5, min(30, s.width - where.cell_len - 3 - len(done)))
        lines.append(Text.assemble(where, "  [", bar(s.done / s.total, width, s.glyphs), done))
    return Group(*lines)


def stop_detail(stop: SafetyStop, limit_n: float | None) -> str:
    if stop.reason is StopReason.FORCE_LIMIT and stop.value is not None and limit_n:
        return f"|F| reached {force_value(stop.value, limit_n)} N, over the {limit_n:g} N limit"
    return stop.detail


def banner(
    stop: SafetyStop,
    started_t: float | None = None,
    limit_n: float | None = None,
    width: int = WIDTH,
) -> Panel:
    """The unmistakable stop banner: boxed, upper case, reason and detail in words."""
    title = STOP_TITLES.get(stop.reason, str(stop.reason).upper())
    when = (
        f"at t = {stop.t:.2f} s"
        if started_t is None or stop.t < started_t
        else f"{stop.t - started_t:.1f} s into the attempt"
    )
    body = Group(
        Text(f"!!  ROBOT STOPPED: {title}  !!", style="bold", justify="center"),
        Text(stop_detail(stop, limit_n), justify="center"),
        Text(
            f"{when} · the stop is latched until you acknowledge it",
            justify="center",
            style="italic",
        ),
    )
    return Panel(body, box=box.HEAVY, style="bold white on red", width=min(WIDTH, width - 2))


def where_text(s: Snapshot) -> str:
    """Where the trial starts: the height above the fist, or a sweep's place."""
    if s.kind == "calibration":
        at = "" if s.location_cm is None else f" at {s.location_cm:g} cm from the fist"
        return f"calibration sweep{at}"
    return f"{s.start_height_cm:g} cm above the fist"


def trial_lines(s: Snapshot) -> RenderableType:
    grid = Table.grid(padding=(0, 2))
    grid.add_column(style="bold", no_wrap=True)
    grid.add_column(no_wrap=True)
    grid.add_row("Block", f"{s.block} ({s.kind})")
    grid.add_row("Method", method_text(s.method, s.law))
    grid.add_row("Sweep" if s.kind == "calibration" else "Start height", where_text(s))
    return grid


def live_metrics(s: Snapshot) -> RenderableType:
    grid = Table.grid(padding=(0, 2))
    grid.add_column(style="bold", no_wrap=True, min_width=16)
    grid.add_column(no_wrap=True)
    phase = PHASES.get(s.phase, s.phase)
    grid.add_row("Phase", Text(phase, style="bold" if s.phase == "running" else ""))
    grid.add_row("Elapsed", elapsed_text(s.elapsed_s))
    grid.add_row("Distance (est.)", distance_text(s.distance_m, s.range_m))
    grid.add_row("ΔC", delta_c_text(s.delta_c))
    fw = bar_width(s.width, FORCE_TEXT_W, 30)
    grid.add_row("|F|", force_line(s.force_n, s.force_limit_n, width=fw, glyphs=s.glyphs))
    if s.force_trace:
        peak = max((v for v in s.force_trace if math.isfinite(v)), default=math.inf)
        tail = f" max {peak:4.1f} N" if math.isfinite(peak) else " max ??? N"
        width = bar_width(s.width, len(tail) + 1, 40)
        grid.add_row(
            f"|F| last {s.trace_s:.0f} s",
            Text(sparkline(s.force_trace, s.force_limit_n, width, s.glyphs) + tail),
        )
    if s.along_m is not None and s.along_total_m:
        frac = s.along_m / s.along_total_m
        aw = bar_width(s.width, len(" 00.0 of 000 cm") + 1, 20)
        grid.add_row(
            "Along the arm",
            f"[{bar(frac, aw, s.glyphs)}] {s.along_m * 100:4.1f} of {s.along_total_m * 100:.0f} cm",
        )
    z = "--" if s.ee_z_m is None or not math.isfinite(s.ee_z_m) else f"{s.ee_z_m:.3f} m"
    grid.add_row("End effector z", z)
    contact = (
        Text(" CONTACT ", style="bold reverse") if s.in_contact else Text("no contact", style="")
    )
    contact.append(f"   ({s.contacts} this attempt)")
    grid.add_row("Contact", contact)
    return grid


def flags_line(s: Snapshot) -> Text:
    parts: list[str] = []
    if s.notes_marked:
        parts.append(f"NOTES MARKED: {s.notes_marked} (typed when the robot stops)")
    if s.pause_requested:
        parts.append("PAUSE after this trial")
    if s.quit_requested:
        parts.append("END SESSION requested (you confirm after this trial)")
    if s.message:
        parts.append(s.message)
    return Text(" · ".join(parts), style="bold")


RUN_KEYS = "SPACE or Esc: HALT NOW · n: note · p: pause after trial · q: end session"
RUN_KEYS_SHORT = "SPACE/Esc: HALT · n note · p pause · q end"
PROMPT_KEYS = "Esc: halt · Ctrl-C: halt and end the session (resumable)"
PROMPT_KEYS_SHORT = "Esc: halt · Ctrl-C: halt, end (resumable)"


def keys_line(running: bool, width: int = FULL_SIZE[0]) -> Text:
    full, short = (RUN_KEYS, RUN_KEYS_SHORT) if running else (PROMPT_KEYS, PROMPT_KEYS_SHORT)
    return Text(full if len(full) <= width else short, style="reverse" if running else "dim")


def status_line(s: Snapshot) -> str:
    """One line (≤ 80 columns) of the live view, for terminals that cannot redraw."""
    contact = "CONTACT" if s.in_contact else "no contact"
    d = "--" if s.distance_m is None else f"{s.distance_m * 100:.1f} cm"
    force = f"{s.force_n:.1f}" if math.isfinite(s.force_n) else "???"
    state = force_state(s.force_n, s.force_limit_n)
    phase = PLAIN_PHASES.get(s.phase, s.phase)
    head = f"Trial {s.trial_no}/{s.total} {elapsed_text(s.elapsed_s)} {phase}"
    line = f"{head} | |F| {force} N {state} | d {d} | {contact}"
    return line if len(line) <= 80 else f"{head} | |F| {force} N {state} | {contact}"


class Fit:
    """Parts stacked top to bottom within ``height`` rows: when they do not fit, the
    ``elastic`` parts (context: the trial's description, a prompt's explanation) lose
    their last rows first; every other part (the force line, a prompt's answers, the
    stop banner) is always shown whole."""

    def __init__(self, parts: list[tuple[RenderableType, bool]], height: int | None) -> None:
        self.parts = parts
        self.height = height

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        rendered = [
            (console.render_lines(part, options, pad=False), elastic)
            for part, elastic in self.parts
        ]
        spare = sum(len(lines) for lines, _ in rendered) - (self.height or 10**9)
        for lines, elastic in reversed(rendered):
            if spare <= 0:
                break
            if elastic and lines:
                cut = min(spare, len(lines))
                del lines[len(lines) - cut :]
                spare -= cut
        for lines, _ in rendered:
            for line in lines:
                yield from line
                yield Segment.line()


def _gap(s: Snapshot) -> list[tuple[RenderableType, bool]]:
    return [(Text(""), True)]  # a blank line: the first thing to go


def live_screen(s: Snapshot) -> RenderableType:
    """The view while an attempt is running."""
    parts: list[tuple[RenderableType, bool]] = [(header(s), False), *_gap(s)]
    if s.stop is not None:
        parts.append((banner(s.stop, s.started_t, s.force_limit_n, s.width), False))
    parts += [(trial_lines(s), True), *_gap(s), (live_metrics(s), False)]
    parts += [(flags_line(s), False), (keys_line(True, s.width), False)]
    return Fit(parts, s.height)


def prompt_screen(
    s: Snapshot, prompt: RenderableType, body: RenderableType | None = None
) -> RenderableType:
    """Between trials: header, the stop banner if one is latched, the prompt (its
    ``body`` is context, shortened first on a small terminal; ``prompt`` never is)."""
    parts: list[tuple[RenderableType, bool]] = [(header(s), False), *_gap(s)]
    if s.stop is not None:
        parts.append((banner(s.stop, s.started_t, s.force_limit_n, s.width), False))
    if body is not None:
        parts.append((body, True))
    parts += [(prompt, False), *_gap(s), (flags_line(s), False)]
    parts.append((keys_line(False, s.width), False))
    return Fit(parts, s.height)
