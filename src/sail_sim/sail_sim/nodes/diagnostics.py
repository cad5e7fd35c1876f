"""The sim's stepping counts on ``/diagnostics`` (diagnostic_msgs/DiagnosticArray), WARN while a miss grows."""

from __future__ import annotations

from collections.abc import Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from sail_sim.core.answers import DUPLICATE, LATE, UNANSWERED, UNKNOWN, Answers

# /diagnostics key prefix of each per-boat count of Answers
PER_BOAT_KEYS = ((UNANSWERED, "unanswered_frames"), (LATE, "late_answers"), (UNKNOWN, "unknown_answers"),
                 (DUPLICATE, "duplicate_answers"))


def stepping_counts(frames: int, lockstep_timeouts: int, pacing_timeouts: int, late_frames: int,
                    given_up_frames: int, answers: Answers, boats: Sequence[str]) -> list[tuple[str, int]]:
    """The counts reported, in order: the world's frames, then every kind of miss."""
    counts = [("frames", frames), ("lockstep_timeouts", lockstep_timeouts),
              ("lockstep_pacing_timeouts", pacing_timeouts), ("realtime_late_frames", late_frames),
              ("realtime_given_up_frames", given_up_frames)]
    for kind, key in PER_BOAT_KEYS:
        counts += [(f"{key}:{b}", int(n)) for b, n in zip(boats, answers.counts[kind], strict=True)]
    return counts


class SteppingDiagnostics:
    """Publishes the counts as one DiagnosticStatus ``<node>: <mode> stepping``."""

    def __init__(self, node: Node, mode: str):
        self._node = node
        self._name = f"{node.get_name()}: {mode} stepping"
        self._publisher = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._reported_misses = 0  # the sum of the miss counts in the last report

    def publish(self, counts: list[tuple[str, int]], rivals: dict[str, int] | None = None,
                wrong_types: dict[str, list[str]] | None = None, stamp=None) -> None:
        """Report ``counts`` (the first is the frame count, the others misses): WARN if the misses grew,
        ERROR while ``rivals`` (topic -> publishers) names topics this sim should publish alone or
        ``wrong_types`` (topic -> types) command topics published with a type the sim does not take.
        ``stamp``: the newest frame's (sim time, as every other output of the sim)."""
        misses = sum(v for _, v in counts[1:])
        growing = misses > self._reported_misses
        self._reported_misses = misses
        status = DiagnosticStatus(name=self._name, hardware_id=self._node.get_fully_qualified_name())
        status.level = DiagnosticStatus.WARN if growing else DiagnosticStatus.OK
        status.message = "frames late or unanswered, or answers dropped, since the last report" if growing \
            else "on schedule"
        if rivals:
            status.level = DiagnosticStatus.ERROR
            status.message = f"another publisher of {', '.join(sorted(rivals))}: a second sim on this graph?"
        status.values = [KeyValue(key=k, value=str(v)) for k, v in counts]
        status.values += [KeyValue(key=f"publishers:{topic}", value=str(n))
                          for topic, n in sorted((rivals or {}).items())]
        if wrong_types:
            status.level = DiagnosticStatus.ERROR
            status.message = f"commands of the wrong type on {', '.join(sorted(wrong_types))}"
            status.values += [KeyValue(key=f"wrong_type:{topic}", value=",".join(types))
                              for topic, types in sorted(wrong_types.items())]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = stamp if stamp is not None else self._node.get_clock().now().to_msg()
        self._publisher.publish(msg)
