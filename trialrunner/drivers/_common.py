"""What every driver shares: parameter validation, the host clock, rate and a guarded thread.

Drivers are constructed as ``Cls(name, params, context)`` (``devices/registry.py``);
``params`` come from the rig file and are validated here with a pydantic model, so a
typo in a rig is a clear error naming the field rather than a silent default.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from trialrunner.clock import Clock
from trialrunner.devices.base import DeviceError

P = TypeVar("P", bound=BaseModel)


class DriverParams(BaseModel):
    """Base of every driver's parameter model: unknown keys are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class DriverParamsError(DeviceError, ValueError):
    """A rig gave a driver parameters it cannot use.

    ``problems`` holds ``(field path, message)`` pairs so the session can point at
    the rig file's line for each (``params.<field>``).
    """

    def __init__(self, driver: str, problems: list[tuple[str, str]]) -> None:
        self.driver = driver
        self.problems = problems
        lines = "; ".join(f"params.{path}: {msg}" if path else msg for path, msg in problems)
        super().__init__(f"{driver}: bad parameters: {lines}")


def validate_params(model: type[P], driver: str, params: dict[str, Any] | None) -> P:
    try:
        return model.model_validate(params or {})
    except ValidationError as exc:
        problems = [(".".join(str(p) for p in err["loc"]), err["msg"]) for err in exc.errors()]
        raise DriverParamsError(driver, problems) from None


def host_clock(context: object | None) -> Callable[[], float]:
    """The time source for host timestamps: the session clock if the context has one.

    ``context`` may be a ``Clock`` itself or carry one as ``.clock``; without one the
    driver stamps with ``time.monotonic`` (standalone use, e.g. ``sensor stream``).
    """
    if isinstance(context, Clock):
        return context.now
    clock = getattr(context, "clock", None)
    if isinstance(clock, Clock):
        return clock.now
    return time.monotonic


class RateMeter:
    """Measured sample rate over the last ``window`` arrivals (Hz; 0 until two)."""

    def __init__(self, window: int = 100) -> None:
        self._times: deque[float] = deque(maxlen=window)

    def tick(self, t: float) -> None:
        self._times.append(t)

    def reset(self) -> None:
        self._times.clear()

    @property
    def rate_hz(self) -> float:
        times = self._times  # appended by the reader; a snapshot is enough
        if len(times) < 2:
            return 0.0
        span = times[-1] - times[0]
        return (len(times) - 1) / span if span > 0 else 0.0


class GuardedThread:
    """A daemon thread running ``body(stop)`` whose exceptions go to ``on_error``.

    No exception escapes a reader thread: whatever ``body`` raises becomes a
    ``DeviceError`` for the sensor's error subscribers.
    """

    def __init__(
        self,
        name: str,
        body: Callable[[threading.Event], None],
        on_error: Callable[[BaseException], None],
    ) -> None:
        self.stop = threading.Event()
        self._body = body
        self._on_error = on_error
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        try:
            self._body(self.stop)
        except Exception as exc:  # the thread's last resort: report, never escape
            error = exc if isinstance(exc, DeviceError) else DeviceError(repr(exc))
            # an error subscriber that itself raises has nobody left to tell
            with contextlib.suppress(Exception):
                self._on_error(error)

    def join(self, timeout: float = 2.0) -> None:
        self.stop.set()
        if self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        if self._thread.is_alive():
            raise DeviceError(f"thread {self._thread.name!r} did not stop within {timeout} s")


def publish_guarded(
    publish: Callable[[Any], None], publish_error: Callable[[BaseException], None], sample: Any
) -> None:
    """Deliver a sample; a subscriber that raises is reported, not allowed to kill the reader."""
    try:
        publish(sample)
    except Exception as exc:
        report_guarded(publish_error, DeviceError(f"a subscriber failed on a sample: {exc!r}"))


def report_guarded(publish_error: Callable[[BaseException], None], error: BaseException) -> None:
    """Tell the error subscribers; one that raises must not stop the reader (it has nobody
    left to tell, and the reader must go on to reconnect)."""
    with contextlib.suppress(Exception):
        publish_error(error)
