"""A device emulator: serve a recorded session over TCP in the device line format.

One client at a time gets the session's frames at the recorded rate times ``speed``
(``speed`` 0 or infinity: as fast as the socket takes them). A complete replay ends with the
end-of-session line (docs/device.md), so the recorder ends the recording normally (exit 0);
``drop_end`` leaves it out and only closes the connection, which a recorder sees as the device
disconnecting (exit 3). With ``loop`` the session repeats, its clock running on, until the
client leaves or the server stops (a session that never completes has no end line).
"""

from __future__ import annotations

import json
import logging
import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from tactool.device.lines import LineFormat, format_end_line, session_lines
from tactool.errors import DeviceError
from tactool.session import Session

log = logging.getLogger(__name__)

#: Longest wait in accept() or between frames before the stop flag is checked, seconds.
POLL_S = 0.2


@dataclass
class EmulatorReport:
    clients: int = 0
    frames_sent: int = 0

    def summary(self) -> str:
        """One line: how many frames went to how many clients."""
        return f"served {self.frames_sent} frames to {self.clients} clients"


class DeviceEmulator:
    """A TCP server, bound on construction (``port`` 0 picks a free one; see :attr:`address`).

    ``frames_sent`` counts frame lines sent so far, over all clients, for watching from
    another thread.
    """

    def __init__(
        self,
        session: Session,
        host: str = "127.0.0.1",
        port: int = 0,
        speed: float = 1.0,
        fmt: LineFormat | str = LineFormat.JSONL,
        loop: bool = False,
        name: str | None = None,
        drop_end: bool = False,
    ) -> None:
        """``name`` (the recording's file) is what errors about the session name. ``drop_end``:
        close the connection without the end-of-session line (a simulated disconnect)."""
        if not speed >= 0:
            raise DeviceError(f"speed must be 0 or more, got {speed}")
        self.speed = math.inf if speed == 0 else float(speed)
        self.fmt = LineFormat(fmt)
        self.loop = loop
        self.drop_end = drop_end
        self.lines = list(session_lines(session, self.fmt))
        if not self.lines:
            raise DeviceError("the session has no frames to serve", name)
        self.frames_sent = 0
        self.clients = 0
        try:
            self._server = socket.create_server((host, port), backlog=1)
        except (OSError, OverflowError) as exc:
            raise DeviceError(f"cannot listen: {getattr(exc, 'strerror', None) or exc}", f"{host}:{port}") from None
        self._server.settimeout(POLL_S)
        self._address = self._server.getsockname()[:2]

    @property
    def address(self) -> tuple[str, int]:
        host, port = self._address
        return host, port

    @property
    def url(self) -> str:
        """The pyserial URL a recorder connects to."""
        host, port = self.address
        return f"socket://{host}:{port}"

    def serve(self, stop: threading.Event | None = None, clients: int | None = None) -> EmulatorReport:
        """Serve clients one after another until ``stop`` is set or ``clients`` have been served."""
        stop = stop or threading.Event()
        while not stop.is_set() and (clients is None or self.clients < clients):
            try:
                conn, peer = self._server.accept()
            except TimeoutError:
                continue
            self.clients += 1
            log.info("client %s:%d connected", *peer[:2])
            with conn:
                try:
                    self._send_session(conn, stop)
                    conn.shutdown(socket.SHUT_WR)
                except (BrokenPipeError, ConnectionResetError) as exc:
                    log.info("client %s:%d left: %s", peer[0], peer[1], exc.strerror)
            log.info("client %s:%d closed after %d frames in total", peer[0], peer[1], self.frames_sent)
        return EmulatorReport(self.clients, self.frames_sent)

    def _send_session(self, conn: socket.socket, stop: threading.Event) -> None:
        conn.settimeout(None)
        t0 = self.lines[0][0]
        span_ns = self.lines[-1][0] - t0
        frames = len(self.lines) - (1 if LineFormat(self.fmt) is LineFormat.CSV else 0)  # CSV: a header first
        period_ns = span_ns // max(frames - 1, 1)  # the gap between repeats: one frame period
        start = time.monotonic()
        repeat = 0
        while True:
            shift = repeat * (span_ns + period_ns)
            for i, (t_ns, line) in enumerate(self.lines):
                if stop.is_set():
                    return
                if repeat and i == 0 and self.fmt is LineFormat.CSV:
                    continue  # the header goes out once per connection
                if repeat:
                    line = _shift_line(line, self.fmt, shift / 1e9)
                if self.speed != math.inf:
                    due = start + (t_ns - t0 + shift) / 1e9 / self.speed
                    delay = due - time.monotonic()
                    while delay > 0.001 and not stop.is_set():
                        stop.wait(min(delay, POLL_S))
                        delay = due - time.monotonic()
                conn.sendall(line.encode())
                if not (i == 0 and self.fmt is LineFormat.CSV):
                    self.frames_sent += 1
            if not self.loop:
                if not self.drop_end:
                    conn.sendall(format_end_line(self.fmt, frames).encode())
                return
            repeat += 1

    def close(self) -> None:
        self._server.close()

    def __enter__(self) -> DeviceEmulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _shift_line(line: str, fmt: LineFormat, shift_s: float) -> str:
    """The same line with its device time ``t`` moved on by ``shift_s`` seconds."""
    if fmt is LineFormat.CSV:
        t, _, rest = line.partition(",")
        return f"{float(t) + shift_s!r},{rest}"
    doc = json.loads(line)
    doc["t"] = doc["t"] + shift_s
    return json.dumps(doc, separators=(",", ":")) + "\n"


def serve_session(
    session: Session,
    host: str = "127.0.0.1",
    port: int = 0,
    speed: float = 1.0,
    fmt: LineFormat | str = LineFormat.JSONL,
    *,
    loop: bool = False,
    clients: int | None = None,
    stop: threading.Event | None = None,
    on_listening: Callable[[str], None] | None = None,
    name: str | None = None,
    drop_end: bool = False,
) -> EmulatorReport:
    """Serve ``session`` on ``host:port`` until ``stop`` is set or ``clients`` were served.

    ``on_listening`` receives the ``socket://HOST:PORT`` URL once the server is bound.
    """
    with DeviceEmulator(session, host, port, speed, fmt, loop, name, drop_end) as emulator:
        if on_listening is not None:
            on_listening(emulator.url)
        return emulator.serve(stop, clients)
