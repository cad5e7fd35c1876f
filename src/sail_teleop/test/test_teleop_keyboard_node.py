"""keyboard_node under a pseudo-terminal: keys in, /keyboard/key out, the terminal restored on every way out."""

from __future__ import annotations

import os
import pty
import signal
import subprocess
import sys
import termios

import pytest
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from sail_common.qos import COMMAND
from sail_common.testing import Launcher, MessageCollector, ros_env, spin_until, wait_for_count
from sail_teleop.nodes.keyboard_node import KEY_TOPIC, KeyboardNode, NotATerminal
from std_msgs.msg import String

STARTUP_S = 30.0
NS = f"/keyboard_test_{os.getpid()}"  # a namespace of this test run's own: no other graph can cross-talk


class PtyKeyboard:
    """keyboard_node as a process whose stdin is the slave side of a fresh pseudo-terminal."""

    def __init__(self, log_path):
        self.master, self.slave = pty.openpty()
        self.before = termios.tcgetattr(self.slave)
        self.log_path = log_path
        self._log = open(log_path, "wb")  # closed in close()
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sail_teleop.nodes.keyboard_node", "--ros-args", "-r", f"__ns:={NS}"],
            stdin=self.slave, stdout=self._log, stderr=subprocess.STDOUT,
            env=ros_env(), start_new_session=True,
        )

    def attributes(self):
        return termios.tcgetattr(self.slave)

    def type(self, data: bytes) -> None:
        os.write(self.master, data)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_exit(self, timeout_s: float = 15.0) -> int:
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            pytest.fail(f"keyboard_node did not exit; log:\n{self.log()}")

    def close(self) -> None:
        Launcher.stop(self.proc, signal.SIGKILL, timeout_s=1.0)
        self._log.close()
        for fd in (self.master, self.slave):
            try:
                os.close(fd)
            except OSError:
                pass


@pytest.fixture
def keyboard(tmp_path):
    k = PtyKeyboard(tmp_path / "keyboard_node.log")
    try:
        yield k
    finally:
        k.close()


@pytest.fixture
def listener(ros_context, executor):
    node = Node("keyboard_listener", context=ros_context, namespace=NS)
    executor.add_node(node)
    collector = MessageCollector(node, String, KEY_TOPIC, COMMAND)
    return node, collector


def connect(keyboard: PtyKeyboard, listener, executor) -> list:
    """Wait for the node's raw mode and for the first key to come through; return the message list."""
    node, collector = listener
    wait_for_count(executor, lambda: node.count_publishers(KEY_TOPIC), 1, STARTUP_S, "keyboard publisher")
    spin_until(executor, lambda: keyboard.attributes() != keyboard.before, STARTUP_S, "raw mode")
    raw = keyboard.attributes()
    assert not raw[3] & (termios.ECHO | termios.ICANON | termios.ISIG)
    # The publisher may see us before it has matched our subscription: type until a key arrives.
    def typed_and_heard() -> bool:
        if not collector.messages:
            keyboard.type(b"x")
            executor.spin_once(timeout_sec=0.2)
        return bool(collector.messages)

    spin_until(executor, typed_and_heard, STARTUP_S, "the first key")
    assert {m.data for m in collector.messages} == {"x"}
    collector.messages.clear()
    return collector.messages


def keys(messages) -> list[str]:
    return [m.data for m in messages]


def test_keys_in_events_out_parameters_answer_and_sigint_restores(keyboard, listener, executor):
    node, collector = listener
    messages = connect(keyboard, listener, executor)
    keyboard.type(b"\x1b[D\x1b[C\x1b[A\x1b[B a")
    collector.wait(executor, 6)
    assert keys(messages) == ["left", "right", "up", "down", "space", "a"]
    keyboard.type(b"\x1b[D" * 5)  # auto-repeat: one event per repeat
    collector.wait(executor, 11)
    assert keys(messages[6:]) == ["left"] * 5
    keyboard.type(b"\x1b")  # ESC alone, after the escape timeout
    collector.wait(executor, 12)
    assert messages[11].data == "escape"

    client = AsyncParameterClient(node, f"{NS}/sail_keyboard")
    assert client.wait_for_services(timeout_sec=STARTUP_S)
    future = client.get_parameters(["escape_timeout_s"])
    spin_until(executor, future.done, 10.0, "the parameter service of sail_keyboard")
    assert future.result().values[0].double_value == pytest.approx(0.05)

    keyboard.proc.send_signal(signal.SIGINT)
    assert keyboard.wait_exit() == 0, keyboard.log()
    assert keyboard.attributes() == keyboard.before
    assert "Traceback" not in keyboard.log()


def test_ctrl_c_byte_quits_and_restores(keyboard, listener, executor):
    connect(keyboard, listener, executor)
    keyboard.type(b"\x03")
    assert keyboard.wait_exit() == 0, keyboard.log()
    assert keyboard.attributes() == keyboard.before


def test_sigterm_restores(keyboard, listener, executor):
    connect(keyboard, listener, executor)
    keyboard.proc.send_signal(signal.SIGTERM)
    assert keyboard.wait_exit() == 0, keyboard.log()
    assert keyboard.attributes() == keyboard.before


def test_end_of_input_quits_cleanly(keyboard, listener, executor):
    connect(keyboard, listener, executor)
    os.close(keyboard.master)  # the terminal hangs up: the reader sees end of input
    assert keyboard.wait_exit() == 0, keyboard.log()
    assert "end of input" in keyboard.log()
    assert "Traceback" not in keyboard.log()


def test_exception_in_the_spin_loop_restores():
    """run() ends on an exception; the node's destruction restores the terminal."""
    from sail_common.runtime import run

    master, slave = pty.openpty()
    before = termios.tcgetattr(slave)
    raw_seen = []

    def make_node():
        node = KeyboardNode(input_fd=slave, on_quit=lambda: None)
        raw_seen.append(termios.tcgetattr(slave) != before)

        def fail():
            raise RuntimeError("boom")

        node.create_timer(0.01, fail)
        return node

    try:
        with pytest.raises(RuntimeError, match="boom"):
            run(make_node, [])
        assert raw_seen == [True]
        assert termios.tcgetattr(slave) == before
    finally:
        os.close(master)
        os.close(slave)


def test_not_a_terminal_is_a_clear_error(tmp_path, ros_context):
    proc = subprocess.run(
        [sys.executable, "-m", "sail_teleop.nodes.keyboard_node"],
        stdin=subprocess.DEVNULL, capture_output=True, text=True, env=ros_env(), timeout=60,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "not a terminal" in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    with open(os.devnull) as devnull, pytest.raises(NotATerminal):
        KeyboardNode(input_fd=devnull.fileno(), context=ros_context)
