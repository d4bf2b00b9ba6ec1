"""A Touch Board running the DataStream sketch, on a pty (or a TCP socket), with faults.

The board's side of a pty pair is the master: the driver opens the slave by path
(``port``; with ``link`` a stable symlink to it, as a udev rule gives real boards).
A disconnect closes both ends, so the driver's reads fail as on an unplug; the
"replugged" board gets a new pty and the link is re-pointed to it. With
``transport="tcp"`` the board serves ``socket://127.0.0.1:PORT`` instead.

Frames go out at ``rate_hz`` (the board's rate is undocumented; tens to ~100/s).
Ground truth for tests: ``intact_frames()`` lists every frame that left whole, in
order; a frame hit by a fault is counted in ``lost_frames`` instead. With
``tag_frames`` one spare electrode carries a frame counter (mod 1024) so frames are
unique and a test can align what the driver received with what was sent.
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import socket
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from trialrunner.drivers.touchboard_wire import ELECTRODES, DataStreamFrame, encode_frame
from trialrunner.emulators._server import EmulatorServer
from trialrunner.emulators.signals import SyntheticCapacitance

TOUCH_THRESHOLD, RELEASE_THRESHOLD = 40, 20  # the sketch's defaults
WRITE_WAIT_S = 0.05  # how long a write may wait for a slow reader before bytes are dropped


@dataclass(slots=True)
class _Faults:
    garbage: list[bytes]
    text: list[bytes]
    drop_lines: int = 0
    spike_counts: int = 0
    spike_frames: int = 0
    frozen_until: float = 0.0
    paused_until: float = 0.0
    disconnect_s: float | None = None


class _Link:
    """One connection to the driver: a pty pair or an accepted TCP client."""

    def __init__(self, write_fd: int, close: Callable[[], None], path: str) -> None:
        self.write_fd, self.close, self.path = write_fd, close, path


class TouchBoardEmulator(EmulatorServer):
    thread_name = "touchboard-emulator"

    def __init__(
        self,
        source: Callable[[float], int] | None = None,
        *,
        electrode: int = 0,
        rate_hz: float = 50.0,
        transport: Literal["pty", "tcp"] = "pty",
        link: Path | None = None,
        tcp_port: int = 0,
        tag_frames: bool = False,
        seed: int = 0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        if not 0 <= electrode < ELECTRODES:
            raise ValueError(f"electrode must be 0–12, got {electrode}")
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        super().__init__(seed, clock)
        self.source = source or SyntheticCapacitance(seed=seed)
        self.electrode = electrode
        self.rate_hz = rate_hz
        self.transport = transport
        self.link_path = link
        self.tag_frames = tag_frames
        self._tcp_port = tcp_port
        self._faults = _Faults(garbage=[], text=[])
        self._intact: list[DataStreamFrame] = []
        self.lost_frames = 0
        self.frames_sent = 0
        self.disconnects = 0
        self.unplugged_at: list[float] = []  # monotonic times the cable was pulled
        self._server: socket.socket | None = None
        self._conn: _Link | None = None
        self._seq = 0
        self._bval = [float(700)] * ELECTRODES
        self._touch = [0] * ELECTRODES
        self._last_fdat: tuple[int, ...] | None = None
        self._dirty = False  # a partial write left the stream mid-line
        self.port = ""

    # ---- lifecycle --------------------------------------------------------
    def _prepare(self) -> None:
        if self.transport == "tcp":
            server = socket.create_server(("127.0.0.1", self._tcp_port))
            server.settimeout(0.05)
            self._server = server
            self.port = f"socket://127.0.0.1:{server.getsockname()[1]}"
        else:
            self._conn = self._open_pty()
            self.port = str(self.link_path) if self.link_path else self._conn.path

    def _release(self) -> None:
        self._close_conn()
        if self._server is not None:
            self._server.close()
            self._server = None
        if self.link_path is not None and self.link_path.is_symlink():
            self.link_path.unlink()

    # ---- faults (thread-safe; applied from the next frame) -----------------------
    def inject_garbage(self, n_bytes: int = 24) -> None:
        """Random bytes inside the next frame (it is lost; the parser must resync)."""
        junk = bytearray(self._rng.randbytes(n_bytes))
        junk[self._rng.randrange(n_bytes)] = 0xFF  # at least one byte no valid line contains
        with self._lock:
            self._faults.garbage.append(bytes(junk))

    def inject_text(self, line: str = "error setting up MPR121") -> None:
        """A line of other text between frames (the board's own messages)."""
        with self._lock:
            self._faults.text.append(line.encode("ascii", "replace") + b"\r\n")

    def inject_overlong(self, n_bytes: int = 400) -> None:
        """An over-long line between frames."""
        with self._lock:
            self._faults.text.append(b"FDAT: " + b"7" * n_bytes + b"\r\n")

    def drop_lines(self, n: int) -> None:
        """Leave out the next ``n`` lines (frames missing a line are lost)."""
        with self._lock:
            self._faults.drop_lines += n

    def spike(self, counts: int, frames: int = 1) -> None:
        """Lower the wired electrode's FDAT by ``counts`` for ``frames`` frames."""
        with self._lock:
            self._faults.spike_counts, self._faults.spike_frames = counts, frames

    def freeze(self, seconds: float) -> None:
        """Repeat the wired electrode's last value (a stuck sensor; data keeps coming)."""
        with self._lock:
            self._faults.frozen_until = self._elapsed() + seconds

    def pause(self, seconds: float) -> None:
        """Send nothing for a while, the port staying open (a hung sketch)."""
        with self._lock:
            self._faults.paused_until = self._elapsed() + seconds

    def disconnect(self, seconds: float) -> None:
        """Unplug for ``seconds``, then come back (on a new pty; the link follows)."""
        with self._lock:
            self._faults.disconnect_s = seconds

    # ---- ground truth -------------------------------------------------------------
    def intact_frames(self) -> list[DataStreamFrame]:
        with self._lock:
            return list(self._intact)

    # ---- the board's loop -------------------------------------------------------------
    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            next_t += period
            self._tick()
            delay = next_t - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            else:
                next_t = time.monotonic()  # fell behind: do not burst to catch up

    def _tick(self) -> None:
        t = self._elapsed()
        with self._lock:
            f = self._faults
            outage, f.disconnect_s = f.disconnect_s, None
            texts, f.text = f.text, []
            garbage, f.garbage = f.garbage, []
            paused = t < f.paused_until
        if outage is not None:
            self._unplug(outage)
            return
        if self._conn is None and not self._accept():
            return
        frame = self._frame(t)
        if paused:
            return
        for text in texts:
            self._write(text)
        self._send(frame, garbage)

    def _frame(self, t: float) -> DataStreamFrame:
        with self._lock:
            f = self._faults
            frozen = t < f.frozen_until
            spike = f.spike_counts if f.spike_frames > 0 else 0
            f.spike_frames = max(0, f.spike_frames - 1)
        wired = int(self.source(self._source_t()))
        if frozen and self._last_fdat is not None:
            wired = self._last_fdat[self.electrode]
        fdat = [690 + 3 * i for i in range(ELECTRODES)]  # unwired electrodes sit still
        fdat[self.electrode] = max(0, min(1023, wired - spike))
        if self.tag_frames:
            fdat[(self.electrode + 1) % ELECTRODES] = self._seq % 1024
        self._seq += 1
        self._last_fdat = tuple(fdat)
        bval, touch = [], []
        for i, v in enumerate(fdat):
            self._bval[i] += (v - self._bval[i]) * 0.01  # the chip's slow baseline tracking
            b = max(0, min(1020, int(self._bval[i]) // 4 * 4))
            bval.append(b)
            diff = b - v
            if diff > TOUCH_THRESHOLD:
                self._touch[i] = 1
            elif diff < RELEASE_THRESHOLD:
                self._touch[i] = 0
            touch.append(self._touch[i])
        n = ELECTRODES
        return DataStreamFrame(
            touch=tuple(touch),
            tths=(TOUCH_THRESHOLD,) * n,
            rths=(RELEASE_THRESHOLD,) * n,
            fdat=tuple(fdat),
            bval=tuple(bval),
            diff=tuple(b - v for b, v in zip(bval, fdat, strict=True)),
        )

    def _send(self, frame: DataStreamFrame, garbage: list[bytes]) -> None:
        data = encode_frame(frame)
        lost = self._dirty
        with self._lock:
            drop = min(self._faults.drop_lines, 6)
            self._faults.drop_lines -= drop
        if drop:
            lines = data.split(b"\r\n")[:-1]
            keep = sorted(self._rng.sample(range(6), 6 - drop))
            data = b"".join(lines[i] + b"\r\n" for i in keep)
            lost = True
        for junk in garbage:
            cut = self._rng.randrange(1, len(data))
            data = data[:cut] + junk + data[cut:]
            lost = True
        complete = self._write(data)
        self.frames_sent += 1
        with self._lock:
            if lost or not complete:
                self.lost_frames += 1
            else:
                self._intact.append(frame)

    def _write(self, data: bytes) -> bool:
        """Write all of ``data`` unless the reader is too slow; False if bytes were dropped."""
        conn = self._conn
        if conn is None:
            return False
        view = memoryview(data)
        deadline = time.monotonic() + WRITE_WAIT_S
        while view:
            try:
                n = os.write(conn.write_fd, view)
                view = view[n:]
            except BlockingIOError:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                select.select([], [conn.write_fd], [], left)
            except OSError as exc:  # the peer went away (TCP) or the pty is closed
                if exc.errno not in (errno.EPIPE, errno.ECONNRESET, errno.EIO, errno.EBADF):
                    raise
                self._close_conn()
                break
        written = len(data) - len(view)
        if written:  # the stream now ends mid-line if the last byte out was not a newline
            self._dirty = data[written - 1] != ord("\n")
        return not view

    # ---- transports -----------------------------------------------------------------
    def _open_pty(self) -> _Link:
        master, slave = os.openpty()
        tty.setraw(slave)  # a CDC device has no line discipline: no echo, no CR mapping
        os.set_blocking(master, False)
        path = os.ttyname(slave)
        if self.link_path is not None:
            tmp = self.link_path.with_name(self.link_path.name + ".tmp")
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            tmp.symlink_to(path)
            os.replace(tmp, self.link_path)  # atomic: the driver never sees no link

        def close() -> None:
            for fd in (master, slave):
                with contextlib.suppress(OSError):
                    os.close(fd)

        return _Link(master, close, path)

    def _accept(self) -> bool:
        if self._server is None:
            return False
        try:
            client, _ = self._server.accept()
        except (TimeoutError, BlockingIOError):
            return False
        client.setblocking(False)
        self._conn = _Link(client.fileno(), client.close, self.port)
        self._dirty = False
        return True

    def _close_conn(self) -> None:
        conn, self._conn = self._conn, None
        if conn is not None:
            conn.close()

    def _unplug(self, seconds: float) -> None:
        self.disconnects += 1
        self._close_conn()
        self.unplugged_at.append(time.monotonic())
        if self._stop.wait(seconds):
            return
        self._dirty = False
        if self.transport == "pty":
            self._conn = self._open_pty()
            if self.link_path is None:
                self.port = self._conn.path
