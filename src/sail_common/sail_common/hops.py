"""Where a frame's time goes across the graph's processes: per-frame events on the monotonic clock.

With the environment variable ``SAIL_HOP_LOG`` naming a folder, each node on a frame's path (sim,
perception, agent, autopilot) writes one line per event to ``<folder>/<node>.hops``: the frame's
stamp (ns), the event's name and ``CLOCK_MONOTONIC`` (ns), one clock for every process of the
machine, so the events of one frame in different processes can be subtracted. Without it (the
default) ``mark`` does nothing. ``read_hops(folder)`` gathers the lines of every node:
{"<node name>:<event>": {stamp: monotonic ns}}; ``bench/hop_table.py`` prints each hop's p50 and p99.

The events, each with the stamp of the frame it belongs to:

- sim: ``publish`` before the frame's first output, ``published`` after its last, ``answer:<boat>``
  when a boat's answer arrives;
- perception: ``complete:<boat>`` when the frame's last part arrives, ``state:<boat>`` once its state
  is published;
- agent: ``state:<boat>`` when a boat's state arrives, ``frame`` when the frame is complete (stepped),
  ``command`` once its commands are published;
- autopilot: ``odom`` when the frame's odom arrives, ``command`` once its command is published.
"""

from __future__ import annotations

import atexit
import os
from pathlib import Path
import re
import time

ENV = "SAIL_HOP_LOG"
SUFFIX = ".hops"
_BUFFER_BYTES = 1 << 20


class HopLog:
    """The events of one node, appended to its file (buffered; flushed at ``close`` and at exit)."""

    def __init__(self, folder: str | os.PathLike, node_name: str):
        self.path = Path(folder) / (re.sub(r"[^A-Za-z0-9_]+", ".", node_name).strip(".") + SUFFIX)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "w", buffering=_BUFFER_BYTES)  # closed in close() or at exit
        atexit.register(self.close)

    def mark(self, stamp_ns: int, event: str) -> None:
        """Event ``event`` of the frame stamped ``stamp_ns``, now."""
        self._file.write(f"{stamp_ns} {event} {time.monotonic_ns()}\n")

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()


class NoHopLog:
    """Recording off: ``mark`` does nothing."""

    def mark(self, stamp_ns: int, event: str) -> None:
        pass

    def close(self) -> None:
        pass


def hop_log(node_name: str) -> HopLog | NoHopLog:
    """The node's hop log when ``SAIL_HOP_LOG`` names a folder, else one that records nothing."""
    folder = os.environ.get(ENV, "")
    return HopLog(folder, node_name) if folder else NoHopLog()


def read_hops(folder: str | os.PathLike) -> dict[str, dict[int, int]]:
    """Every node's events in ``folder``: {"<node name>:<event>": {stamp ns: monotonic ns}} (node name without
    its namespace; the first of a repeat; a line cut short by a node that was killed is skipped)."""
    events: dict[str, dict[int, int]] = {}
    for path in sorted(Path(folder).glob(f"*{SUFFIX}")):
        node = path.name[: -len(SUFFIX)].rsplit(".", 1)[-1]
        for line in path.read_text().splitlines():
            fields = line.split(" ")
            if len(fields) != 3 or not fields[0].isdigit() or not fields[2].isdigit():
                continue
            events.setdefault(f"{node}:{fields[1]}", {}).setdefault(int(fields[0]), int(fields[2]))
    return events
