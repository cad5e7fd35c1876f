"""keyboard_node (node ``sail_keyboard``): the terminal's keys as std_msgs/String on ``/keyboard/key``.

The terminal on stdin goes to raw mode; a reader thread decodes the keys (``sail_teleop.core.KeyDecoder``)
while the main thread spins through ``sail_common.runtime.run``. Ctrl-C, Ctrl-D and end of input
quit as SIGINT would, and every way out restores the saved terminal settings. Key names and the
exit paths are described in the package README.
"""

from __future__ import annotations

from dataclasses import dataclass
import errno
import os
import select
import signal
import sys
import termios
import threading

from rclpy.node import Node
from sail_common.params import ParamSpec, declare
from sail_common.qos import COMMAND
from sail_common.runtime import run
from std_msgs.msg import String

from sail_teleop.core import QUIT, KeyDecoder

KEY_TOPIC = "keyboard/key"  # relative: /keyboard/key unless a namespace applies
POLL_S = 0.1  # how often the reader looks at its stop flag while no key comes

SPECS = [
    ParamSpec(
        "escape_timeout_s", 0.05,
        "how long to wait after ESC for the rest of an escape sequence before it counts as the escape key",
        low=0.005, high=1.0,
    ),
]


@dataclass(frozen=True)
class KeyboardSettings:
    escape_timeout_s: float


class NotATerminal(RuntimeError):
    """stdin is not a terminal, so there are no keys to read."""


class RawTerminal:
    """Raw mode on a terminal file descriptor; ``restore()`` puts back the saved settings (idempotent)."""

    def __init__(self, fd: int):
        if not os.isatty(fd):
            raise NotATerminal(f"file descriptor {fd} is not a terminal")
        self.fd = fd
        self.saved = termios.tcgetattr(fd)
        self._lock = threading.Lock()
        self._raw = False

    def enter(self) -> None:
        mode = termios.tcgetattr(self.fd)
        mode[0] &= ~(termios.BRKINT | termios.ICRNL | termios.INPCK | termios.ISTRIP | termios.IXON)
        mode[2] = (mode[2] & ~(termios.CSIZE | termios.PARENB)) | termios.CS8
        mode[3] &= ~(termios.ECHO | termios.ICANON | termios.IEXTEN | termios.ISIG)
        mode[6][termios.VMIN] = 1
        mode[6][termios.VTIME] = 0
        with self._lock:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, mode)
            self._raw = True

    def restore(self) -> None:
        with self._lock:
            if not self._raw:
                return
            self._raw = False
            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, self.saved)
            except termios.error:
                pass  # the terminal has gone away (hang-up): nothing left to restore


def request_quit() -> None:
    """Quit the process the way Ctrl-C would outside raw mode."""
    os.kill(os.getpid(), signal.SIGINT)


class KeyboardNode(Node):
    """Publishes the keys of the terminal on ``input_fd`` (stdin by default)."""

    def __init__(self, input_fd: int | None = None, on_quit=request_quit, **kwargs):
        super().__init__("sail_keyboard", **kwargs)
        self.settings = declare(self, SPECS, KeyboardSettings)
        self.publisher = self.create_publisher(String, KEY_TOPIC, COMMAND)
        self.reader_error: BaseException | None = None
        self._on_quit = on_quit
        self._stop = threading.Event()
        self._terminal = RawTerminal(0 if input_fd is None else input_fd)
        self._terminal.enter()
        self._reader = threading.Thread(target=self._read_keys, name="sail_keyboard_reader", daemon=True)
        self._reader.start()
        self.get_logger().info("reading keys: arrows steer, space stops, Ctrl-C quits")

    def _read_keys(self) -> None:
        decoder = KeyDecoder()
        fd = self._terminal.fd
        try:
            while not self._stop.is_set():
                wait_s = self.get_parameter("escape_timeout_s").value if decoder.pending else POLL_S
                ready, _, _ = select.select([fd], [], [], wait_s)
                if not ready:
                    self._publish(decoder.flush())
                    continue
                try:
                    data = os.read(fd, 1024)
                except OSError as exc:
                    if exc.errno != errno.EIO:  # EIO: the terminal hung up, i.e. end of input
                        raise
                    data = b""
                if not data:
                    self.get_logger().info("end of input")
                    break
                keys = decoder.feed(data)
                if QUIT in keys:
                    self._publish(keys[: keys.index(QUIT)])
                    break
                self._publish(keys)
        except Exception as exc:  # reported, then the process quits with an error code
            self.reader_error = exc
            self.get_logger().error(f"reading the terminal failed: {exc!r}")
        finally:
            self._terminal.restore()
        if not self._stop.is_set():
            self._on_quit()

    def _publish(self, keys: list[str]) -> None:
        for key in keys:
            self.publisher.publish(String(data=key))

    def destroy_node(self) -> None:
        self._stop.set()
        if self._reader.is_alive() and threading.current_thread() is not self._reader:
            self._reader.join(timeout=2.0)
        self._terminal.restore()
        super().destroy_node()


def main(args=None):
    if not os.isatty(0):
        print("sail_keyboard: error: stdin is not a terminal; run keyboard_node in an interactive terminal",
              file=sys.stderr)
        sys.exit(1)
    nodes: list[KeyboardNode] = []

    def make_node() -> KeyboardNode:
        nodes.append(KeyboardNode())
        return nodes[-1]

    code = run(make_node, args)
    if code == 0 and nodes and nodes[0].reader_error is not None:
        code = 1
    sys.exit(code)


if __name__ == "__main__":
    main()
