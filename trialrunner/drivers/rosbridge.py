"""Robot backend ``rosbridge``: a ROS 1 or ROS 2 Cartesian arm over rosbridge v2, via roslibpy.

rosbridge exposes ROS topics and services as JSON over a WebSocket, so this
process needs no ROS installation (extra ``ros``: ``pip install -e '.[ros]'``).
The adapter publishes setpoints on ``command_topic`` and reads the measured tool
pose from ``state_topic``; both are in ``frame_id``, the robot's command frame:

- ``command_type`` ``geometry_msgs/PoseStamped``: each target is sent as the pose
  setpoint (the PR2's ``r_cart/command_pose``, FZI cartesian controllers, a Franka
  impedance equilibrium pose). Halt = the measured pose as the setpoint.
- ``command_type`` ``geometry_msgs/TwistStamped``: each target becomes a velocity
  toward it from the measured pose, ``twist_gain_per_s`` × the error, capped at
  ``max_twist_m_s`` / ``max_twist_rad_s`` (MoveIt Servo's ``delta_twist_cmds``),
  re-sent at ``servo_rate_hz`` from a thread until the next target or a halt, so the
  arm reaches the last target as a pose controller would. Halt = a zero twist.
  ``geometry_msgs/Twist`` is the same, unstamped (Kinova's ROS 2 twist controllers).

Either ROS version's type spelling works (``geometry_msgs/PoseStamped``,
``geometry_msgs/msg/PoseStamped``); the spelling of ``command_type`` says which
version's header is sent (ROS 1 ``seq`` + ``secs/nsecs``, ROS 2 ``sec/nanosec``);
state in either spelling is read. Headers are stamped with this host's wall clock
(keep it synchronised with the robot's, e.g. chrony, if the controller checks stamps).

Halt publishes the hold at once (the measured pose while it is fresh, else the last
setpoint sent: never a stale measured pose) and then, with ``halt_service`` set, calls that
``std_srvs/Trigger`` and waits at most ``halt_timeout_s`` for its answer. It never
raises: what went wrong comes back as the error (``RobotAdapter.halt``).

Faults are typed ``RobotConnectionError``s, which the safety monitor records as
``robot_connection``: ``RobotConnectionLost`` (the WebSocket closed, or it could not
be opened) and ``RobotStateStale`` (no new state stamp for ``state_timeout_s``, or
never one). ``state_time()`` feeds the monitor's robot-state watchdog. After a
loss the adapter refuses every command until it is reopened (``close()`` then
``open()``, a fresh client): it never reconnects on its own, so no setpoint queued
before a loss can reach the arm after it, and a reconnect happens only between
attempts (``reconnect.py``: the session's hook reopens it).

roslibpy runs Twisted in one background thread per process; the reactor cannot be
restarted, so this adapter never calls ``Ros.terminate()`` (``close`` ends only
this client's connection) and many adapters may open and close in one process.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from typing import Any

from pydantic import Field, field_validator, model_validator

from trialrunner.devices.base import DeviceError, RobotAdapter, RobotConnectionError
from trialrunner.drivers._common import DriverParams, host_clock, validate_params
from trialrunner.drivers.ros_msgs import (
    COMMAND_TYPES,
    POSE_STAMPED,
    TWIST,
    RosMessageError,
    RosType,
    RosTypes,
    RosVersion,
    Stamped,
    parse_pose_stamped,
    rotation_vector,
    twist,
)
from trialrunner.errors import OperationError
from trialrunner.types import Pose, Vec3

log = logging.getLogger(__name__)

TOPIC = r"^/?[A-Za-z~][A-Za-z0-9_/~]*$"


class RobotConnectionLost(RobotConnectionError):
    """The rosbridge connection is gone (or was never made): ``robot_connection``."""


class RobotStateStale(RobotConnectionError):
    """The robot's measured pose is not being updated: ``robot_connection``."""


class RobotHaltError(DeviceError, OperationError):
    """The halt could not be delivered or confirmed (no connection, the halt service
    failed); the safety monitor retries and escalates it (``halt_failed``)."""


class RosbridgeParams(DriverParams):
    url: str = Field(description="rosbridge WebSocket, e.g. ws://robot:9090.")
    command_topic: str = Field(pattern=TOPIC, description="Where setpoints are published.")
    command_type: str = Field(
        description="geometry_msgs/PoseStamped, TwistStamped or Twist (either spelling)."
    )
    state_topic: str = Field(pattern=TOPIC, description="The measured tool pose (PoseStamped).")
    frame_id: str = Field(min_length=1, description="The command frame of both topics.")
    halt_service: str | None = Field(
        None, pattern=TOPIC, description="Optional std_srvs/Trigger called on every halt."
    )
    connect_timeout_s: float = Field(5.0, gt=0, le=60)
    state_timeout_s: float = Field(
        0.25, gt=0, le=5, description="No new state stamp for this long: stale (fault)."
    )
    halt_timeout_s: float = Field(0.2, gt=0, le=5, description="Wait for the halt service.")
    twist_gain_per_s: float = Field(4.0, gt=0, le=50)
    max_twist_m_s: float = Field(0.25, gt=0, le=2)
    max_twist_rad_s: float = Field(0.5, gt=0, le=6.3)
    servo_rate_hz: float = Field(
        50.0, ge=10, le=500, description="Twist commands: how often to steer toward the target."
    )
    position_resolution_m: float = Field(
        1e-4, gt=0, le=0.005,
        description="How closely the arm settles on a held setpoint, as its state reports it.",
    )  # fmt: skip

    @field_validator("url")
    @classmethod
    def _url(cls, v: str) -> str:
        if not v.startswith(("ws://", "wss://")):
            raise ValueError("must be a WebSocket URL, e.g. ws://robot:9090")
        return v

    @field_validator("command_type")
    @classmethod
    def _command_type(cls, v: str) -> str:
        t = RosType.parse(v)  # RosMessageError is a ValueError: pydantic reports it
        if t.package != "geometry_msgs" or t.name not in COMMAND_TYPES:
            raise ValueError(
                "must be geometry_msgs/PoseStamped, geometry_msgs/TwistStamped or "
                "geometry_msgs/Twist (ROS 2: geometry_msgs/msg/...)"
            )
        return v

    @model_validator(mode="after")
    def _distinct(self) -> RosbridgeParams:
        if self.command_topic == self.state_topic:
            raise ValueError("command_topic and state_topic must differ")
        return self

    @property
    def ros_version(self) -> RosVersion:
        return 2 if RosType.parse(self.command_type).explicit_ros2 else 1

    @property
    def command_kind(self) -> str:
        return RosType.parse(self.command_type).name

    def spelled(self, package: str, name: str, kind: str = "msg") -> str:
        return RosType(package, kind, name, False).spelled(self.ros_version)


def _roslibpy() -> Any:
    try:
        import roslibpy
    except ImportError as exc:
        raise DeviceError("the rosbridge robot needs roslibpy: pip install -e '.[ros]'") from exc
    return roslibpy


class RosbridgeRobot(RobotAdapter):
    """A Cartesian arm behind rosbridge. Thread-safe; callbacks arrive on roslibpy's thread."""

    Params = RosbridgeParams

    def __init__(self, name: str, params: dict[str, Any], context: object | None = None) -> None:
        super().__init__(name)
        self.params: RosbridgeParams = validate_params(RosbridgeParams, "rosbridge", params)
        self.types = RosTypes(self.params.ros_version)
        self._now = host_clock(context)  # the session clock: freshness is on it
        self._ros: Any = None
        self._command: Any = None
        self._halt_service: Any = None
        self._state_lock = threading.Lock()
        self._state: Stamped | None = None
        self._fresh_t = 0.0  # session time the state's stamp last advanced
        self._arrivals: collections.deque[float] = collections.deque(maxlen=101)
        self._state_error: str | None = None
        self._lost: str | None = None  # why the connection is gone (None: connected)
        self._first_state = threading.Event()
        self._target: Pose | None = None  # twist commands: where the servo thread steers
        self._last_sent: Pose | None = None  # pose commands: the last setpoint published
        self._servo_lock = threading.Lock()
        self._servo_wake = threading.Event()
        self._servo_stop = threading.Event()
        self._servo_thread: threading.Thread | None = None

    # ---- lifecycle ----------------------------------------------------------------
    def _open_device(self) -> None:
        roslibpy = _roslibpy()
        p = self.params
        self._lost, self._state, self._last_sent = None, None, None
        self._state_error = None
        self._arrivals.clear()
        self._first_state.clear()
        ros = roslibpy.Ros(p.url)
        # never reconnect under a running attempt (roslibpy would, and replay what it queued)
        ros.factory.maxRetries = 0
        # callbacks name their client: a closing old client must not speak for a new one
        ros.on("close", lambda _proto: self._on_close(ros))
        self._ros = ros
        try:
            ros.run(timeout=p.connect_timeout_s)
        except Exception as exc:  # RosTimeoutError, or the transport's own error
            self._abandon()
            raise RobotConnectionLost(
                f"{self.name}: cannot reach rosbridge at {p.url} within {p.connect_timeout_s:g} s"
            ) from exc
        state = roslibpy.Topic(
            ros, p.state_topic, p.spelled("geometry_msgs", POSE_STAMPED), reconnect_on_close=False
        )
        state.subscribe(lambda msg: self._on_state(msg, ros))
        self._command = roslibpy.Topic(
            ros, p.command_topic, p.command_type, queue_size=1, reconnect_on_close=False
        )
        self._command.advertise()
        if p.halt_service is not None:
            self._halt_service = roslibpy.Service(
                ros, p.halt_service, p.spelled("std_srvs", "Trigger", "srv"),
                reconnect_on_close=False,
            )  # fmt: skip
        if not self._first_state.wait(p.connect_timeout_s):
            refused = self._state_error  # state arrives but is refused (frame, format)
            self._abandon()
            if refused is not None:
                raise RobotStateStale(f"{self.name}: {refused}")
            raise RobotStateStale(
                f"{self.name}: no {p.state_topic} message within {p.connect_timeout_s:g} s "
                f"(is the robot's state published, as {p.spelled('geometry_msgs', POSE_STAMPED)}?)"
            )
        if p.command_kind != POSE_STAMPED:
            self._target = None
            self._servo_stop.clear()
            self._servo_thread = threading.Thread(
                target=self._servo, name=f"{self.name}-servo", daemon=True
            )
            self._servo_thread.start()
        log.info("%s: connected to %s", self.name, p.url, extra={"operator": True})

    def _disconnect(self) -> None:
        self._stop_servo()
        self._abandon()

    def _stop_servo(self) -> None:
        thread, self._servo_thread = self._servo_thread, None
        self._target = None
        self._servo_stop.set()
        self._servo_wake.set()
        if thread is not None and thread is not threading.current_thread():
            thread.join(2.0)

    def _abandon(self) -> None:
        """End this client's connection; the shared reactor keeps running for others."""
        ros, self._ros = self._ros, None  # from here its callbacks are ignored
        if ros is None:
            return
        try:
            if ros.is_connected:
                ros.close(timeout=1.0)
        except Exception as exc:  # closing a dead connection: nothing more to do
            log.debug("%s: close: %r", self.name, exc)

    # ---- callbacks (roslibpy's thread) ---------------------------------------------------
    def _on_close(self, ros: Any) -> None:
        if ros is self._ros and self._lost is None:
            self._lost = f"connection to {self.params.url} lost"
            log.warning("%s: %s", self.name, self._lost)

    def _on_state(self, msg: Any, ros: Any) -> None:
        if ros is not self._ros:
            return  # a message still in flight on a client being closed
        now = self._now()
        try:
            st = parse_pose_stamped(msg)
        except RosMessageError as exc:
            self._state_error = f"{self.params.state_topic}: {exc}"
            return
        if st.frame_id and st.frame_id != self.params.frame_id:
            self._state_error = (
                f"{self.params.state_topic} is in frame {st.frame_id!r}, "
                f"the rig says {self.params.frame_id!r}"
            )
            return
        with self._state_lock:
            prev = self._state
            if prev is None or st.stamp_s != prev.stamp_s:
                self._fresh_t = now
                self._arrivals.append(now)
            self._state = st
            self._state_error = None
        self._first_state.set()

    # ---- state ----------------------------------------------------------------------
    @property
    def connected(self) -> bool:
        return self._ros is not None and self._lost is None and bool(self._ros.is_connected)

    def state_time(self) -> float | None:
        """Session time the state's stamp last advanced (None before the first): the
        safety watchdog halts when it goes stale."""
        with self._state_lock:
            return None if self._state is None else self._fresh_t

    def state_age_s(self) -> float:
        """Seconds since the state's stamp last advanced (inf before the first)."""
        with self._state_lock:
            return math.inf if self._state is None else self._now() - self._fresh_t

    def state_rate_hz(self, window_s: float | None = None) -> float:
        """Fresh state messages per second over the last (up to) 100, or over the last
        ``window_s`` (counted as they arrive, on roslibpy's thread: the safety
        watchdog's rate check, which a loaded machine must not make undercount)."""
        with self._state_lock:
            a = list(self._arrivals)
        if window_s is not None:
            now = self._now()
            return sum(1 for t in a if t >= now - window_s) / window_s
        if len(a) < 2 or a[-1] <= a[0]:
            return 0.0
        return (len(a) - 1) / (a[-1] - a[0])

    def position_resolution_m(self) -> float:
        return self.params.position_resolution_m

    def latest(self) -> Stamped | None:
        """The last measured state, however old (for display; ``pose()`` checks age)."""
        with self._state_lock:
            return self._state

    def check(self) -> None:
        """Raise the typed fault if the connection or the state is not usable now."""
        if self._lost is not None or self._ros is None:
            raise RobotConnectionLost(f"{self.name}: {self._lost or 'not connected'}")
        if not self._ros.is_connected:
            self._lost = f"connection to {self.params.url} lost"
            raise RobotConnectionLost(f"{self.name}: {self._lost}")
        if self._state_error is not None:
            raise RobotStateStale(f"{self.name}: {self._state_error}")
        age = self.state_age_s()
        if age > self.params.state_timeout_s:
            raise RobotStateStale(
                f"{self.name}: {self.params.state_topic} not updated for {age:.3f} s "
                f"(limit {self.params.state_timeout_s:g} s)"
            )

    def pose(self) -> Pose:
        self.check()
        st = self.latest()
        assert st is not None  # check() saw a fresh state
        return st.pose

    def topic_type(self, topic: str, timeout_s: float = 1.0) -> str | None:
        """The type the robot's ROS graph has for ``topic`` (rosapi's ``topic_type``;
        "" if no such topic), or None if rosapi does not answer."""
        roslibpy = _roslibpy()
        if self._ros is None:
            return None
        done = threading.Event()
        answer: list[Any] = []

        def ok(response: Any) -> None:
            answer.append(response.get("type", ""))
            done.set()

        def failed(error: Any) -> None:
            done.set()

        service = roslibpy.Service(self._ros, "/rosapi/topic_type", "rosapi/TopicType",
                                   reconnect_on_close=False)  # fmt: skip
        service.call(roslibpy.ServiceRequest({"topic": topic}), ok, failed)
        if not done.wait(timeout_s) or not answer:
            return None
        return str(answer[0])

    # ---- commands ----------------------------------------------------------------------
    def _move_to(self, target: Pose) -> None:
        if self.params.command_kind == POSE_STAMPED:
            self.check()
            self._publish(self.types.pose_stamped(target, self.params.frame_id, time.time()))
            self._last_sent = target
            return
        measured = self.pose()
        with self._servo_lock:
            self._target = target
            self._send_twist(measured, target)
        self._servo_wake.set()

    def _send_twist(self, measured: Pose, target: Pose) -> None:
        linear, angular = self._twist_toward(measured, target)
        self._publish_twist(linear, angular)

    def _publish_twist(self, linear: Vec3, angular: Vec3) -> None:
        if self.params.command_kind == TWIST:  # unstamped: the frame is the controller's
            self._publish(twist(linear, angular))
            return
        self._publish(self.types.twist_stamped(linear, angular, self.params.frame_id, time.time()))

    def _servo(self) -> None:
        """Twist commands: keep steering toward the last target until a halt, as a pose
        controller holds its setpoint (a servo stops when its twists stop)."""
        period = 1.0 / self.params.servo_rate_hz
        while not self._servo_stop.is_set():
            if self._target is None:
                self._servo_wake.wait(0.5)
                self._servo_wake.clear()
                continue
            time.sleep(period)
            try:
                measured = self.pose()
            except DeviceError:  # stale or lost: stop steering; the monitor halts
                with self._servo_lock:
                    self._target = None
                continue
            with self._servo_lock:
                if self._target is not None:  # a halt in between wins
                    self._send_twist(measured, self._target)

    def _twist_toward(self, measured: Pose, target: Pose) -> tuple[Vec3, Vec3]:
        p = self.params
        k = p.twist_gain_per_s
        v = tuple(k * (t - m) for t, m in zip(target.position, measured.position, strict=True))
        w = tuple(k * c for c in rotation_vector(measured.orientation, target.orientation))
        return _capped(v, p.max_twist_m_s), _capped(w, p.max_twist_rad_s)

    def _publish(self, msg: dict[str, Any]) -> None:
        roslibpy = _roslibpy()
        self._command.publish(roslibpy.Message(msg))

    def _halt(self) -> None:
        if self._lost is not None or self._ros is None or not self._ros.is_connected:
            raise RobotHaltError(
                f"{self.name}: halt not delivered ({self._lost or 'not connected'}); "
                "the controller's own command timeout must stop the arm"
            )
        problems = []
        if self.params.command_kind == POSE_STAMPED:
            hold = self._hold_pose()
            if hold is None:
                problems.append("no fresh measured pose and no setpoint to hold")
            else:
                self._publish(self.types.pose_stamped(hold, self.params.frame_id, time.time()))
        else:
            zero = (0.0, 0.0, 0.0)
            with self._servo_lock:  # no twist toward the old target after this
                self._target = None
                self._publish_twist(zero, zero)
        if self._halt_service is not None:
            problem = self._call_halt_service()
            if problem:
                problems.append(problem)
        if problems:
            raise RobotHaltError(f"{self.name}: " + "; ".join(problems))

    def _hold_pose(self) -> Pose | None:
        """Where a halt holds: the measured pose while it is fresh; else the last
        setpoint sent (the arm is already going there), never a stale measured pose
        (holding one would pull the arm back to where it was)."""
        st = self.latest()
        if st is not None and self.state_age_s() <= self.params.state_timeout_s:
            return st.pose
        return self._last_sent

    def _call_halt_service(self) -> str | None:
        roslibpy = _roslibpy()
        done = threading.Event()
        answer: list[Any] = []

        def ok(response: Any) -> None:
            answer.append(response)
            done.set()

        def failed(error: Any) -> None:
            answer.append(error)
            done.set()

        name = self.params.halt_service
        self._halt_service.call(roslibpy.ServiceRequest({}), ok, failed)
        if not done.wait(self.params.halt_timeout_s):
            return f"{name} did not answer within {self.params.halt_timeout_s:g} s"
        reply = answer[0]
        if not hasattr(reply, "get") or not reply.get("success", False):
            return f"{name} failed: {reply!r}"
        return None


def _capped(v: tuple[float, ...], limit: float) -> Vec3:
    n = math.sqrt(sum(c * c for c in v))
    s = limit / n if n > limit else 1.0
    return (v[0] * s, v[1] * s, v[2] * s)
