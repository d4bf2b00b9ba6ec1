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
NARROW = 60  # below this many columns: short labels, a compact stop banner
MIN_WIDTH = 30  # below this, nothing essential fits: "terminal too small"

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
    factors: str = ""  # a format /2 trial's factor values, e.g. "distance 10 · side right"
    clock: str = ""  # the wall clock, HH:MM:SS
    run_s: float | None = None  # how long this run of the session has been going
    left_s: float | None = None  # an estimate of the time the remaining trials take
    stop_at: str = ""  # when the latched stop happened, wall clock HH:MM:SS
    prompt_kind: str = "choice"  # "choice", "text" (space types) or "field" (Esc backs out)
    width: int = FULL_SIZE[0]
    height: int | None = None  # rows to fit in (None: print it all, e.g. TERM=dumb)

    @property
    def small(self) -> bool:
        return self.width < FULL_SIZE[0] or (self.height or FULL_SIZE[1]) < FULL_SIZE[1]

    @property
    def narrow(self) -> bool:
        """Too narrow for the label column and the long forms of lines."""
        return self.width < NARROW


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


# ---- layout by priority ---------------------------------------------------------------
# Every part of a screen has a priority: KEEP parts (the halt line, |F| with its word,
# the stop banner, the options of the prompt on screen, trial, method and start
# height) are never dropped; the others go, highest number first, when the terminal
# is too low. Below the size that shows every KEEP part the screen says "terminal too
# small" and how to halt (the halt keys work on every screen: the key thread acts).
KEEP, HIGH, MID, LOW, SPARE = 0, 1, 2, 3, 4
Part = tuple[RenderableType, int]


class Ranked:
    """Parts with priorities, shown in order (a prompt's body: the screen drops its low
    parts first on a small terminal)."""

    def __init__(self, parts: list[Part]) -> None:
        self.parts = parts

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        for part, _ in self.parts:
            yield part


class Either:
    """The long text where it fits on one line, else the short one."""

    def __init__(self, long: Text, short: Text) -> None:
        self.long = long
        self.short = short

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        yield self.long if self.long.cell_len <= options.max_width else self.short


def header(s: Snapshot) -> list[Part]:
    sim = ("  [SIMULATED]" if s.narrow else "  [SIMULATED RIG]") if s.simulated else ""
    where = f" · {s.participant}" if s.narrow else f" · {s.study} · {s.participant} · {s.session}"
    parts: list[Part] = [(Text.assemble(("trialrunner run", "bold"), where + sim), KEEP)]
    if s.resumed:
        parts.append((Text(f" {s.resumed} ", style="bold reverse"), MID))
    if s.small:
        size = f"{s.width}×{s.height}" if s.height else f"{s.width} columns"
        said = "" if s.narrow else ": less important lines are left out"
        parts.append((Text(f"terminal {size}, smaller than 80×24{said}", "italic"), KEEP))
    if s.total:
        parts.append((progress(s), KEEP if s.running else MID))
    times = clock_text(s)
    if times:
        parts.append((Text(times), MID))
    return parts


def progress(s: Snapshot) -> Text:
    where = (
        Text.assemble(
            ("Trial ", "bold"), (f"{s.trial_no} of {s.total}", "bold"), f" · attempt {s.attempt}"
        )
        if s.running
        else Text("Between trials", style="bold")
    )
    done = f"] {s.done}/{s.total} done"
    room = s.width - where.cell_len - 3 - len(done)
    if room < 5:  # no room for a bar: the count alone
        return Text.assemble(where, f" · {s.done}/{s.total} done")
    width = min(30, room)
    return Text.assemble(where, "  [", bar(s.done / s.total, width, s.glyphs), done)


def clock_text(s: Snapshot) -> str:
    """The wall clock, how long this run has gone, and about how long is left."""
    parts = []
    if s.clock:
        parts.append(s.clock)
    if s.run_s is not None:
        parts.append(f"session {_hms(s.run_s)}")
    if s.left_s is not None:
        parts.append(f"about {max(1, round(s.left_s / 60))} min left at this pace")
    return " · ".join(parts)


def _hms(seconds: float) -> str:
    minutes, sec = divmod(int(max(seconds, 0.0)), 60)
    hours, minutes = divmod(minutes, 60)
    return f"{hours}:{minutes:02d}:{sec:02d}"


def stop_detail(stop: SafetyStop, limit_n: float | None) -> str:
    if stop.reason is StopReason.FORCE_LIMIT and stop.value is not None and limit_n:
        return f"|F| reached {force_value(stop.value, limit_n)} N, over the {limit_n:g} N limit"
    return stop.detail


def banner(
    stop: SafetyStop,
    started_t: float | None = None,
    limit_n: float | None = None,
    width: int = WIDTH,
    *,
    at: str = "",
    compact: bool = False,
) -> RenderableType:
    """The unmistakable stop banner: boxed, upper case, reason and detail in words
    (``compact``: the same words without the box, for a small terminal). "s into the
    attempt" only with ``started_t`` of the attempt the stop ended; else the clock."""
    title = STOP_TITLES.get(stop.reason, str(stop.reason).upper())
    if started_t is not None and stop.t >= started_t:
        when = f"{stop.t - started_t:.1f} s into the attempt"
    else:
        when = f"at {at}" if at else f"at t = {stop.t:.2f} s"
    latched = "the stop is latched until you acknowledge it"
    if compact:
        return Group(
            Text(f"!! ROBOT STOPPED: {title} !!", style="bold reverse"),
            Text(stop_detail(stop, limit_n), style="bold"),
            Text(f"{when} · latched until acknowledged", style="italic"),
        )
    body = Group(
        Text(f"!!  ROBOT STOPPED: {title}  !!", style="bold", justify="center"),
        Text(stop_detail(stop, limit_n), justify="center"),
        Text(f"{when} · {latched}", justify="center", style="italic"),
    )
    return Panel(body, box=box.HEAVY, style="bold white on red", width=min(WIDTH, width - 2))


def stop_banner(s: Snapshot) -> RenderableType:
    assert s.stop is not None
    started = s.started_t if s.running else None  # between trials: when, by the clock
    compact = s.narrow or (s.height is not None and s.height < 20)
    return banner(s.stop, started, s.force_limit_n, s.width, at=s.stop_at, compact=compact)


def where_text(s: Snapshot) -> str:
    """Where the trial starts: the height above the fist, or a sweep's place."""
    if s.kind == "calibration":
        at = "" if s.location_cm is None else f" at {s.location_cm:g} cm from the fist"
        return f"calibration sweep{at}"
    return f"{s.start_height_cm:g} cm above the fist"


def row(label: str, value: RenderableType, s: Snapshot | None = None) -> Table:
    """One labelled row; on a wide terminal the labels line up in one column."""
    grid = Table.grid(padding=(0, 2))
    narrow = s is not None and s.narrow
    grid.add_column(style="bold", no_wrap=True, min_width=0 if narrow else LABEL_W)
    grid.add_column(no_wrap=not narrow)
    grid.add_row(label, value)
    return grid


def trial_lines(s: Snapshot) -> list[Part]:
    parts: list[Part] = [
        (row("Block", f"{s.block} ({s.kind})", s), LOW),
        (row("Method", method_text(s.method, s.law), s), KEEP),
        (row("Sweep" if s.kind == "calibration" else "Start height", where_text(s), s), KEEP),
    ]
    if s.factors:
        parts.append((row("Factors", s.factors, s), HIGH))
    return parts


def force_row(s: Snapshot) -> RenderableType:
    if not s.narrow:
        fw = bar_width(s.width, FORCE_TEXT_W, 30)
        return row("|F|", force_line(s.force_n, s.force_limit_n, width=fw, glyphs=s.glyphs))
    fw = max(5, min(30, s.width - 4 - FORCE_TEXT_W - 2))
    line = Text("|F| ", style="bold")
    line.append_text(force_line(s.force_n, s.force_limit_n, width=fw, glyphs=s.glyphs))
    return line


def live_metrics(s: Snapshot) -> list[Part]:
    phase = PHASES.get(s.phase, s.phase)
    parts: list[Part] = [
        (row("Phase", Text(phase, style="bold" if s.phase == "running" else ""), s), HIGH),
        (row("Elapsed", elapsed_text(s.elapsed_s), s), HIGH),
        (row("Distance (est.)", distance_text(s.distance_m, s.range_m), s), MID),
        (row("ΔC", delta_c_text(s.delta_c), s), LOW),
        (force_row(s), KEEP),
    ]
    if s.force_trace:
        peak = max((v for v in s.force_trace if math.isfinite(v)), default=math.inf)
        tail = f" max {peak:4.1f} N" if math.isfinite(peak) else " max ??? N"
        width = bar_width(s.width, len(tail) + 1, 40)
        trace = Text(sparkline(s.force_trace, s.force_limit_n, width, s.glyphs) + tail)
        parts.append((row(f"|F| last {s.trace_s:.0f} s", trace, s), LOW))
    if s.along_m is not None and s.along_total_m:
        frac = s.along_m / s.along_total_m
        aw = bar_width(s.width, len(" 00.0 of 000 cm") + 1, 20)
        along = (
            f"[{bar(frac, aw, s.glyphs)}] {s.along_m * 100:4.1f} of {s.along_total_m * 100:.0f} cm"
        )
        parts.append((row("Along the arm", along, s), LOW))
    z = "--" if s.ee_z_m is None or not math.isfinite(s.ee_z_m) else f"{s.ee_z_m:.3f} m"
    parts.append((row("End effector z", z, s), SPARE))
    contact = (
        Text(" CONTACT ", style="bold reverse") if s.in_contact else Text("no contact", style="")
    )
    contact.append(f"   ({s.contacts} this attempt)")
    parts.append((row("Contact", contact, s), MID))
    return parts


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
# between trials, by what the prompt on screen does with Space and Esc
PROMPT_KEYS = {
    "choice": ("Space or Esc: halt · Ctrl-C: halt and end the session (resumable)",
               "Space or Esc: halt · Ctrl-C: end (resumable)"),
    "text": ("Esc: halt and cancel the entry (Space types) · Ctrl-C: end (resumable)",
             "Esc: halt, cancel entry · Ctrl-C: end"),
    "field": ("Space: halt · Esc: halt, back out of this answer · Ctrl-C: end (resumable)",
              "Space: halt · Esc: halt, back out · Ctrl-C: end"),
}  # fmt: skip
TINY_KEYS = {"run": "SPACE or Esc: HALT", "choice": "Space/Esc: halt", "text": "Esc: halt",
             "field": "Space/Esc: halt"}  # fmt: skip


def keys_line(running: bool, width: int = FULL_SIZE[0], kind: str = "choice") -> Text:
    full, short = (
        (RUN_KEYS, RUN_KEYS_SHORT) if running else PROMPT_KEYS.get(kind, PROMPT_KEYS["choice"])
    )
    tiny = TINY_KEYS["run" if running else kind]
    text = next((t for t in (full, short) if len(t) <= width), tiny)
    return Text(text, style="reverse" if running else "dim")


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


def too_small(s: Snapshot) -> RenderableType:
    size = f"{s.width}×{s.height}" if s.height else f"{s.width} columns"
    return Group(
        Text(f"TERMINAL TOO SMALL ({size})", style="bold reverse"),
        Text("Enlarge it to see the session.", style="bold"),
        Text("SPACE or Esc: HALT (works now)", style="bold reverse"),
    )


class Fit:
    """Parts stacked top to bottom within ``height`` rows: when they do not fit, the
    highest-numbered priority loses its last rows first; KEEP parts are always shown
    whole, and when even they do not fit the screen says "terminal too small"."""

    def __init__(
        self, parts: list[Part], height: int | None, small: RenderableType | None = None
    ) -> None:
        self.parts = parts
        self.height = height
        self.small = small  # shown instead when the KEEP parts do not fit

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        if self.small is not None and options.max_width < MIN_WIDTH:
            yield from console.render(self.small, options)
            return
        rendered = [
            (console.render_lines(part, options, pad=False), rank) for part, rank in self.parts
        ]
        spare = sum(len(lines) for lines, _ in rendered) - (self.height or 10**9)
        for rank in sorted({r for _, r in rendered if r != KEEP}, reverse=True):
            for lines, r in reversed(rendered):
                if spare <= 0:
                    break
                if r == rank and lines:
                    cut = min(spare, len(lines))
                    del lines[len(lines) - cut :]
                    spare -= cut
        if spare > 0 and self.small is not None:
            yield from console.render(self.small, options)
            return
        for lines, _ in rendered:
            for line in lines:
                yield from line
                yield Segment.line()


def _gap() -> Part:
    return (Text(""), SPARE)  # a blank line: among the first things to go


def _body(body: RenderableType) -> list[Part]:
    if isinstance(body, Ranked):
        return list(body.parts)
    return [(body, LOW)]


def live_screen(s: Snapshot) -> RenderableType:
    """The view while an attempt is running."""
    parts: list[Part] = [*header(s), _gap()]
    if s.stop is not None:
        parts.append((stop_banner(s), KEEP))
    parts += [*trial_lines(s), _gap(), *live_metrics(s)]
    parts += [(flags_line(s), HIGH), (keys_line(True, s.width), KEEP)]
    return Fit(parts, s.height, too_small(s))


def prompt_screen(
    s: Snapshot, prompt: RenderableType, body: RenderableType | None = None
) -> RenderableType:
    """Between trials: header, the stop banner if one is latched, the prompt (its
    ``body`` is context, shortened first on a small terminal; ``prompt`` never is)."""
    parts: list[Part] = [*header(s), _gap()]
    if s.stop is not None:
        parts.append((stop_banner(s), KEEP))
    if body is not None:
        parts += _body(body)
    parts += [(prompt, KEEP), _gap(), (flags_line(s), HIGH)]
    parts.append((keys_line(False, s.width, s.prompt_kind), KEEP))
    return Fit(parts, s.height, too_small(s))
