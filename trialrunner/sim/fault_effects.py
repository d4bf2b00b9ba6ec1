"""How a simulated device carries out its scheduled faults (``sim/faults.py``).

``Effects`` turns one device's faults into windows on the session clock: a fault
with a duration is on from its time for that long, a counted one (``spike 30 5``:
five samples) until it has been taken that many times. The device checks
``next_t`` per sample (one comparison when nothing is due) and reads ``on``.

Garbage goes over the wire: ``RdtWire`` packs the sample into the 36-byte RDT
record the ATI box sends (``drivers/ati_rdt_wire.py``), corrupts it and hands it to
the real decoder; ``CapacitanceWire`` prints the Touch Board's DataStream frame
(``drivers/touchboard_wire.py``), puts random bytes inside it and feeds the real
parser. What the decoder accepts is what the device publishes; what it refuses is
counted as the real drivers count it (``malformed_packets``, ``malformed_lines``).
A corruption that yields a valid record (RDT has no checksum) goes through as the
real one would.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from trialrunner.drivers.ati_rdt_wire import RdtFormatError, RdtRecord, decode_packet, encode_record
from trialrunner.drivers.touchboard_wire import (
    ELECTRODES,
    DataStreamFrame,
    DataStreamParser,
    encode_frame,
)
from trialrunner.sim.faults import Fault
from trialrunner.sim.probe import Probe
from trialrunner.types import ForceSample


@dataclass(slots=True)
class _Active:
    fault: Fault
    end_t: float  # inf for counted faults
    left: int  # samples left for counted faults (-1: a duration)
    started: bool = False


class Effects:
    def __init__(self, faults: list[Fault], rate_hz: float, probe: Probe | None, device: str):
        self.pending = sorted(faults, key=lambda f: f.at_s)
        self.active: dict[str, _Active] = {}
        self.on: frozenset[str] = frozenset()
        self.rate_hz = rate_hz
        self.probe = probe
        self.device = device
        self.next_t = self.pending[0].at_s if self.pending else math.inf

    def update(self, t: float) -> None:
        """Switch on what is due at ``t``, off what has run out."""
        while self.pending and self.pending[0].at_s <= t:
            f = self.pending.pop(0)
            k = f.kind
            if k.count_arg is not None:
                n = int(f.args[k.count_arg])
                if n > 0:
                    self.active[f.command] = _Active(f, math.inf, n)
                    self._tell("fault_on", f)
            elif f.duration_s() > 0 or f.command == "drop":
                self.active[f.command] = _Active(f, f.at_s + f.duration_s(), -1)
                self._tell("fault_on", f)
        for name, a in list(self.active.items()):
            if a.left < 0 and a.end_t <= t:
                del self.active[name]
                self._tell("fault_off", a.fault)
        self._refresh()

    def _refresh(self) -> None:
        self.on = frozenset(self.active)
        ends = [a.end_t for a in self.active.values()]
        starts = [self.pending[0].at_s] if self.pending else []
        self.next_t = min([*ends, *starts], default=math.inf)

    def take(self, command: str) -> Fault | None:
        """One sample of a counted fault, if it is on (or the duration fault itself)."""
        a = self.active.get(command)
        if a is None:
            return None
        if a.left > 0:
            a.left -= 1
            if a.left == 0:
                del self.active[command]
                self._tell("fault_off", a.fault)
                self._refresh()
        return a.fault

    def starts(self, command: str) -> bool:
        """True once: the first sample the fault ``command`` is on."""
        a = self.active.get(command)
        if a is None or a.started:
            return False
        a.started = True
        return True

    def window(self, command: str) -> float | None:
        """The end time of the duration fault ``command`` if it is on."""
        a = self.active.get(command)
        return None if a is None else a.end_t

    def is_on(self, command: str, t: float) -> bool:
        """Whether ``command`` is on at ``t`` (updating first)."""
        if self.next_t <= t:
            self.update(t)
        return command in self.on

    def mark(self, command: str, what: str) -> None:
        if self.probe is not None:
            self.probe.event("device", device=self.device, command=command, what=what)

    def _tell(self, ev: str, f: Fault) -> None:
        if self.probe is not None:
            self.probe.event(ev, device=f.device, command=f.command, fault=f.text)


COUNTS_PER_UNIT = 1_000_000  # the box's default counts per N and per N·m (ATI RDT)


class RdtWire:
    """The ATI RDT wire for garbage: encode, corrupt, decode with the real codec."""

    def __init__(self, rng_key: str, name: str) -> None:
        self._rng = random.Random(f"trialrunner.sim.rdt_garbage:{rng_key}:{name}")
        self.malformed = 0
        self.records = 0

    def counters(self) -> dict[str, int]:
        return {"malformed_packets": self.malformed, "garbled_records": self.records}

    def send(self, s: ForceSample) -> list[ForceSample]:
        k = COUNTS_PER_UNIT
        counts = tuple(round(v * k) for v in (*s.force, *s.torque))
        seq = (s.sequence or 0) & 0xFFFFFFFF
        packet = bytearray(encode_record(RdtRecord(seq, seq, s.status, counts)))  # type: ignore[arg-type]
        rng = self._rng
        mode = rng.random()
        if mode < 0.2:  # a short datagram
            del packet[rng.randrange(1, len(packet)) :]
        elif mode < 0.35:  # trailing bytes: no longer whole records
            packet += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 35)))
        else:  # bytes changed in place: the decoder cannot tell (no checksum)
            for _ in range(rng.randrange(1, 5)):
                packet[rng.randrange(len(packet))] = rng.randrange(256)
        try:
            records = decode_packet(bytes(packet))
        except RdtFormatError:
            self.malformed += 1
            return []
        out = []
        for r in records:
            self.records += 1
            c = r.counts
            force = (c[0] / k, c[1] / k, c[2] / k)
            torque = (c[3] / k, c[4] / k, c[5] / k)
            out.append(ForceSample(s.t, force, torque, r.status, r.rdt_sequence))
        return out


class CapacitanceWire:
    """The Touch Board's DataStream for garbage: print the frame, corrupt, parse."""

    def __init__(self, rng_key: str, name: str, baseline: int) -> None:
        self._rng = random.Random(f"trialrunner.sim.touchboard_garbage:{rng_key}:{name}")
        self.parser = DataStreamParser()
        self.dirty = False  # a partial line may be waiting in the parser
        bval = max(0, min(1020, baseline // 4 * 4))
        self._bval = bval
        self._others = min(1023, bval)

    def counters(self) -> dict[str, int]:
        s = self.parser.stats
        return {"malformed_lines": s.malformed_lines, "discarded_groups": s.discarded_groups,
                "unknown_lines": s.unknown_lines}  # fmt: skip

    def send(self, counts: int, garbage_bytes: int) -> list[int]:
        """Frames the parser yields for one frame with ``garbage_bytes`` random bytes
        put inside (0: a clean frame, after garbage: may still be lost to the tail)."""
        fdat = (counts,) + (self._others,) * (ELECTRODES - 1)
        bval = (self._bval,) * ELECTRODES
        frame = DataStreamFrame(
            touch=(0,) * ELECTRODES, tths=(40,) * ELECTRODES, rths=(20,) * ELECTRODES,
            fdat=fdat, bval=bval, diff=tuple(b - f for b, f in zip(bval, fdat, strict=True)),
        )  # fmt: skip
        data = encode_frame(frame)
        if garbage_bytes > 0:
            rng = self._rng
            at = rng.randrange(len(data))
            noise = bytes(rng.randrange(256) for _ in range(garbage_bytes))
            data = data[:at] + noise + data[at:]
        frames = self.parser.feed(data)
        self.dirty = garbage_bytes > 0 or not frames
        return [f.fdat[0] for f in frames]
