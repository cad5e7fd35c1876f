"""A realtime graph's missed answers counted the way the reference loop counts its missed slots.

Inputs, both on the machine's monotonic clock: the sim's hop log (``sail_common.hops``: ``publish``
of each frame, ``answer:<boat>`` of each answer) and ``bench/realtime_reference.py``'s missed
slots ([due, handled] in s), from the same run.

- A boat left frame k unanswered when its answer had not arrived when the sim published frame
  k + 1 (the sim had stepped without it: what it counts as ``unanswered_frames:<boat>``).
- A stall is one late wake-up: the reference's slots missed at one wake-up are one stall of the
  reference, a run of consecutive frames a boat left unanswered one stall of the graph. Counting
  stalls rather than frames counts a 100 ms stall once for both, whatever the frames or slots it
  spans.
- An unanswered frame is *in a reference stall* when its window, from its publication to the
  next frame's, overlaps a slot the reference missed [due, handled]: the machine held back both.
"""

from __future__ import annotations

SIM = "sail_sim"


def unanswered_windows(events: dict[str, dict[int, int]], boat: str, stamps) -> list[tuple[int, float, float]]:
    """(stamp, published s, next published s) of each frame of ``stamps`` that ``boat`` left unanswered."""
    publish = events.get(f"{SIM}:publish", {})
    answer = events.get(f"{SIM}:answer:{boat}", {})
    ordered = sorted(publish)
    following = dict(zip(ordered, ordered[1:], strict=False))
    windows = []
    for s in sorted(stamps):
        nxt = following.get(s)
        if s not in publish or nxt is None:
            continue
        if s not in answer or answer[s] > publish[nxt]:
            windows.append((s, publish[s] / 1e9, publish[nxt] / 1e9))
    return windows


def graph_stalls(windows: list[tuple[int, float, float]], period_ns: int) -> int:
    """Runs of consecutive unanswered frames."""
    stamps = [s for s, _, _ in windows]
    return sum(1 for i, s in enumerate(stamps) if i == 0 or s - stamps[i - 1] > period_ns * 1.5)


def reference_stalls(missed: list[list[float]]) -> int:
    """Wake-ups at which the reference found slots it had missed."""
    return len({handled for _, handled in missed})


def in_reference_stall(windows: list[tuple[int, float, float]], missed: list[list[float]]) -> int:
    """Unanswered frames whose window overlaps a slot the reference missed."""
    return sum(1 for _, start, end in windows if any(due <= end and handled >= start for due, handled in missed))


def stall_figures(events: dict[str, dict[int, int]], boat: str, missed: list[list[float]], stamps,
                  period_ns: int) -> dict[str, int]:
    windows = unanswered_windows(events, boat, stamps)
    return {"unanswered": len(windows), "graph_stalls": graph_stalls(windows, period_ns),
            "in_reference_stall": in_reference_stall(windows, missed), "reference_missed": len(missed),
            "reference_stalls": reference_stalls(missed)}


def stall_line(boat: str, f: dict[str, int]) -> str:
    ratio = f["graph_stalls"] / max(f["reference_stalls"], 1)
    return (f"frames {boat} left unanswered (the sim's hop log) {f['unanswered']}, in {f['graph_stalls']} stalls, "
            f"{f['in_reference_stall']} of the frames during a stall the reference suffered too; the reference "
            f"missed {f['reference_missed']} slots in {f['reference_stalls']} stalls: stalls ratio {ratio:.2f} "
            f"(target 1.5); unanswered frames outside the reference's stalls "
            f"{f['unanswered'] - f['in_reference_stall']}")
