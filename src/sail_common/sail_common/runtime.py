"""The standard ``main()`` of every node, after ros2/demos ``demo_nodes_py``.

``run(NodeClass, args)`` initialises rclpy, spins the node, ends quietly on
Ctrl-C, SIGTERM or an external shutdown, and always destroys the node and shuts down.
Once the node has started it spins on rclpy's ``EventsExecutor`` (``rclpy.experimental``):
it takes each message as DDS announces it, without rebuilding a wait set of every entity of
the node for each callback as the ``SingleThreadedExecutor`` does, which is most
of a hot node's time per message (the in-process graph runs on it too).
A node that must publish a last message (a zero command) gets its ``on_shutdown``
called while the context is still valid: for that, rclpy's own SIGINT handler (which
shuts the context down) is replaced by run's. ``LastCommandNode`` is such a node's base.

A stop signal ends a node at any moment of its start, within a second or two: while the node
is made (sim_node compiles its kernels there) and until it has taken its world description
(``sail_common.description.WorldListener``, whose callback compiles the others' kernels), the
handler raises ``StoppedStarting`` where the signal lands. A numba compile is one long stretch
of Python and LLVM calls that returns to Python every fraction of a second; a handler that only
asked the spin loop to stop would wait out the whole compile. Until then the node spins on rclpy's
``SingleThreadedExecutor``, which passes a callback's exception on as it is (the EventsExecutor
logs it as fatal first), and ``on_shutdown`` is not called (nothing has been commanded yet).
Once the node listens, a signal stops the spin loop after the callback in progress: a frame
half-stepped would be what ``on_shutdown``'s checkpoint and last command see. Before ``run``,
while the executable imports its modules, Python's own handling applies: SIGINT raises
KeyboardInterrupt, SIGTERM ends the process.
"""

from __future__ import annotations

from collections.abc import Callable
import gc
import signal
import sys
import threading

import rclpy
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from sail_common import stop_early
from sail_common.description import WorldListener
from sail_common.world import WorldMismatch

SHUTDOWN_ACK_TIMEOUT_S = 1.0  # how long a last command waits for its subscribers' acknowledgements


class LastCommandNode(Node):
    """A node that leaves what it commands safe when it stops: ``on_shutdown`` (called by ``run`` while the
    context is still valid, else by ``destroy_node``) cancels ``timer``, publishes ``last_command()`` once
    on ``publisher`` and waits (up to SHUTDOWN_ACK_TIMEOUT_S) until every subscriber has it: the process
    may end right after, taking unsent samples with it. A subclass sets ``publisher`` and ``timer`` (None
    until it has them) and says what its last command is."""

    publisher = None
    timer = None
    _stopped = False

    def last_command(self):
        """The message that leaves the actuator safe (a zero command)."""
        raise NotImplementedError

    def on_shutdown(self) -> None:
        if self._stopped or self.publisher is None:
            return
        self._stopped = True
        if self.timer is not None:
            self.timer.cancel()
        self.publisher.publish(self.last_command())
        self.publisher.wait_for_all_acked(Duration(seconds=SHUTDOWN_ACK_TIMEOUT_S))

    def destroy_node(self):
        if self.context.ok():
            self.on_shutdown()
        return super().destroy_node()


class StoppedStarting(BaseException):
    """A stop signal while the node starts (a BaseException: no ``except Exception`` on the way keeps it)."""


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopSignals:
    """SIGINT and SIGTERM: raise ``StoppedStarting`` while ``starting``, else ask the spin loop to stop."""

    def __init__(self):
        self.requested = threading.Event()
        self.starting = True
        self.executor = None  # woken by a request

    def __call__(self, signum, frame) -> None:  # the signal handler
        self.requested.set()
        if self.starting:
            self.starting = False  # once: a second signal during the clean-up only asks
            stop_early.arm_exit()  # should the exception be swallowed where it lands (sail_common.stop_early)
            raise StoppedStarting(signal.Signals(signum).name)
        if self.executor is not None:
            self.executor.wake()


def taken_world(node: Node) -> bool:
    """Whether ``node`` has taken its world description (a node without a ``WorldListener`` needs none)."""
    listener = getattr(node, "world", None)
    return not isinstance(listener, WorldListener) or listener.description is not None


def _spin_until_started(node: Node, signals: StopSignals) -> None:
    """Spin ``node`` on a SingleThreadedExecutor until it has taken its world (its callback has returned)."""
    if taken_world(node):
        return
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    signals.executor = executor
    try:
        while not taken_world(node) and not signals.requested.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def _spin(node: Node, signals: StopSignals) -> None:
    """Start ``node``, then spin it on an EventsExecutor until a stop signal or a shutdown, and call its
    ``on_shutdown`` (a stop while it starts raises out of here before: it has commanded nothing yet)."""
    _spin_until_started(node, signals)
    signals.starting = False
    executor = EventsExecutor()
    signals.executor = executor
    try:
        executor.add_node(node)
        # Everything built so far lives for the process's life: keep it out of the cyclic collector's
        # full passes, whose pauses would otherwise cost realtime frames their deadline.
        gc.freeze()
        while not signals.requested.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        signals.executor = None
        on_shutdown = getattr(node, "on_shutdown", None)
        if on_shutdown is not None and rclpy.ok():
            on_shutdown()
        executor.remove_node(node)
        executor.shutdown()


def run(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Spin the node made by ``make_node`` until Ctrl-C, SIGTERM or shutdown; return an exit code."""
    if stop_early.requested.is_set():  # a stop came while the executable imported its modules
        return 0
    signals = StopSignals()
    previous = {s: signal.signal(s, signals) for s in STOP_SIGNALS}
    node = None
    code = 0
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = make_node()
        _spin(node, signals)
    except (InvalidParameterValueException, WorldMismatch) as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except (StoppedStarting, KeyboardInterrupt, ExternalShutdownException):
        stop_early.disarm_exit()  # taken, not swallowed: the clean-up below runs to its end
    finally:
        signals.starting = False
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, h in previous.items():
            signal.signal(s, h)
    return code
