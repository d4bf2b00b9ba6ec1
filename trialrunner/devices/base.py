"""The three device roles every rig provides, modelled on python-can's ``BusABC``.

Each role is an abstract base: the public methods handle lifecycle and checks,
backends implement the private hooks. Sensors *push* samples to subscribers the
moment they arrive (from a reader thread on real hardware, from the simulated
clock in a dry run), so the safety monitor checks every force sample on arrival.
Simulated and real devices implement exactly these interfaces.

``close()`` is idempotent; devices are context managers; a device left open when
it is garbage-collected warns (``ResourceWarning``), so tests catch leaks.
"""

from __future__ import annotations

import threading
import warnings
from abc import ABC, abstractmethod
from collections.abc import Callable
from types import TracebackType
from typing import Generic, Self, TypeVar

from trialrunner.errors import InitializationError, OperationError
from trialrunner.types import CapacitanceFrame, ForceSample, Pose

T = TypeVar("T")


class DeviceError(InitializationError):
    """A device could not be opened, lost its connection or reported a fault."""


class RobotFault(DeviceError):
    """The robot reports a fault of its own (protective stop, controller error):
    stop reason ``robot_fault``."""


class RobotConnectionError(DeviceError, OperationError):
    """The connection to the robot is lost or its state stopped arriving: stop
    reason ``robot_connection``."""


class SubscriberError(OperationError):
    """A subscriber raised on a sample: a software fault on the data path (stop
    reason ``sensor_error``), not the device's."""


FINAL = ("open", "close", "move_to", "halt", "release")  # the base class's own: never overridden
POSITION_RESOLUTION_M = 1e-4  # an adapter that does not say: a tenth of a millimetre


class Device(ABC):
    """Lifecycle shared by every device: open once, close any number of times.

    The base class keeps its own state in name-mangled attributes (``__open``,
    ``__lifecycle``), so a backend's ``self._lock`` or ``self._open`` cannot clash
    with it; its public lifecycle (``open``, ``close``; a robot's ``move_to`` and
    ``halt``) cannot be overridden (``TypeError`` when the class is defined):
    backends implement the ``_``-prefixed hooks."""

    def __init_subclass__(cls, **kwargs: object) -> None:
        super().__init_subclass__(**kwargs)
        clash = [n for n in FINAL if n in vars(cls)] if cls.__module__ != __name__ else []
        if clash:
            raise TypeError(
                f"{cls.__qualname__} overrides {', '.join(clash)} of the device base class: "
                "implement the hooks (_open_device, _close_device, _move_to, _halt) instead"
            )

    def __init__(self, name: str) -> None:
        self.name = name
        self.__open = False
        self.__lifecycle = threading.Lock()
        self.opens = 0  # how many times it was opened: names the connection now open

    @property
    def is_open(self) -> bool:
        return self.__open

    def open(self) -> None:
        with self.__lifecycle:
            if self.__open:
                return
            self._open_device()
            self.__open = True
            self.opens += 1

    def close(self) -> None:
        with self.__lifecycle:
            if not self.__open:
                return
            self.__open = False
            self._close_device()

    @abstractmethod
    def _open_device(self) -> None: ...

    @abstractmethod
    def _close_device(self) -> None: ...

    def counters(self) -> dict[str, int]:
        """Link-quality counters since ``open`` (malformed lines, lost packets,
        out-of-order lines, reconnects, …), recorded on ``/diagnostics`` at the start
        and end of every attempt. A device without a wire has none."""
        return {}

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_Device__open", False):
            msg = f"{type(self).__name__} {self.name!r} was not closed"
            warnings.warn(msg, ResourceWarning, stacklevel=1)


class StreamingSensor(Device, Generic[T]):
    """A sensor that pushes each sample to its subscribers as it arrives."""

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self._subscribers: list[Callable[[T], None]] = []
        self._error_subscribers: list[Callable[[BaseException], None]] = []

    def subscribe(self, callback: Callable[[T], None]) -> None:
        self._subscribers = [*self._subscribers, callback]  # copy: safe against readers

    def unsubscribe(self, callback: Callable[[T], None]) -> None:
        # ==, not `is`: a bound method is a new object at every attribute access
        self._subscribers = [c for c in self._subscribers if c != callback]

    def subscribe_errors(self, callback: Callable[[BaseException], None]) -> None:
        """Called (from the reader) when the device fails; data then stops."""
        self._error_subscribers = [*self._error_subscribers, callback]

    def _publish(self, sample: T) -> None:
        for callback in self._subscribers:
            try:
                callback(sample)
            except Exception as exc:  # one failing subscriber must not starve the others
                self._publish_error(SubscriberError(f"a subscriber failed on a sample: {exc!r}"))

    def _publish_error(self, error: BaseException) -> None:
        for callback in self._error_subscribers:
            try:
                callback(error)
            except Exception:  # an error handler that fails has nobody left to tell
                continue

    @property
    @abstractmethod
    def nominal_rate_hz(self) -> float:
        """The rate the device is configured for (the measured rate may differ)."""


class CapacitiveSensor(StreamingSensor[CapacitanceFrame]):
    """Publishes one ``CapacitanceFrame`` per complete sensor frame."""


class ForceTorqueSensor(StreamingSensor[ForceSample]):
    """Publishes untared ``ForceSample``s; taring is done on the host."""


class RobotAdapter(Device):
    """A Cartesian end effector. Only the safety gate may call ``move_to``.

    ``halt()`` must stop all motion at once, be callable from any thread and any
    number of times, and never raise: it is the last line of the force stop.
    ``move_to`` and ``pose`` raise ``RobotFault`` for the robot's own faults and
    ``RobotConnectionError`` for a lost connection (any other exception is an
    adapter error); all of them halt.
    """

    def move_to(self, target: Pose) -> None:
        if not self.is_open:
            raise DeviceError(f"robot {self.name!r} is not open")
        self._move_to(target)

    def halt(self) -> Exception | None:
        """Stop now. Returns the backend's exception instead of raising it, so the
        caller (the safety monitor) records it and goes on to latch the stop."""
        try:
            self._halt()
        except Exception as exc:  # halt must not raise: report to the caller instead
            return exc
        return None

    @abstractmethod
    def pose(self) -> Pose:
        """The latest measured end-effector pose."""

    def state_time(self) -> float | None:
        """Session-clock time of the latest measured state, for adapters that receive
        their state as a stream (the safety watchdog halts when it goes stale: stop
        reason ``robot_connection``); None when ``pose()`` asks the robot each time.
        On the *session* clock (``context``'s, e.g. ``drivers._common.host_clock``),
        never ``time.monotonic()``: a time ahead of the session clock is refused at
        the start and halts (``adapter_error``), since it would never look stale."""
        return None

    def position_resolution_m(self) -> float:
        """How closely the arm settles on a held setpoint as its measured pose reports
        it (the controller's steady-state error and the state's resolution), in metres:
        ``robot jog`` waits until the tool is this close to its target."""
        return POSITION_RESOLUTION_M

    @abstractmethod
    def _move_to(self, target: Pose) -> None: ...

    @abstractmethod
    def _halt(self) -> None: ...

    def release(self) -> None:
        """Close without the closing halt: for a caller that commanded nothing (``robot
        check`` moves nothing, so it sends nothing either, not even a hold)."""
        self._released = True
        try:
            self.close()
        finally:
            self._released = False

    def _close_device(self) -> None:
        if not getattr(self, "_released", False):
            self.halt()  # a closing robot is left holding still
        self._disconnect()

    def _disconnect(self) -> None:
        """Release the connection (after the halt). Backends override when needed."""
