"""The result of one attempt, as the engine saw it (the analysis recomputes from files)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from trialrunner.types import ContactEvent, SafetyStop, StopReason


@dataclass(slots=True)
class AttemptResult:
    index: int
    attempt: int
    outcome: str
    stop_reason: StopReason
    answered_by: str
    started_t: float
    ended_t: float
    x_covered_m: float
    peak_force_n: float
    contacts: list[ContactEvent] = field(default_factory=list)
    tracking_error_mean_m: float | None = None
    stop: SafetyStop | None = None
    truth_outcome: str | None = None
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "attempt": self.attempt,
            "outcome": self.outcome,
            "stop_reason": str(self.stop_reason),
            "answered_by": self.answered_by,
            "duration_s": self.ended_t - self.started_t,
            "x_covered_m": self.x_covered_m,
            "peak_force_n": self.peak_force_n,
            "contact_count": len(self.contacts),
            "tracking_error_mean_m": self.tracking_error_mean_m,
            "stop_detail": None if self.stop is None else self.stop.detail,
            "truth_outcome": self.truth_outcome,
            **({"note": self.note} if self.note else {}),  # the answer's reason, when given
        }
