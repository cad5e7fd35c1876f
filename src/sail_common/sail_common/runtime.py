"""The standard ``main()`` of every node, after ros2/demos ``demo_nodes_py``.

``run(NodeClass, args)`` initialises rclpy, spins the node, ends quietly on
Ctrl-C or an external shutdown, and always destroys the node and shuts down.
It spins on rclpy's ``EventsExecutor`` (``rclpy.experimental``): it takes each
message as DDS announces it, without rebuilding a wait set of every entity of
the node for each callback as the ``SingleThreadedExecutor`` does, which is most
of a hot node's time per message (the in-process graph runs on it too).
A node that must publish a last message (a zero command) gets its ``on_shutdown``
called while the context is still valid: for that, rclpy's own SIGINT handler
is replaced by one that only stops spinning. ``LastCommandNode`` is such a node's base.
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
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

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


def run(make_node: Callable[[], Node], args: list[str] | None = None) -> int:
    """Spin the node made by ``make_node`` until Ctrl-C, SIGTERM or shutdown; return an exit code."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    executor = EventsExecutor()

    def request_stop(signum, frame):  # signal handler signature
        stop.set()
        executor.wake()

    previous = {s: signal.signal(s, request_stop) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    code = 0
    try:
        node = make_node()
        executor.add_node(node)
        # Everything built so far lives for the process's life: keep it out of the cyclic collector's
        # full passes, whose pauses would otherwise cost realtime frames their deadline.
        gc.freeze()
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (InvalidParameterValueException, WorldMismatch) as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            on_shutdown = getattr(node, "on_shutdown", None)
            if on_shutdown is not None and rclpy.ok():
                on_shutdown()
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
        for s, h in previous.items():
            signal.signal(s, h)
    return code
