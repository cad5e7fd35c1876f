"""Where NMEA lines come from: a serial port (pyserial), a UDP port or a recorded file; polled, never blocking.

Each source's ``read(now_s)`` returns the lines that have arrived (or, from a file, fallen due) since
the last call, each parsed by the ``parse`` it was given. A serial port that cannot be opened or fails
is reopened every ``REOPEN_S`` (a GNSS plugged in late, a loose cable), with the error on ``error``.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
import socket

from sail_boat.core.lines import LineSplitter, ReplayPacer
from sail_boat.core.nmea import Parsed

Parse = Callable[[bytes | None], Parsed | None]
REOPEN_S = 1.0
READ_CHUNK_BYTES = 4096
MAX_DATAGRAMS_PER_READ = 1000


def _parsed(lines: list[bytes | None], parse: Parse) -> list[Parsed]:
    return [p for p in (parse(line) for line in lines) if p is not None]


class SerialSource:
    """A serial port at ``baud_rate``, read without waiting."""

    def __init__(self, port: str, baud_rate: int, parse: Parse, max_line_bytes: int):
        self.port = port
        self.baud_rate = baud_rate
        self._parse = parse
        self._splitter = LineSplitter(max_line_bytes)
        self._serial = None
        self._next_open_s = -float("inf")
        self.error: str | None = None  # why the port is closed, until it opens

    def describe(self) -> str:
        return f"serial port {self.port} at {self.baud_rate} baud"

    def read(self, now_s: float) -> list[Parsed]:
        import serial

        if self._serial is None and not self._open(now_s):
            return []
        try:
            data = self._serial.read(max(READ_CHUNK_BYTES, self._serial.in_waiting))
        except (serial.SerialException, OSError) as exc:
            self._fail(now_s, f"{self.port}: {exc}")
            return []
        return _parsed(self._splitter.feed(data), self._parse)

    def _open(self, now_s: float) -> bool:
        import serial

        if now_s < self._next_open_s:
            return False
        try:
            self._serial = serial.Serial(self.port, self.baud_rate, timeout=0)
        except (serial.SerialException, OSError, ValueError) as exc:
            self._fail(now_s, f"{self.port}: {exc}")
            return False
        self.error = None
        self._splitter = LineSplitter(self._splitter.max_line_bytes)  # a partial line before a reopen is lost
        return True

    def _fail(self, now_s: float, error: str) -> None:
        self.close()
        self.error = error
        self._next_open_s = now_s + REOPEN_S

    def close(self) -> None:
        if self._serial is not None:
            self._serial.close()
            self._serial = None


class UdpSource:
    """A UDP port bound to ``address`` (127.0.0.1 by default: only this machine may send); a datagram holds one
    line or several, its end ends a line."""

    def __init__(self, address: str, port: int, parse: Parse, max_line_bytes: int):
        self._parse = parse
        self._max_line_bytes = max_line_bytes
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.bind((address, port))
        except OSError:
            self._socket.close()
            raise
        self._socket.setblocking(False)
        self.address, self.port = self._socket.getsockname()[:2]  # port 0 binds a free port: this is it
        self.error: str | None = None

    def describe(self) -> str:
        return f"UDP {self.address}:{self.port}"

    def read(self, now_s: float) -> list[Parsed]:
        lines: list[bytes | None] = []
        for _ in range(MAX_DATAGRAMS_PER_READ):
            try:
                datagram = self._socket.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:  # an ICMP error queued on the socket, say: the next datagram still counts
                self.error = str(exc)
                continue
            lines += [None if len(line) > self._max_line_bytes + 1 else line.rstrip(b"\r")
                      for line in datagram.split(b"\n")]
        return _parsed(lines, self._parse)

    def close(self) -> None:
        self._socket.close()


class FileSource:
    """A recorded log, replayed by a ``ReplayPacer``: at the pace of its sentences' times, or as fast as the
    node polls (``max_lines`` a read). ``read_timed`` gives each line with its time in the log (``LogClock``)."""

    def __init__(self, path: str, pacer: ReplayPacer, parse: Parse, max_line_bytes: int, max_lines: int):
        self.path = Path(path)
        self._file = open(self.path, "rb")  # noqa: SIM115 - closed in close(), the source lives as long as the node
        self._pacer = pacer
        self._parse = parse
        self._max_line_bytes = max_line_bytes
        self._max_lines = max_lines
        self._pending: tuple[Parsed, float, float] | None = None  # (line, due, log time)
        self.lines_read = 0
        self.finished = False
        self.error: str | None = None

    def describe(self) -> str:
        rate = "" if self._pacer.rate == 1.0 else f"{self._pacer.rate:g} x "
        mode = f"at {rate}its recorded pace" if self._pacer.paced else "as fast as possible"
        return f"file {self.path} replayed {mode}"

    def read(self, now_s: float) -> list[Parsed]:
        return [parsed for parsed, _ in self.read_timed(now_s)]

    def read_timed(self, now_s: float) -> list[tuple[Parsed, float]]:
        """The lines due by ``now_s`` (at most ``max_lines``), each with its log time (s)."""
        out: list[tuple[Parsed, float]] = []
        while len(out) < self._max_lines and not self.finished:
            if self._pending is None and not self._next(now_s):
                break
            parsed, due, log_time_s = self._pending
            if due > now_s:
                break
            out.append((parsed, log_time_s))
            self._pending = None
        return out

    def _next(self, now_s: float) -> bool:
        while True:
            raw = self._file.readline(self._max_line_bytes + 2)  # + CR LF
            if not raw:
                self.finished = True
                return False
            self.lines_read += 1
            if len(raw) == self._max_line_bytes + 2 and not raw.endswith(b"\n"):
                while raw and not raw.endswith(b"\n"):  # the rest of an overlong line
                    raw = self._file.readline(READ_CHUNK_BYTES)
                parsed = self._parse(None)
            else:
                parsed = self._parse(raw.rstrip(b"\r\n"))
            if parsed is not None:
                due = self._pacer.due(parsed.time_of_day_s, now_s)
                self._pending = (parsed, due, self._pacer.clock.time_s)
                return True

    def close(self) -> None:
        self._file.close()
