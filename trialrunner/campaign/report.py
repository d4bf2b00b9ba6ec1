"""The campaign's table by fault kind, and one reproduce line per violation.

Per kind: sessions, how many the fault reached (its effect switched on before the
session ended), how many of those halted, the delay from onset to the first stop
(p50, p99, max) against the detector's window, commands that reached the arm after
a latched stop, lost or duplicated attempts, sessions resumed and completed, and
violations. ``none`` is the control sessions (no fault).
"""

from __future__ import annotations

import math
from collections import defaultdict
from typing import Any


def _pct(values: list[float], q: float) -> float | None:
    if not values:
        return None
    s = sorted(values)
    return s[min(len(s) - 1, max(0, math.ceil(q * len(s)) - 1))]


def _kind(row: dict[str, Any]) -> str:
    faults = row.get("faults") or []
    if not faults:
        return "none"
    return " ".join(str(faults[0]).split()[1:3])


def table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by[_kind(r)].append(r)
    out = []
    for kind in sorted(by):
        group = by[kind]
        checked = [r["fault_checks"][0] for r in group if r.get("fault_checks")]
        reached = [f for f in checked if f["reached"]]
        halted = [f for f in reached if f["halted"]]
        delays = [float(f["delay_s"]) for f in halted if f["delay_s"] is not None]
        windows = {f["window_s"] for f in checked if f["window_s"] is not None}
        out.append(
            {
                "kind": kind,
                "sessions": len(group),
                "reached": len(reached),
                "halted": len(halted),
                "delay_p50_s": _pct(delays, 0.5),
                "delay_p99_s": _pct(delays, 0.99),
                "delay_max_s": max(delays) if delays else None,
                "window_s": max(windows) if windows else None,
                "commands_after_stop": sum(int(r.get("commands_after_stop", 0)) for r in group),
                "lost_attempts": sum(
                    int(r.get("lost_attempts", 0)) + int(r.get("duplicate_attempts", 0))
                    for r in group
                ),
                "resumed": sum(1 for r in group if r.get("resumed")),
                "resumed_complete": sum(1 for r in group if r.get("resumed") and r.get("complete")),
                "violations": sum(1 for r in group if r.get("violations")),
            }
        )
    return out


def violations(rows: list[dict[str, Any]]) -> list[tuple[dict[str, Any], str]]:
    return [(r, str(v)) for r in rows for v in r.get("violations") or []]


def _f(v: float | None) -> str:
    return "–" if v is None else f"{v:.3f}"


def markdown(rows: list[dict[str, Any]]) -> str:
    head = (
        "| fault kind | sessions | reached | halted | delay p50 / p99 / max (s) | window (s) "
        "| commands after stop | lost attempts | resumed (completed) | sessions with "
        "violations |\n| --- | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: | ---: |"
    )
    lines = [head]
    for t in table(rows):
        lines.append(
            f"| {t['kind']} | {t['sessions']} | {t['reached']} | {t['halted']} | "
            f"{_f(t['delay_p50_s'])} / {_f(t['delay_p99_s'])} / {_f(t['delay_max_s'])} | "
            f"{_f(t['window_s'])} | {t['commands_after_stop']} | {t['lost_attempts']} | "
            f"{t['resumed']} ({t['resumed_complete']}) | {t['violations']} |"
        )
    return "\n".join(lines)


def violation_lines(rows: list[dict[str, Any]]) -> list[str]:
    """One line per violation: session, what, and the command that reproduces it."""
    return [f"s{int(r['number']):05d} {v}\n    {r.get('repro', '')}" for r, v in violations(rows)]
