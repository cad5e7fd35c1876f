"""A stop signal while a node executable starts ends the process, even one that Python swallows.

Python turns SIGINT into KeyboardInterrupt wherever it lands; one that lands in a callback whose exceptions
are ignored (an import lock's weakref callback while the node imports its modules, a ctypes callback while
numba compiles) is lost, and the node would start as if no one had asked it to stop. ``install`` (each
package's ``nodes`` calls it on import) makes SIGINT and SIGTERM, in a node executable only
(``lib/<package>/<executable>``, what ``ros2 run`` starts), record the stop and raise KeyboardInterrupt,
and ends the process ``STOP_GRACE_S`` later should it still run (nothing has been commanded while it
starts); ``sail_common.runtime.run`` ends at once when a stop came before it, and arms the same exit when
its own stop while starting might be swallowed. A process that imports the nodes for other ends (tests, the
demo's one-process graph) keeps its own handlers.
"""

from __future__ import annotations

import os
from pathlib import Path
import signal
import sys
import threading

STOP_GRACE_S = 2.0
requested = threading.Event()  # a stop signal came while the node executable started


def node_executable(argv0: str | None = None) -> bool:
    """Whether this process is a node executable: ``.../lib/<package>/<executable>``."""
    path = Path(sys.argv[0] if argv0 is None else argv0)
    return path.parent.parent.name == "lib" and path.parent.name.startswith("sail_")


_armed: list[threading.Timer] = []


def arm_exit() -> None:
    """End the process STOP_GRACE_S from now unless it has ended or ``disarm_exit`` came first (a node executable
    only)."""
    if node_executable():
        timer = threading.Timer(STOP_GRACE_S, os._exit, (0,))
        timer.daemon = True
        timer.start()
        _armed.append(timer)


def disarm_exit() -> None:
    """The stop was taken where it landed: the process ends by its own clean-up, however long that takes."""
    while _armed:
        _armed.pop().cancel()


def _on_stop(signum, frame) -> None:  # a signal handler
    if not requested.is_set():
        requested.set()
        arm_exit()
    raise KeyboardInterrupt(signal.Signals(signum).name)


def install() -> None:
    """In a node executable's main thread, SIGINT and SIGTERM record the stop (see the module docstring)."""
    if node_executable() and threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, _on_stop)
