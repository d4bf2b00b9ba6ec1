"""Simulated devices: the robot, the Touch Board and the F/T sensor of the sim rig.

They implement the same interfaces as the real drivers (``devices/base.py``) and
are registered as the ``sim`` backend of each role. Each is constructed
``Cls(name, params, context)`` with ``context = SimContext(clock, world)`` and the
rig's ``params`` (validated here; unknown keys are errors).

Sensors publish on their own schedule. On a ``SimClock`` they schedule one event
per sample (``clock.schedule``), rescheduling from the event; on any other clock
a reader thread waits for each sample time. Sample k of a sensor at rate r is at
k/r on the session clock (devices at the same rate sample together, so the world
advances once for both).

- ``SimCapacitiveSensor``: ``CapacitanceFrame(t, raw_counts=FDAT)`` per frame
  (``sensing.py`` for the counts).
- ``SimForceTorqueSensor``: untared ``ForceSample`` (N, N·m, robot frame) = the
  world's wrench + this sensor's bias (up to ±2 N per axis and ±0.1 N·m, drawn
  per sensor: the offset an ATI Mini45 shows some time after its last bias; the
  host tares) + white noise (0.05 N, 0.002 N·m s.d.; the Mini45's resolution
  is 1/16 N) and a ``sequence`` counter.
- ``SimRobot``: forwards targets to the world's manipulator; ``pose()`` is the
  measured pose; ``halt()`` holds the measured position at once. Every target is
  kept in ``commands`` as ``(t, target)`` and every halt time in ``halts``.

Fault injection for stop-path tests (times on the session clock):
``SimForceTorqueSensor.inject("stop" | "spike" | "error", at_t, value)``,
``SimCapacitiveSensor.inject("stop" | "error" | "freeze", at_t)``,
``SimRobot.inject("error", at_t)``. Scheduled faults of a dry run (``--fault``, a
campaign) come in the context (``SimContext.faults``, ``sim/faults.py``): each
device applies its own as a window on the session clock (``fault_effects.py``) and
tells the probe (``sim/probe.py``) when the effect switches on and off, and the
robot tells it every command and halt it received.
"""

from __future__ import annotations

import math
import random
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from trialrunner.clock import Clock, SimClock
from trialrunner.devices.base import (
    CapacitiveSensor,
    DeviceError,
    ForceTorqueSensor,
    RobotAdapter,
    RobotConnectionError,
    RobotFault,
)
from trialrunner.errors import InputError
from trialrunner.sim import sensing
from trialrunner.sim.fault_effects import CapacitanceWire, Effects, RdtWire
from trialrunner.sim.faults import FaultPlan
from trialrunner.sim.noise import Ar1Noise, GaussianStream
from trialrunner.sim.probe import Probe
from trialrunner.sim.world import SimWorld
from trialrunner.types import CapacitanceFrame, ForceSample, Pose, new_tuple


@dataclass(frozen=True, slots=True)
class SimContext:
    clock: SimClock | Clock
    world: SimWorld
    faults: FaultPlan | None = None  # scheduled faults (dry-run --fault, campaigns)
    probe: Probe | None = None  # where the devices report what really happened


def _effects(ctx: SimContext, device: str, rate_hz: float) -> Effects:
    plan = ctx.faults.of(device) if ctx.faults is not None else []
    return Effects(plan, rate_hz, ctx.probe, device)


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


# Unset (None) parameters take the simulation constants (``sim/constants.py``); a rig
# that sets one overrides the constant for its sensor.
class CapacitiveParams(_Params):
    rate_hz: float = Field(100.0, gt=0, le=1000)
    baseline_counts: float | None = Field(None, ge=100, le=1000)
    noise_counts: float | None = Field(None, ge=0, le=20)
    alpha_m: float | None = Field(None, gt=0)
    beta_counts: float | None = Field(None, gt=0)


class ForceTorqueParams(_Params):
    rate_hz: float = Field(100.0, gt=0, le=10000)
    noise_n: float | None = Field(None, ge=0, le=5)
    noise_nm: float | None = Field(None, ge=0, le=1)
    bias_n: float | None = Field(None, ge=0, le=50, description="Scale of the untared offset (N).")


_LEVEL = Pose._field_defaults["orientation"]  # Pose((x, y, z))'s orientation, that object


# round(v) (half to even) as a float, without round()'s call and int (~4x cheaper; 9
# values a tick): adding and taking off 1.5·2⁵² leaves v rounded to an integer, half
# to even (IEEE doubles round to nearest, ties to even), exactly for |v| < 2⁵¹. The hot
# paths spell it out, and give anything else (NaN, inf, huge) to round() itself.
# tests/sim/test_sim_devices.py pins it to round().
_RINT = 1.5 * 2.0**52
_RINT_MAX = 2.0**51


def _or(value: float | None, default: float) -> float:
    return default if value is None else value


class RobotParams(_Params):
    pass


def _params(model: type[_Params], name: str, params: dict[str, Any]) -> Any:
    try:
        return model.model_validate(params)
    except ValidationError as exc:
        msgs = "; ".join(
            f"params.{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in exc.errors()
        )
        raise InputError(f"sim device {name!r}: {msgs}") from exc


def _context(context: object) -> SimContext:
    if not isinstance(context, SimContext):
        raise DeviceError("simulated devices need a SimContext(clock, world)")
    return context


class _Sampler:
    """Calls ``fire(t)`` at k/rate on the clock until stopped (events or a thread)."""

    def __init__(self, clock: Clock, rate_hz: float, fire: Callable[[float], bool]) -> None:
        self.clock = clock
        self.period = 1.0 / rate_hz
        self.fire = fire  # returns False to stop sampling
        self._gen = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._gen += 1
        k = math.floor(self.clock.now() / self.period) + 1
        if isinstance(self.clock, SimClock):
            self._schedule_from(k, self._gen, self.clock)
        else:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, args=(k,), daemon=True)
            self._thread.start()

    def stop(self) -> None:
        self._gen += 1
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self._thread = None

    def _schedule_from(self, k0: int, gen: int, clock: SimClock) -> None:
        """One event per sample; the event reschedules itself until stopped."""
        period, fire, schedule = self.period, self.fire, clock.schedule
        k = k0

        def event(t: float) -> None:
            nonlocal k
            if gen == self._gen and fire(t):
                k += 1
                schedule(k * period, event)

        schedule(k * period, event)

    def _run(self, k: int) -> None:
        while not self._stop.is_set():
            wait = k * self.period - self.clock.now()
            if wait > 0 and self._stop.wait(wait):
                return
            if not self.fire(self.clock.now()):
                return
            k += 1


class _Faults:
    """Pending injected faults of one device, cheap to check when there are none."""

    def __init__(self) -> None:
        self.pending: list[tuple[float, str, float]] = []
        self.next_t = math.inf

    def add(self, kind: str, at_t: float, value: float) -> None:
        self.pending.append((at_t, kind, value))
        self.pending.sort()
        self.next_t = self.pending[0][0]

    def due(self, t: float) -> list[tuple[str, float]]:
        out = []
        while self.pending and self.pending[0][0] <= t:
            _, kind, value = self.pending.pop(0)
            out.append((kind, value))
        self.next_t = self.pending[0][0] if self.pending else math.inf
        return out


class SimCapacitiveSensor(CapacitiveSensor):
    """A Touch Board's FDAT for the plate over the simulated arm."""

    FAULTS = ("stop", "error", "freeze")
    Params = CapacitiveParams  # for loaders that check a rig before opening anything

    def __init__(self, name: str, params: dict[str, Any], context: object) -> None:
        super().__init__(name)
        self.params: CapacitiveParams = _params(CapacitiveParams, name, params)
        ctx = _context(context)
        self.clock, self.world = ctx.clock, ctx.world
        body = self.world.body
        c = self.world.constants.sensing
        p = self.params
        self.model = sensing.CapacitanceModel(
            _or(p.alpha_m, c.alpha_m), _or(p.beta_counts, c.beta_counts),
            body.alpha_factor, body.beta_factor, c.d0_m,
        )  # fmt: skip
        rng = random.Random(f"trialrunner.sim.capacitive:{self.world.rng_key}:{name}")
        self._gauss = GaussianStream(rng, lazy=True)  # one draw a frame: part of a table
        self._noise = Ar1Noise(_or(p.noise_counts, c.noise_counts), c.noise_tau_s, p.rate_hz)
        self._trial_key = self.world.trial_key  # common random numbers: noise per attempt
        self._lpf = 1.0 - math.exp(-1.0 / (c.filter_tau_s * p.rate_hz))
        self._drift_phase = rng.uniform(0.0, 2.0 * math.pi)
        self._drift_w = 2.0 * math.pi / c.drift_period_s
        self._drift_counts = c.drift_counts
        self._dc = 0.0
        self._n = 0
        self._drift = self._drift_counts * math.sin(self._drift_phase)
        self._baseline = _or(p.baseline_counts, c.baseline_counts)
        self._frozen: int | None = None
        self._last = int(self._baseline)
        self._faults = _Faults()
        self._fx = _effects(ctx, "touchboard", p.rate_hz)
        self._wire: CapacitanceWire | None = None  # the DataStream codec, once garbage comes
        self._unplugged = False
        self._sampler = _Sampler(self.clock, self.params.rate_hz, self._sample)

    @property
    def nominal_rate_hz(self) -> float:
        return self.params.rate_hz

    def inject(self, kind: str, at_t: float) -> None:
        if kind not in self.FAULTS:
            raise ValueError(f"capacitive fault must be one of {self.FAULTS}, not {kind!r}")
        self._faults.add(kind, at_t, 0.0)

    def counters(self) -> dict[str, int]:
        return {} if self._wire is None else self._wire.counters()

    def _open_device(self) -> None:
        now = self.clock.now()
        if self._unplugged:  # a board unplugged by a fault comes back only when plugged in
            if self._fx.is_on("disconnect", now):
                raise DeviceError(f"{self.name}: cannot open the serial port (unplugged)")
            self._unplugged = False
            self._fx.mark("disconnect", "reopened")
        self._dc = self.model.delta_c(self.world.sensing_gap(now))
        self._sampler.start()

    def _close_device(self) -> None:
        self._sampler.stop()

    def read_counts(self, t: float) -> int:
        """The FDAT the board would report at ``t`` (advances the filter and noise)."""
        m, world = self.model, self.world
        if world.trial_key is not self._trial_key:
            self._reseed()
        d = world.sensing_gap(t)
        dc = m.alpha / (d + m.d0) - m.beta  # CapacitanceModel.delta_c, inlined (hot path)
        if dc < 0.0:
            dc = 0.0
        self._dc += (dc - self._dc) * self._lpf
        self._n += 1
        if self._n & 63 == 0:  # the drift is slow (5 min): update it every 64 frames
            self._drift = self._drift_counts * math.sin(self._drift_w * t + self._drift_phase)
        noise = self._noise
        noise.value = noise.a * noise.value + noise.b * self._gauss.next()
        raw = self._baseline + self._drift - self._dc + noise.value
        counts = int(raw + 0.5) if raw > 0.0 else 0
        return counts if counts < sensing.FDAT_MAX else sensing.FDAT_MAX

    def _reseed(self) -> None:
        """A new attempt: its noise from its own stream (world, sensor, attempt), so an
        attempt's noise does not depend on how long the earlier attempts ran."""
        key = self._trial_key = self.world.trial_key
        rng = random.Random(f"trialrunner.sim.capacitive:{self.world.rng_key}:{self.name}:{key}")
        self._gauss = GaussianStream(rng, lazy=True)
        noise = self._noise
        noise.value = rng.gauss(0.0, noise.b / math.sqrt(1.0 - noise.a * noise.a))

    def _sample(self, t: float) -> bool:  # the sampler stops calling it on close
        if self._faults.next_t <= t:
            for kind, _ in self._faults.due(t):
                if kind == "stop":
                    return False
                if kind == "error":
                    self._publish_error(DeviceError(f"{self.name}: serial port lost (injected)"))
                    return False
                self._frozen = self._last
        fx = self._fx
        if fx.next_t <= t:
            fx.update(t)
        if fx.on or self._unplugged or (self._wire is not None and self._wire.dirty):
            return self._faulty(t)
        counts = self.read_counts(t) if self._frozen is None else self._frozen
        self._last = counts
        self._publish(new_tuple(CapacitanceFrame, (t, counts, ())))  # CapacitanceFrame(t, counts)
        return True

    def _faulty(self, t: float) -> bool:
        """One frame while a scheduled fault is on (``sim/faults.py``)."""
        fx = self._fx
        counts = self.read_counts(t)  # the board keeps sampling whatever it sends
        if fx.starts("disconnect"):
            self._unplugged = True
            self._publish_error(DeviceError(f"{self.name}: serial port lost (unplugged)"))
        if self._unplugged or "pause" in fx.on:
            return True  # nothing on the wire (the driver reads nothing)
        if "freeze" in fx.on:
            counts = self._last
        spike = fx.take("spike")
        if spike is not None:
            counts = max(0, counts - int(spike.arg(0)))
        if self._frozen is not None:
            counts = self._frozen
        self._last = counts
        garbage = fx.take("garbage")
        if garbage is None and (self._wire is None or not self._wire.dirty):
            self._publish(CapacitanceFrame(t, counts))
            return True
        if self._wire is None:
            self._wire = CapacitanceWire(self.world.rng_key, self.name, int(self._baseline))
        extra = int(garbage.arg(0)) if garbage is not None else 0
        for value in self._wire.send(counts, extra):  # the real parser: what survives
            self._publish(CapacitanceFrame(t, value))
        return True


class SimForceTorqueSensor(ForceTorqueSensor):
    """An ATI-like six-axis sensor in the tool, reading the simulated forces."""

    FAULTS = ("stop", "spike", "error")
    Params = ForceTorqueParams

    def __init__(self, name: str, params: dict[str, Any], context: object) -> None:
        super().__init__(name)
        self.params: ForceTorqueParams = _params(ForceTorqueParams, name, params)
        ctx = _context(context)
        self.clock, self.world = ctx.clock, ctx.world
        rng = random.Random(f"trialrunner.sim.force_torque:{self.world.rng_key}:{name}")
        c, p = self.world.constants.force_torque, self.params
        b = _or(p.bias_n, c.bias_n)
        self.bias = tuple(rng.uniform(-b, b) for _ in range(3)) + tuple(
            rng.uniform(-0.05 * b, 0.05 * b) for _ in range(3)
        )
        self._gauss = GaussianStream(rng)
        self._trial_key = self.world.trial_key  # common random numbers: noise per attempt
        self.noise_n, self.noise_nm = _or(p.noise_n, c.noise_n), _or(p.noise_nm, c.noise_nm)
        # the sensor's resolution as scales: round(v * q) / q is v to that many decimals
        # (and prints as such), at a third of the cost of round(v, n)
        self._qf, self._qt = 10.0**c.force_decimals, 10.0**c.torque_decimals
        self._seq = 0
        self._faults = _Faults()
        self._fx = _effects(ctx, "ati-rdt", p.rate_hz)
        self._wire: RdtWire | None = None
        self._last: ForceSample | None = None
        self._status_bad = False
        self._sampler = _Sampler(self.clock, self.params.rate_hz, self._sample)

    @property
    def nominal_rate_hz(self) -> float:
        return self.params.rate_hz

    def counters(self) -> dict[str, int]:
        return {} if self._wire is None else self._wire.counters()

    def inject(self, kind: str, at_t: float, value: float = 0.0) -> None:
        if kind not in self.FAULTS:
            raise ValueError(f"force/torque fault must be one of {self.FAULTS}, not {kind!r}")
        self._faults.add(kind, at_t, value)

    def _open_device(self) -> None:
        self._sampler.start()

    def _close_device(self) -> None:
        self._sampler.stop()

    def _sample(self, t: float) -> bool:  # the sampler stops calling it on close
        effects = self._fx
        if self._faults.next_t <= t or effects.next_t <= t or effects.on:
            return self._checked_sample(t)
        self._publish(self._make(t, 0.0))  # nothing due, nothing on: all but a few
        return True

    def _checked_sample(self, t: float) -> bool:
        """A sample with an injected or scheduled fault due or on."""
        spike = 0.0
        if self._faults.next_t <= t:
            for kind, value in self._faults.due(t):
                if kind == "stop":
                    return False
                if kind == "error":
                    self._publish_error(
                        DeviceError(f"{self.name}: no reply from sensor (injected)")
                    )
                    return False
                spike += value
        effects = self._fx
        if effects.next_t <= t:
            effects.update(t)
        if effects.on:
            return self._faulty(t, spike)
        self._publish(self._make(t, spike))
        return True

    def _faulty(self, t: float, spike: float) -> bool:
        """One sample while a scheduled fault is on (``sim/faults.py``)."""
        fx = self._fx
        if "disconnect" in fx.on:
            return True  # the box sends nothing
        jump = fx.take("spike")
        last = self._last
        sample = self._make(t, spike + (float(jump.arg(0)) if jump is not None else 0.0))
        if "freeze" in fx.on and last is not None:  # the last values again
            sample = ForceSample(t, last.force, last.torque, 0, sample.sequence)
        status = fx.take("status")
        if status is not None:
            sample = ForceSample(
                t, sample.force, sample.torque, int(status.arg(0)), sample.sequence
            )
        if fx.take("garbage") is not None:
            if self._wire is None:
                self._wire = RdtWire(self.world.rng_key, self.name)
            for s in self._wire.send(sample):  # the real decoder: what survives
                self._emit(s)
            return True
        self._last = sample
        self._emit(sample)
        return True

    def _emit(self, sample: ForceSample) -> None:
        """As the RDT driver does: a bad status word is one ``DeviceError`` and its
        samples are withheld until the status is healthy again."""
        if sample.status != 0:
            if not self._status_bad:
                self._status_bad = True
                self._publish_error(
                    DeviceError(f"{self.name}: status word 0x{sample.status:08x} (sensor fault)")
                )
            return
        self._status_bad = False
        self._publish(sample)

    def _reseed(self) -> None:
        """A new attempt: its own noise."""
        key = self._trial_key = self.world.trial_key
        seed = f"trialrunner.sim.force_torque:{self.world.rng_key}:{self.name}:{key}"
        self._gauss = GaussianStream(random.Random(seed))

    def _make(self, t: float, spike: float) -> ForceSample:
        if self.world.trial_key is not self._trial_key:
            self._reseed()
        fx, fy, fz, tx, ty, tz = self.world.sensor_wrench(t)
        b0, b1, b2, b3, b4, b5 = self.bias
        nf, nt = self.noise_n, self.noise_nm
        gx, gy, gz, hx, hy, hz = self._gauss.next6()
        seq = self._seq = self._seq + 1
        fx, fy, fz = fx + b0 + nf * gx, fy + b1 + nf * gy, fz + b2 + nf * gz + spike
        tx, ty, tz = tx + b3 + nt * hx, ty + b4 + nt * hy, tz + b5 + nt * hz
        if spike == 0.0 or math.isfinite(spike):  # an injected NaN or inf is passed on as it is
            qf, qt = self._qf, self._qt  # the sensor reports to its resolution
            f0, f1, f2, t0, t1, t2 = fx * qf, fy * qf, fz * qf, tx * qt, ty * qt, tz * qt
            m, r = _RINT_MAX, _RINT  # round(v) / q, spelt out (see _RINT)
            if (-m < f0 < m and -m < f1 < m and -m < f2 < m
                    and -m < t0 < m and -m < t1 < m and -m < t2 < m):  # fmt: skip
                force = ((f0 + r - r) / qf, (f1 + r - r) / qf, (f2 + r - r) / qf)
                torque = ((t0 + r - r) / qt, (t1 + r - r) / qt, (t2 + r - r) / qt)
            else:  # NaN, inf, huge: round() itself (which raises as it always did)
                force = (round(f0) / qf, round(f1) / qf, round(f2) / qf)
                torque = (round(t0) / qt, round(t1) / qt, round(t2) / qt)
        else:
            force, torque = (fx, fy, fz), (tx, ty, tz)
        # ForceSample(t, force, torque, 0, seq) without its generated __new__ (every sample)
        sample: ForceSample = new_tuple(ForceSample, (t, force, torque, 0, seq))
        self._last = sample
        return sample


class ReceivedCommand(NamedTuple):
    """A target the robot received, and when (``c.t`` / ``c[0]``, ``c.target`` / ``c[1]``)."""

    t: float
    target: Pose


class SimRobot(RobotAdapter):
    """The simulated compliant arm; targets go to the world's manipulator."""

    Params = RobotParams

    def __init__(self, name: str, params: dict[str, Any], context: object) -> None:
        super().__init__(name)
        self.params: RobotParams = _params(RobotParams, name, params)
        ctx = _context(context)
        self.clock, self.world = ctx.clock, ctx.world
        self.commands: list[ReceivedCommand] = []
        self.halts: list[float] = []
        self._error_at = math.inf
        self._q = 10.0**self.world.constants.manipulator.position_decimals
        self._fx = _effects(ctx, "rosbridge", 100.0)
        self._probe = ctx.probe
        self._scheduled = ctx.faults is not None  # a dry run with --fault: state is stamped
        self._stale: tuple[float, Pose] | None = None  # (state time, pose) while silent

    def inject(self, kind: str, at_t: float) -> None:
        if kind != "error":
            raise ValueError(f"robot fault must be 'error', not {kind!r}")
        self._error_at = at_t

    def _open_device(self) -> None:
        pass

    def _close_device(self) -> None:
        super()._close_device()

    def _move_to(self, target: Pose) -> None:
        t = self.clock.now()
        self.commands.append(new_tuple(ReceivedCommand, (t, target)))  # ReceivedCommand(t, target)
        if t >= self._error_at:
            raise DeviceError(f"{self.name}: controller rejected the command (injected)")
        fx = self._fx
        if fx.next_t <= t:
            fx.update(t)
        if fx.on:
            self._faulty_move(t, target)
            return
        probe = self._probe
        if probe is not None:  # _faulty_move with nothing on: a fresh state, delivered
            if self._scheduled:
                self._stale = None  # (what state_time() does with nothing on)
            probe.accepted(0.0)
        x, y, z = target.position
        self.world.command(t, x, y, z)

    def _faulty_move(self, t: float, target: Pose) -> None:
        fx, probe = self._fx, self._probe
        state = self.state_time()
        age = 0.0 if state is None or state == t else round(t - state, 6)  # (fresh: 0.0)
        if "drop" in fx.on:
            if probe is not None:
                probe.command(age, ok=False, error="link dropped")
            raise RobotConnectionError(f"{self.name}: connection lost (injected link drop)")
        if "fault" in fx.on:
            if probe is not None:
                probe.command(age, ok=False, error="robot fault")
            raise RobotFault(f"{self.name}: protective stop (injected robot fault)")
        if probe is not None:  # sent now; a blocked call delivers it when it returns
            if "ignore" in fx.on:
                probe.command(age, ignored=True)
            else:
                probe.command(age)
        block = fx.window("block")
        if block is not None and isinstance(self.clock, SimClock):
            self.clock.sleep_until(block)  # the call returns when the block ends
            t = self.clock.now()
        if "ignore" in fx.on:
            return  # the controller drops it: the arm stops following
        x, y, z = target.position
        self.world.command(t, x, y, z)

    def _tell(self, ev: str, **fields: object) -> None:
        if self._probe is not None:
            self._probe.event(ev, **fields)

    def _halt(self) -> None:
        t = self.clock.now()
        self.halts.append(t)
        fx = self._fx
        if fx.next_t <= t:
            fx.update(t)
        if "refuse" in fx.on:
            self._tell("halt", ok=False, error="refused")
            raise DeviceError(f"{self.name}: halt service answered success: false (injected)")
        hang = fx.window("hang")
        if hang is not None and isinstance(self.clock, SimClock):
            self._tell("halt_hang", until_ns=self.clock.to_ns(hang))
            self.clock.sleep_until(hang)  # the service answers when the hang ends
            t = self.clock.now()
        self.world.halt(t)
        self._tell("halt", ok=True)

    def state_time(self) -> float | None:
        """The state's time: now, or when the state went silent (a scheduled fault);
        None (asked each time) in a dry run without scheduled faults."""
        if not self._scheduled:
            return None
        t = self.clock.now()
        fx = self._fx
        if fx.next_t <= t:
            fx.update(t)
        if not fx.on:  # (every watchdog check of a session without a robot fault on)
            self._stale = None
            return t
        if "silence" in fx.on or "drop" in fx.on:
            return self._stale_state(t)[0]
        if "freeze" not in fx.on:  # a frozen state still arrives (the same message again)
            self._stale = None
        return t

    def _stale_state(self, t: float) -> tuple[float, Pose]:
        if self._stale is None:
            self._stale = (t, self._measured(t))
        return self._stale

    def pose(self) -> Pose:
        t = self.clock.now()
        fx = self._fx
        if fx.next_t <= t:
            fx.update(t)
        if fx.on:
            if "drop" in fx.on:
                raise RobotConnectionError(f"{self.name}: connection lost (injected link drop)")
            if "silence" in fx.on or "freeze" in fx.on:
                return self._stale_state(t)[1]  # the last state that arrived
        self._stale = None
        x, y, z = self.world.ee_position(t)  # _measured(t), inlined (every tick)
        q = self._q  # Pose(position), as in _measured, without the generated __new__
        x, y, z = x * q, y * q, z * q
        m, r = _RINT_MAX, _RINT  # round(v) / q, spelt out (see _RINT)
        if -m < x < m and -m < y < m and -m < z < m:
            position = ((x + r - r) / q, (y + r - r) / q, (z + r - r) / q)
        else:  # NaN, inf, huge: round() itself (which raises as it always did)
            position = (round(x) / q, round(y) / q, round(z) / q)
        pose: Pose = new_tuple(Pose, (position, _LEVEL))
        return pose

    def _measured(self, t: float) -> Pose:
        x, y, z = self.world.ee_position(t)
        q = self._q  # forward kinematics reported to its resolution (see the F/T's)
        return Pose((round(x * q) / q, round(y * q) / q, round(z * q) / q))
