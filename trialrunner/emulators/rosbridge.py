"""A rosbridge v2 WebSocket server backed by the simulated arm, for tests and bring-up.

It speaks the rosbridge v2 JSON protocol a real ``rosbridge_server`` speaks (ops
``advertise``, ``unadvertise``, ``publish``, ``subscribe``, ``unsubscribe``,
``call_service``, ``service_response``; errors as ``status`` messages) on
``ws://127.0.0.1:PORT``, served with the ``websockets`` library, so the real
``roslibpy`` client and the ``rosbridge`` robot adapter run against it unchanged.

Behind it is the simulated compliant arm (``sim/manipulator.py``: its two lags,
without the PR2's sag) on the wall clock, at the topics a rig's ``rosbridge`` robot names:

- ``command_topic``: ``geometry_msgs/PoseStamped`` sets the arm's target (position and
  orientation), or ``geometry_msgs/TwistStamped`` moves the target at that velocity
  until the next twist, or for at most ``command_timeout_s`` (MoveIt Servo's
  incoming-command timeout: no fresh twist, no motion);
- ``state_topic``: the measured ``PoseStamped`` at ``state_rate_hz``, stamped on the
  wall clock, in the rig's ROS version's header spelling;
- ``halt_service`` (``std_srvs/Trigger``): holds the arm where it is;
- ``/rosapi/topic_type``: the type of the command and state topics (rosapi runs
  with ``rosbridge_websocket.launch``), so ``robot check`` can compare the rig's.

Fault injection (``inject_*`` or the ``emulate rosbridge`` prompt): ``drop`` closes every
connection abruptly (no close frame, as a cable pull) and refuses new ones for a
while; ``freeze`` repeats the last state message unchanged (a hung driver);
``silence`` publishes no state; ``slow`` publishes it at a lower rate; ``ignore``
drops commands (a controller that stopped following); ``refuse`` makes the halt
service answer ``success: false`` and ``hang`` not at all.

Every command, hold and halt-service call is kept in ``received`` with the
monotonic time it arrived, for tests and ``bench/ros_halt_latency.py``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.drivers.ros_msgs import (
    POSE_STAMPED,
    TWIST,
    TWIST_STAMPED,
    RosMessageError,
    RosType,
    RosTypes,
    RosVersion,
    integrate_rotation,
    parse_pose_stamped,
    parse_twist_stamped,
    same_type,
)
from trialrunner.errors import InputError, Problem
from trialrunner.inputs.rig import Workcell
from trialrunner.sim.manipulator import Manipulator
from trialrunner.types import Pose

log = logging.getLogger(__name__)

STEP_S = 0.002  # the arm is advanced in steps of at most this
HOME = Pose((0.55, -0.5, 1.1))  # above a seated participant's fist, robot base frame


@dataclass(frozen=True, slots=True)
class RosbridgeSetup:
    """What the emulated robot serves, usually read from a rig (``from_params``)."""

    command_topic: str = "/arm/command_pose"
    command_type: str = "geometry_msgs/PoseStamped"
    state_topic: str = "/arm/tool_pose"
    frame_id: str = "base_link"
    halt_service: str | None = None
    state_rate_hz: float = 100.0
    command_timeout_s: float = 0.1  # twist commands only
    home: Pose = HOME
    rosapi: bool = True  # serve /rosapi/topic_type (rosbridge_websocket.launch does)

    @property
    def ros_version(self) -> RosVersion:
        return 2 if RosType.parse(self.command_type).explicit_ros2 else 1

    @property
    def command_kind(self) -> str:
        return RosType.parse(self.command_type).name

    def state_type(self) -> str:
        return RosType("geometry_msgs", "msg", POSE_STAMPED, False).spelled(self.ros_version)

    def service_type(self) -> str:
        return RosType("std_srvs", "srv", "Trigger", False).spelled(self.ros_version)


@dataclass(frozen=True, slots=True)
class Received:
    """One message the emulator took in: when (``time.monotonic``), what, and its body."""

    t: float
    kind: str  # "command" | "halt_service"
    msg: dict[str, Any]
    perf_ns: int = 0  # time.perf_counter_ns() on arrival, for benches


class _Arm:
    """The simulated arm on the wall clock; every method takes the lock."""

    def __init__(self, home: Pose) -> None:
        self._m = Manipulator(home.position)
        # the lags of a compliant arm, not the PR2's outstretched-arm sag: the emulated
        # robot stands for any arm, and a real arm follows within the rig's default bound
        self._m.kappa_trial = 0.0
        self._q = home.orientation
        self._omega = (0.0, 0.0, 0.0)
        self._v = (0.0, 0.0, 0.0)
        self._twist_until = 0.0
        self._t = time.monotonic()
        self.lock = threading.Lock()

    def _advance(self, now: float) -> None:
        while self._t < now:
            dt = min(STEP_S, now - self._t)
            if self._t < self._twist_until:  # a servo moves its target at the twist
                tgt = self._m.target
                self._m.set_target(*(tgt[i] + self._v[i] * dt for i in range(3)))
                self._q = integrate_rotation(self._q, self._omega, dt)
            self._m.advance(dt)
            self._t += dt

    def set_pose_target(self, pose: Pose) -> None:
        with self.lock:
            self._advance(time.monotonic())
            self._twist_until = 0.0
            self._m.set_target(*pose.position)
            self._q = pose.orientation

    def set_twist(
        self, linear: tuple[float, ...], angular: tuple[float, ...], hold_s: float
    ) -> None:
        with self.lock:
            now = time.monotonic()
            self._advance(now)
            self._v = (linear[0], linear[1], linear[2])
            self._omega = (angular[0], angular[1], angular[2])
            self._twist_until = now + hold_s

    def hold(self) -> None:
        with self.lock:
            self._advance(time.monotonic())
            self._twist_until = 0.0
            self._m.halt()

    def pose(self) -> Pose:
        with self.lock:
            self._advance(time.monotonic())
            return Pose(self._m.position(), self._q)


class RosbridgeEmulator:
    """Serve rosbridge v2 on 127.0.0.1 from a background thread (``start``/``stop``)."""

    def __init__(
        self,
        setup: RosbridgeSetup | None = None,
        *,
        port: int = 0,
        host: str = "127.0.0.1",
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.setup = setup or RosbridgeSetup()
        self.types = RosTypes(self.setup.ros_version)
        self.arm = _Arm(self.setup.home)
        self.received: list[Received] = []
        self._host, self._port = host, port
        self._stamp_clock = clock  # header stamps: wall time, as a ROS system clock
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._ready = threading.Event()
        self._start_error: BaseException | None = None
        self._stopping: asyncio.Event | None = None
        self._connections: set[Any] = set()
        self._lock = threading.Lock()
        self._refuse_until = 0.0
        self._freeze_until = 0.0
        self._silence_until = 0.0
        self._slow_until = 0.0
        self._slow_hz = 5.0
        self._last_publish = 0.0
        self._ignore_until = 0.0
        self._refuse_halts_until = 0.0
        self._hang_halts_until = 0.0
        self._last_state: dict[str, Any] | None = None
        self.address: tuple[str, int] = (host, port)

    # ---- lifecycle ------------------------------------------------------------------
    @property
    def url(self) -> str:
        return f"ws://{self.address[0]}:{self.address[1]}"

    def start(self) -> RosbridgeEmulator:
        try:
            import websockets  # noqa: F401  (the extra's check, before a thread starts)
        except ImportError as exc:
            raise RuntimeError(
                "the rosbridge emulator needs the 'websockets' package: pip install -e '.[ros]'"
            ) from exc
        self._thread = threading.Thread(target=self._serve, name="rosbridge-emulator", daemon=True)
        self._thread.start()
        if not self._ready.wait(5.0):
            raise RuntimeError("rosbridge emulator did not start within 5 s")
        if self._start_error is not None:
            raise OSError(f"rosbridge emulator: {self._start_error}") from self._start_error
        return self

    def stop(self) -> None:
        loop, stopping = self._loop, self._stopping
        if loop is not None and stopping is not None and not loop.is_closed():
            with contextlib.suppress(RuntimeError):  # the loop already ended
                loop.call_soon_threadsafe(stopping.set)
        if self._thread is not None:
            self._thread.join(5.0)
            self._thread = None

    def __enter__(self) -> RosbridgeEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ---- faults (any thread) ------------------------------------------------------------
    def inject_drop(self, seconds: float = 0.0) -> None:
        """Cut every connection without a close frame; refuse new ones for ``seconds``."""
        with self._lock:
            self._refuse_until = time.monotonic() + seconds
        loop = self._loop
        if loop is not None:
            loop.call_soon_threadsafe(self._abort_all)

    def inject_freeze(self, seconds: float) -> None:
        self._freeze_until = time.monotonic() + seconds

    def inject_silence(self, seconds: float) -> None:
        self._silence_until = time.monotonic() + seconds

    def inject_ignore(self, seconds: float) -> None:
        self._ignore_until = time.monotonic() + seconds

    def inject_slow(self, seconds: float, rate_hz: float) -> None:
        """Publish the state at only ``rate_hz`` for ``seconds`` (an overloaded driver)."""
        self._slow_hz = rate_hz
        self._slow_until = time.monotonic() + seconds

    def inject_refuse_halt(self, seconds: float) -> None:
        """The halt service answers ``success: false`` for ``seconds``."""
        self._refuse_halts_until = time.monotonic() + seconds

    def inject_hang_halt(self, seconds: float) -> None:
        """The halt service does not answer calls made in the next ``seconds``."""
        self._hang_halts_until = time.monotonic() + seconds

    def commands(self) -> list[Received]:
        with self._lock:
            return [r for r in self.received if r.kind == "command"]

    def wait_for(self, kind: str, after: float, timeout: float) -> Received | None:
        """The first message of ``kind`` that arrived after monotonic time ``after``."""
        deadline = time.monotonic() + timeout
        while True:
            with self._lock:
                for r in self.received:
                    if r.kind == kind and r.t > after:
                        return r
            if time.monotonic() > deadline:
                return None
            time.sleep(0.0005)

    @property
    def client_count(self) -> int:
        return len(self._connections)

    # ---- serving (the emulator's thread) ---------------------------------------------------
    def _serve(self) -> None:
        try:
            asyncio.run(self._main())
        except BaseException as exc:  # report a failed start to start(), log the rest
            if not self._ready.is_set():
                self._start_error = exc
                self._ready.set()
            else:
                log.exception("rosbridge emulator stopped with an error")

    async def _main(self) -> None:
        from websockets.asyncio.server import serve

        self._loop = asyncio.get_running_loop()
        self._stopping = asyncio.Event()
        async with serve(self._handle, self._host, self._port, compression=None) as server:
            sock = server.sockets[0].getsockname()
            self.address = (sock[0], sock[1])
            publisher = asyncio.create_task(self._publish_state())
            self._ready.set()
            await self._stopping.wait()
            publisher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await publisher
            self._abort_all()

    def _abort_all(self) -> None:
        for conn in list(self._connections):
            conn.transport.abort()  # no close frame: what a pulled cable looks like

    async def _handle(self, conn: Any) -> None:
        if time.monotonic() < self._refuse_until:
            conn.transport.abort()
            return
        self._connections.add(conn)
        subs: dict[str, set[str]] = {}
        conn.subscriptions = subs
        try:
            async for text in conn:
                await self._op(conn, subs, text)
        except Exception as exc:  # a client that vanished mid-message is not an error here
            log.debug("rosbridge emulator: connection ended: %r", exc)
        finally:
            self._connections.discard(conn)

    async def _op(self, conn: Any, subs: dict[str, set[str]], text: str | bytes) -> None:
        try:
            msg = json.loads(text)
            op = msg["op"]
        except (ValueError, KeyError, TypeError):
            await self._status(conn, "error", f"not a rosbridge message: {text!r:.80}")
            return
        handler = {
            "advertise": self._advertise,
            "unadvertise": self._ignore_op,
            "publish": self._publish,
            "subscribe": self._subscribe,
            "unsubscribe": self._unsubscribe,
            "call_service": self._call_service,
            "service_response": self._ignore_op,
        }.get(op)
        if handler is None:
            await self._status(conn, "error", f"unknown op {op!r}", msg.get("id"))
            return
        await handler(conn, subs, msg)

    async def _ignore_op(self, conn: Any, subs: dict[str, set[str]], msg: dict[str, Any]) -> None:
        return None

    async def _advertise(self, conn: Any, subs: dict[str, set[str]], msg: dict[str, Any]) -> None:
        s = self.setup
        if msg.get("topic") == s.command_topic and not same_type(
            msg.get("type", ""), s.command_type
        ):
            await self._status(
                conn, "error",
                f"{s.command_topic} is {s.command_type}, not {msg.get('type')!r}", msg.get("id"),
            )  # fmt: skip

    async def _publish(self, conn: Any, subs: dict[str, set[str]], msg: dict[str, Any]) -> None:
        s = self.setup
        if msg.get("topic") != s.command_topic:
            return  # nothing listens to other topics on this robot
        now = time.monotonic()
        body = msg.get("msg", {})
        with self._lock:
            self.received.append(Received(now, "command", body, time.perf_counter_ns()))
        if now < self._ignore_until:
            return
        try:
            if s.command_kind in (TWIST_STAMPED, TWIST):
                linear, angular = parse_twist_stamped(body)
                if linear == (0.0, 0.0, 0.0) and angular == (0.0, 0.0, 0.0):
                    self.arm.hold()  # a servo stops at a zero twist
                else:
                    self.arm.set_twist(linear, angular, s.command_timeout_s)
            else:
                target = parse_pose_stamped(body)
                self.arm.set_pose_target(target.pose)
        except RosMessageError as exc:
            await self._status(conn, "error", f"{s.command_topic}: {exc}", msg.get("id"))

    async def _subscribe(self, conn: Any, subs: dict[str, set[str]], msg: dict[str, Any]) -> None:
        topic, kind = msg.get("topic", ""), msg.get("type")
        s = self.setup
        if topic == s.state_topic and kind and not same_type(kind, s.state_type()):
            await self._status(conn, "error", f"{topic} is {s.state_type()}", msg.get("id"))
            return
        subs.setdefault(topic, set()).add(str(msg.get("id")))

    async def _unsubscribe(self, conn: Any, subs: dict[str, set[str]], msg: dict[str, Any]) -> None:
        ids = subs.get(msg.get("topic", ""), set())
        ids.discard(str(msg.get("id")))
        if not ids or msg.get("id") is None:
            subs.pop(msg.get("topic", ""), None)

    async def _call_service(
        self, conn: Any, subs: dict[str, set[str]], msg: dict[str, Any]
    ) -> None:
        s = self.setup
        service = msg.get("service")
        reply: dict[str, Any] = {"op": "service_response", "service": service}
        if msg.get("id") is not None:
            reply["id"] = msg["id"]
        if service == "/rosapi/topic_type" and s.rosapi:  # as rosbridge_server launches it
            topic = str((msg.get("args") or {}).get("topic", ""))
            known = {s.command_topic: s.command_type, s.state_topic: s.state_type()}
            reply.update(result=True, values={"type": known.get(topic, "")})
        elif s.halt_service is None or service != s.halt_service:
            reply.update(result=False, values=f"service {service!r} does not exist")
        else:
            now = time.monotonic()
            with self._lock:
                args = msg.get("args") or {}
                self.received.append(Received(now, "halt_service", args, time.perf_counter_ns()))
            if now < self._hang_halts_until:
                return  # a controller that hung: no answer at all
            if now < self._refuse_halts_until:
                reply.update(result=True, values={"success": False, "message": "refused"})
            else:
                self.arm.hold()
                reply.update(result=True, values={"success": True, "message": "holding"})
        await self._send(conn, reply)

    async def _publish_state(self) -> None:
        s = self.setup
        period = 1.0 / s.state_rate_hz
        next_t = time.monotonic()
        while True:
            next_t += period
            await asyncio.sleep(max(0.0, next_t - time.monotonic()))
            now = time.monotonic()
            if now < self._silence_until:
                continue
            if now < self._slow_until and now - self._last_publish < 1.0 / self._slow_hz:
                continue
            self._last_publish = now
            if now >= self._freeze_until or self._last_state is None:
                pose = self.arm.pose()
                self._last_state = self.types.pose_stamped(pose, s.frame_id, self._stamp_clock())
            frame = json.dumps({"op": "publish", "topic": s.state_topic, "msg": self._last_state})
            for conn in list(self._connections):
                if s.state_topic in conn.subscriptions:
                    await self._send_text(conn, frame)

    async def _status(self, conn: Any, level: str, text: str, ident: Any = None) -> None:
        log.info("rosbridge emulator: %s", text)
        reply: dict[str, Any] = {"op": "status", "level": level, "msg": text}
        if ident is not None:
            reply["id"] = ident
        await self._send(conn, reply)

    async def _send(self, conn: Any, msg: dict[str, Any]) -> None:
        await self._send_text(conn, json.dumps(msg))

    async def _send_text(self, conn: Any, frame: str) -> None:
        with contextlib.suppress(Exception):  # a connection closing under us
            await conn.send(frame)


def home_for(workcell: Workcell) -> Pose:
    """Where the emulated arm starts: above the workcell's start, clear of a seated
    participant's fist (0.75 m above the floor), holding the rig's tool orientation."""
    x = (workcell.fist_x_cm - workcell.lead_in_cm) * 0.01
    z = workcell.fist_top_m(75.0) + workcell.clearance_cm * 0.01
    return Pose((x, workcell.fist_y_cm * 0.01, z), workcell.tool_orientation_xyzw)


def setup_for_rig(path: Path) -> tuple[RosbridgeSetup, str]:
    """The emulator for a rig whose robot is ``rosbridge``, and the URL the rig connects
    to (InputError naming the line if the rig has no rosbridge robot)."""
    from trialrunner.inputs.loader import load_rig

    rig = load_rig(path)
    spec = rig.rig.robot
    if spec.driver != "rosbridge":
        line, col = rig.document.locate(("robot", "driver"))
        raise InputError(
            [Problem(str(path), line, col, "robot.driver",
                     f"the rosbridge emulator serves a 'rosbridge' robot, not {spec.driver!r}")]
        )  # fmt: skip
    return setup_from_params(spec.params, home_for(rig.rig.workcell)), str(spec.params["url"])


def url_port(url: str) -> int | None:
    """The port of a ``ws://host:port`` URL (None if it names none)."""
    tail = url.split("://", 1)[-1].split("/", 1)[0]
    host, _, port = tail.rpartition(":")
    return int(port) if host and port.isdigit() else None


def setup_from_params(params: dict[str, Any], home: Pose | None = None) -> RosbridgeSetup:
    """The emulator's setup from a rig's ``rosbridge`` robot parameters."""
    from trialrunner.drivers.rosbridge import RosbridgeParams

    p = RosbridgeParams.model_validate(params)
    kwargs: dict[str, Any] = {}
    if home is not None:
        kwargs["home"] = home
    return RosbridgeSetup(
        command_topic=p.command_topic,
        command_type=p.command_type,
        state_topic=p.state_topic,
        frame_id=p.frame_id,
        halt_service=p.halt_service,
        **kwargs,
    )
