"""Drawing each campaign session: participant, seed and faults, from (seed, number).

Session ``k``'s draw depends only on the campaign's seed, its fault list and ``k``,
so a campaign resumed or run again (on any executor) draws the same sessions, and
one session can be run alone with the same faults (``repro``).
"""

from __future__ import annotations

import random
import shlex
from dataclasses import dataclass
from pathlib import Path

from trialrunner.campaign.model import Campaign, FaultDraw
from trialrunner.sim.faults import HALT_FAULTS, KINDS, FaultKind

# default durations per kind: around each detector's window, so both sides of it
# are drawn (a freeze shorter than the frozen window must not halt; a longer one must)
DEFAULT_DURATION: dict[str, tuple[float, float]] = {
    "ati-rdt freeze": (0.05, 2.0), "ati-rdt disconnect": (0.02, 3.0),
    "ati-rdt status": (0.01, 0.05), "ati-rdt spike": (0.01, 0.03),
    "ati-rdt garbage": (0.01, 0.5), "touchboard freeze": (0.5, 4.0),
    "touchboard pause": (0.05, 3.0), "touchboard disconnect": (0.1, 5.0),
    "touchboard garbage": (0.01, 0.5), "touchboard spike": (0.01, 0.1),
    "rosbridge drop": (0.1, 3.0), "rosbridge silence": (0.1, 3.0),
    "rosbridge freeze": (0.1, 3.0), "rosbridge ignore": (0.5, 5.0),
    "rosbridge fault": (0.05, 1.0), "rosbridge block": (0.05, 1.0),
    "rosbridge refuse": (0.5, 3.0), "rosbridge hang": (0.3, 2.0),
    "session recorder": (0.05, 1.0), "session disk-full": (0.05, 1.0),
}  # fmt: skip
DEFAULT_MAGNITUDE = {"ati-rdt spike": (20.0, 200.0), "touchboard spike": (20.0, 300.0)}
RATE_HZ = 100.0  # counted faults (samples) are drawn as durations at the sim rig's rate


@dataclass(frozen=True, slots=True)
class SessionSpec:
    """One campaign session: enough to run it anywhere and to run it again."""

    number: int  # 1-based, in the campaign
    participant: int
    seed: int
    faults: tuple[str, ...]
    protocol: Path
    rig: Path
    out: Path  # the campaign's output folder

    @property
    def folder(self) -> Path:
        return self.out / "sessions" / f"s{self.number:05d}"

    def kinds(self) -> list[str]:
        return [" ".join(f.split()[1:3]) for f in self.faults]

    def repro(self) -> str:
        """One line that runs this session exactly again, with the checks."""
        out = f"repro-s{self.number:05d}"
        words = ["trialrunner", "dry-run", str(self.protocol), "--rig", str(self.rig),
                 "--participant", f"SIM{self.participant:02d}", "--seed", str(self.seed),
                 "--workers", "1", "--check", "--out", out]  # fmt: skip
        for f in self.faults:
            words += ["--fault", f]
        line = shlex.join(words)
        if any(k in ("session kill", "session interrupt") for k in self.kinds()):
            line += f" ; trialrunner resume {out}/*/SIM{self.participant:02d}/session-01"
        return line


def _draws(c: Campaign) -> list[FaultDraw]:
    return list(c.faults) or [FaultDraw(kind=k) for k in KINDS]


def _fault(kind: FaultKind, d: FaultDraw, at: float, rng: random.Random) -> list[str]:
    lo, hi = d.duration_s or DEFAULT_DURATION.get(kind.name, (0.1, 1.0))
    duration = round(rng.uniform(lo, hi), 3)
    args: list[str] = []
    if kind.name in DEFAULT_MAGNITUDE:
        mlo, mhi = d.magnitude or DEFAULT_MAGNITUDE[kind.name]
        size = rng.uniform(mlo, mhi)
        args.append(str(round(size)) if kind.device == "touchboard" else f"{round(size, 1):g}")
    if kind.duration_arg is not None:
        args.append(f"{duration:g}")
    elif kind.count_arg is not None:
        if kind.name == "ati-rdt status":
            args.append("0x80000000")
        elif kind.name == "touchboard garbage":
            args.append(str(rng.randrange(1, 61)))
        args.append(str(max(1, round(duration * RATE_HZ))))
    out = [" ".join([f"{at:g}", kind.device, kind.command, *args])]
    if kind.name in HALT_FAULTS:  # a halt must be asked while it is on: a force stop
        out.append(f"{round(at + min(0.1, duration / 2), 3):g} ati-rdt spike 40")
    return out


def draw_session(c: Campaign, number: int, out: Path) -> SessionSpec:
    rng = random.Random(f"trialrunner.campaign:{c.seed}:{number}")
    participant = 1 + rng.randrange(c.participants)
    seed = rng.randrange(2**31)
    faults: list[str] = []
    if rng.random() >= c.control_fraction:
        draws = _draws(c)
        weights = [d.weight for d in draws]
        for _ in range(c.faults_per_session):
            d = rng.choices(draws, weights)[0]
            at = round(rng.uniform(*c.at_s), 2)
            faults += _fault(KINDS[d.kind], d, at, rng)
    return SessionSpec(number, participant, seed, tuple(faults), c.protocol, c.rig, out)
