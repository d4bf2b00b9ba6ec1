"""Per-axis effects of a sweep: one figure per axis and a short Markdown summary.

Which attempts count (the summary's rules): a success rate uses the final attempt
of each recorded ``trial``-kind trial whose outcome is a dressing result (not
aborted, faulted or interrupted), and a second one the ``demo`` trials' (a cardigan
demo caught every time is 0 %, not hidden); peak |F| uses the final attempts of
``trial`` and ``demo`` trials; tracking error those with the capacitive law, static
trials and demos apart. For an
axis, each level pools every point at that level (the other axes' levels averaged
over, a main effect), split by method; in a one-at-a-time design, only the
baseline and the points that vary that axis.

Intervals (``stats.py``): success rate, Wilson score 95 %; peak |F|, the mean of
each participant's mean with a Student t 95 % interval over participants; tracking
error likewise.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.sweep.stats import mean_ci, wilson
from trialrunner.sweep.table import Row

DPI = 130
MeanCI = tuple[float, float | None, float | None]  # mean, low, high


SCORED = ("trial", "demo")  # kinds with a dressing outcome (practice is not scored)


def success_rows(table: Sequence[Row], kind: str = "trial") -> list[Row]:
    """Final attempts of recorded ``kind`` trials with a dressing result."""
    return [
        r for r in table
        if r["final"] and r["kind"] == kind and r["recorded"] is not False
        and r["success"] is not None
    ]  # fmt: skip


def tracking_rows(table: Sequence[Row], kind: str = "trial") -> list[Row]:
    """Final capacitive-law attempts of ``kind``: static trials and arm-motion demos
    are reported apart (a moving arm is followed worse; pooled, they mean nothing)."""
    return [
        r for r in table
        if r["final"] and r["kind"] == kind and r["law"] == "capacitive_pd"
        and r["tracking_error_mean_cm"] is not None
    ]  # fmt: skip


def force_rows(table: Sequence[Row]) -> list[Row]:
    return [
        r for r in table
        if r["final"] and r["kind"] in ("trial", "demo") and r["peak_force_n"] is not None
    ]  # fmt: skip


@dataclass(frozen=True, slots=True)
class Cell:
    """One axis level × method."""

    level: Any
    method: str
    n: int  # success-rate attempts (trials)
    k: int
    rate_ci: tuple[float, float] | None
    force_n: int  # participants with a peak force
    force: MeanCI | None
    tracking: MeanCI | None  # capacitive law only, static trials
    force_stops: int
    contacts: int  # contact events over the final trial and demo attempts
    demo_n: int = 0  # success over the demos (arm-motion, other garments)
    demo_k: int = 0
    demo_rate_ci: tuple[float, float] | None = None
    demo_tracking: MeanCI | None = None  # capacitive law, demos


def _who(r: Row) -> tuple[Any, str]:
    """A simulated person: a participant of one replicate (replicates draw anew)."""
    return (r.get("replicate", 1), r["participant"])


def _sort_key(level: Any) -> tuple[int, Any]:
    return (0, level) if isinstance(level, int | float) else (1, str(level))


def _over_participants(rows: list[Row], key: str) -> MeanCI | None:
    """Mean and t interval of each participant's own mean of ``key``."""
    per: dict[tuple[Any, str], list[float]] = {}
    for r in rows:
        per.setdefault(_who(r), []).append(float(r[key]))
    means = [sum(v) / len(v) for _, v in sorted(per.items())]
    return mean_ci(means) if means else None


def axis_cells(table: Sequence[Row], column: str, points: set[int] | None = None) -> list[Cell]:
    """The cells of one axis, from the rows of ``points`` (None: every point)."""
    if points is not None:
        table = [r for r in table if r["point"] in points]
    succ, force, track = success_rows(table), force_rows(table), tracking_rows(table)
    dsucc, dtrack = success_rows(table, "demo"), tracking_rows(table, "demo")
    keys = {(r[column], r["method"]) for r in succ + dsucc + force if r["method"] is not None}
    cells = []
    for level, method in sorted(keys, key=lambda km: (_sort_key(km[0]), km[1])):

        def here(rows: list[Row], level: Any = level, method: str = method) -> list[Row]:
            return [r for r in rows if r[column] == level and r["method"] == method]

        s, f, ds = here(succ), here(force), here(dsucc)
        k = sum(1 for r in s if r["success"])
        dk = sum(1 for r in ds if r["success"])
        cells.append(
            Cell(
                level, method, len(s), k, wilson(k, len(s)) if s else None,
                len({_who(r) for r in f}),
                _over_participants(f, "peak_force_n"),
                _over_participants(here(track), "tracking_error_mean_cm"),
                sum(1 for r in f if r["stop_reason"] == "force_limit"),
                sum(int(r["contact_count"] or 0) for r in f),
                len(ds), dk, wilson(dk, len(ds)) if ds else None,
                _over_participants(here(dtrack), "tracking_error_mean_cm"),
            )
        )  # fmt: skip
    return cells


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def require_matplotlib() -> None:
    from trialrunner.errors import InputError

    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise InputError("sweep figures need matplotlib: pip install -e '.[figures]'") from None


def _x(levels: list[Any]) -> tuple[list[float], list[str] | None]:
    """Numeric levels on a numeric axis; anything else at positions 0, 1, …, labelled."""
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in levels):
        return [float(v) for v in levels], None
    return list(range(len(levels))), [str(v) for v in levels]


def _means(ax: Any, points: list[tuple[float, MeanCI | None]], label: str) -> None:
    shown = [(x, m) for x, m in points if m is not None]
    if not shown:
        return
    xs = [x for x, _ in shown]
    ys = [m[0] for _, m in shown]
    lo = [max(0.0, m[0] - m[1]) if m[1] is not None else 0.0 for _, m in shown]
    hi = [max(0.0, m[2] - m[0]) if m[2] is not None else 0.0 for _, m in shown]
    ax.errorbar(xs, ys, yerr=[lo, hi], marker="o", capsize=3, label=label)


def _rates(
    ax: Any, cells: list[tuple[float, int, int, tuple[float, float] | None]], label: str,
    ls: str = "-",
) -> None:  # fmt: skip
    shown = [(x, k, n, ci) for x, k, n, ci in cells if ci is not None]
    if not shown:
        return
    x = [s[0] for s in shown]
    y = [k / n for _, k, n, _ in shown]
    # max(0, …): at 0 % the Wilson bound is 0 up to rounding (2.8e-17)
    lo = [max(0.0, y_ - s[3][0]) for y_, s in zip(y, shown, strict=True)]
    hi = [max(0.0, s[3][1] - y_) for y_, s in zip(y, shown, strict=True)]
    ax.errorbar(x, y, yerr=[lo, hi], marker="o", capsize=3, label=label, ls=ls)


def axis_figure(cells: list[Cell], column: str, force_limit_n: float | None, path: Path) -> Path:
    plt = _pyplot()
    fig, (ax1, ax2, ax3) = plt.subplots(1, 3, figsize=(14, 4))
    levels = sorted({c.level for c in cells}, key=_sort_key)
    xs, labels = _x(levels)
    where = dict(zip(levels, xs, strict=True))
    for method in sorted({c.method for c in cells}):
        mine = [c for c in cells if c.method == method]
        _rates(ax1, [(where[c.level], c.k, c.n, c.rate_ci) for c in mine], method)
        _rates(ax1, [(where[c.level], c.demo_k, c.demo_n, c.demo_rate_ci) for c in mine],
               f"{method} (demos)", ls="--")  # fmt: skip
        _means(ax2, [(where[c.level], c.force) for c in mine], method)
        _means(ax3, [(where[c.level], c.tracking) for c in mine], f"{method} (trials)")
        _means(ax3, [(where[c.level], c.demo_tracking) for c in mine], f"{method} (demos)")
    ax1.set_ylim(-0.03, 1.03)
    ax1.set_ylabel("success rate (final attempts)")
    ax1.set_title("success, Wilson 95 % interval")
    ax2.set_ylabel("peak |F| (N), mean of participants")
    ax2.set_title("peak |F|, t 95 % interval over participants")
    ax3.set_ylabel("tracking error |d − d_desired| (cm)")
    ax3.set_title("capacitive tracking, t 95 % interval")
    if force_limit_n is not None:
        ax2.axhline(force_limit_n, color="red", lw=1, ls="--", label=f"limit {force_limit_n:g} N")
    for ax in (ax1, ax2, ax3):
        ax.set_xlabel(column)
        if labels is not None:
            ax.set_xticks(xs, labels)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _pct(c: Cell, demos: bool = False) -> str:
    k, n, ci = (c.demo_k, c.demo_n, c.demo_rate_ci) if demos else (c.k, c.n, c.rate_ci)
    if ci is None:
        return "–"
    lo, hi = ci
    return f"{100 * k / n:.0f} % ({k}/{n}) [{100 * lo:.0f}–{100 * hi:.0f}]"


def _mean(m: MeanCI | None) -> str:
    if m is None:
        return "–"
    mean, lo, hi = m
    return f"{mean:.2f}" + ("" if lo is None or hi is None else f" [{lo:.2f}–{hi:.2f}]")


def _show(v: Any) -> str:
    return json.dumps(v) if isinstance(v, list | bool) else str(v)


def figure_name(column: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in column) + ".png"


def markdown(
    header: dict[str, Any], table: Sequence[Row], axis_columns: Sequence[str],
    cells: dict[str, list[Cell]],
) -> str:  # fmt: skip
    lines = [f"# Sweep {header['id']}" + (f": {header['title']}" if header["title"] else ""), ""]
    lines += [f"- {k}: {v}" for k, v in header["facts"].items()]
    lines += [
        "",
        "Success: final attempts of recorded `trial` trials with a dressing outcome, and "
        "apart from them of the `demo` trials (arm-motion demos, other garments), "
        "Wilson score 95 % interval in brackets (attempts treated as independent, "
        "though each participant contributes several: too narrow; `power:` gives "
        "participant-clustered intervals). "
        "Peak |F|: final `trial` and `demo` attempts, the mean of each participant's "
        "mean, Student t 95 % interval over participants in brackets; tracking error "
        "likewise, over the final capacitive-law attempts, static `trial`s and `demo`s "
        "apart (mean |d − d_desired| after settling; open loop has no set point). Each "
        "level pools every point at that level. The same simulated participants run at "
        "every point of a replicate.",
        "",
    ]
    for column in axis_columns:
        lines += [f"## {column}", "", f"![{column}](figures/{figure_name(column)})", ""]
        lines += [f"| {column} | method | success, trials | success, demos "
                  "| peak \\|F\\| (N) | tracking, trials (cm) | tracking, demos (cm) "
                  "| force stops | contacts |", "|" + " --- |" * 9]  # fmt: skip
        lines += [
            f"| {_show(c.level)} | {c.method} | {_pct(c)} | {_pct(c, demos=True)} "
            f"| {_mean(c.force)} | {_mean(c.tracking)} | {_mean(c.demo_tracking)} "
            f"| {c.force_stops} | {c.contacts} |"
            for c in cells[column]
        ]
        lines.append("")
    succ, force = success_rows(table) + success_rows(table, "demo"), force_rows(table)
    methods = sorted({r["method"] for r in succ})
    lines += ["## Points", "",
              "Success by method at each point (final trial and demo attempts).", "",
              "| point | " + " | ".join([*axis_columns, *methods]) + " | force stops |",
              "|" + " --- |" * (len(axis_columns) + len(methods) + 2)]  # fmt: skip
    for point in sorted({r["point"] for r in table}):
        first = next(r for r in table if r["point"] == point)
        rates = []
        for m in methods:
            s = [r for r in succ if r["point"] == point and r["method"] == m]
            k = sum(1 for r in s if r["success"])
            rates.append(f"{100 * k / len(s):.0f} % ({k}/{len(s)})" if s else "–")
        stops = sum(1 for r in force if r["point"] == point and r["stop_reason"] == "force_limit")
        values = " | ".join([*(_show(first[c]) for c in axis_columns), *rates])
        lines.append(f"| {point} | {values} | {stops} |")
    return "\n".join(lines) + "\n"
