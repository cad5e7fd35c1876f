"""Where a lockstep frame's time goes across the graph's processes: a per-hop latency table.

Reads the nodes' hop logs (``sail_common.hops``: each node's events of each frame, stamped with
the machine's monotonic clock) and prints, per hop, p50 and p99 over the frames in which both ends
were logged: sim publish -> perception's frame complete -> state published -> agent receives ->
frame complete at the agent -> commands published -> sim receives the answer -> next frame
published; the teacher's autopilot beside it (odom received -> command published -> sim).

Run on a graph's logs: .venv/bin/python bench/hop_table.py build/bench_graph_logs/lockstep/hops
"""

from __future__ import annotations

import argparse
from pathlib import Path
import sys

import numpy as np
from sail_common.hops import read_hops

SIM, PERCEPTION, AGENT, AUTOPILOT = "sail_sim", "sail_perception", "sail_agent", "sail_autopilot"


def _diffs_ms(end: dict[int, int], start: dict[int, int], stamps) -> np.ndarray:
    return np.array([(end[s] - start[s]) / 1e6 for s in stamps if s in end and s in start])


def _latest(events: dict[str, dict[int, int]], keys: list[str]) -> dict[int, int]:
    """Per stamp, the latest of the events ``keys`` (only stamps that have all of them)."""
    maps = [events.get(k, {}) for k in keys]
    common = set(maps[0]).intersection(*maps[1:]) if maps else set()
    return {s: max(m[s] for m in maps) for s in common}


def _next_publish(publish: dict[int, int]) -> dict[int, int]:
    """Per stamp, when the sim published the frame after it."""
    stamps = sorted(publish)
    return {a: publish[b] for a, b in zip(stamps, stamps[1:], strict=False)}


def hop_rows(events: dict[str, dict[int, int]], boats: list[str], teacher: str,
             stamps: set[int] | None = None) -> list[tuple[str, np.ndarray]]:
    """(hop, milliseconds per frame) for each hop, over ``stamps`` (default: every frame the sim published)."""
    e = events
    publish = e.get(f"{SIM}:publish", {})
    stamps = sorted(set(publish) if stamps is None else stamps)
    robots = [b for b in boats if b != teacher]
    answers = _latest(e, [f"{SIM}:answer:{b}" for b in boats])
    rows = [("sim: publishing the frame's outputs", _diffs_ms(e.get(f"{SIM}:published", {}), publish, stamps))]
    for b in boats:
        rows.append((f"sim publish -> perception has the frame ({b})",
                     _diffs_ms(e.get(f"{PERCEPTION}:complete:{b}", {}), publish, stamps)))
    for b in boats:
        rows.append((f"perception: frame -> state published ({b})",
                     _diffs_ms(e.get(f"{PERCEPTION}:state:{b}", {}), e.get(f"{PERCEPTION}:complete:{b}", {}), stamps)))
    for b in boats:
        rows.append((f"state published -> agent receives it ({b})",
                     _diffs_ms(e.get(f"{AGENT}:state:{b}", {}), e.get(f"{PERCEPTION}:state:{b}", {}), stamps)))
    rows += [
        ("agent: last state -> frame complete", _diffs_ms(e.get(f"{AGENT}:frame", {}),
                                                          _latest(e, [f"{AGENT}:state:{b}" for b in boats]), stamps)),
        ("agent: frame complete -> commands published", _diffs_ms(e.get(f"{AGENT}:command", {}),
                                                                  e.get(f"{AGENT}:frame", {}), stamps)),
    ]
    for r in robots:
        rows.append((f"agent commands -> sim receives ({r})",
                     _diffs_ms(e.get(f"{SIM}:answer:{r}", {}), e.get(f"{AGENT}:command", {}), stamps)))
    rows += [
        (f"sim publish -> autopilot has odom ({teacher})", _diffs_ms(e.get(f"{AUTOPILOT}:odom", {}), publish, stamps)),
        ("autopilot: odom -> command published", _diffs_ms(e.get(f"{AUTOPILOT}:command", {}),
                                                           e.get(f"{AUTOPILOT}:odom", {}), stamps)),
        (f"autopilot command -> sim receives ({teacher})", _diffs_ms(e.get(f"{SIM}:answer:{teacher}", {}),
                                                                     e.get(f"{AUTOPILOT}:command", {}), stamps)),
        ("sim publish -> last answer received", _diffs_ms(answers, publish, stamps)),
        ("sim: last answer -> next frame published", _diffs_ms(_next_publish(publish), answers, stamps)),
        ("whole frame: sim publish -> next publish", _diffs_ms(_next_publish(publish), publish, stamps)),
    ]
    return rows


def format_table(rows: list[tuple[str, np.ndarray]]) -> str:
    lines = [f"{'hop':<52} {'p50 ms':>8} {'p99 ms':>8} {'frames':>7}"]
    for name, ms in rows:
        if len(ms):
            lines.append(f"{name:<52} {np.percentile(ms, 50):8.3f} {np.percentile(ms, 99):8.3f} {len(ms):7d}")
        else:
            lines.append(f"{name:<52} {'-':>8} {'-':>8} {0:7d}")
    return "\n".join(lines)


def window(events: dict[str, dict[int, int]], skip: int, frames: int | None) -> set[int]:
    """The stamps of the sim's published frames after the first ``skip``, at most ``frames`` of them."""
    stamps = sorted(events.get(f"{SIM}:publish", {}))[skip:]
    return set(stamps if frames is None else stamps[:frames])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="the folder SAIL_HOP_LOG named")
    parser.add_argument("--boats", default="teacher,robot1,robot2")
    parser.add_argument("--teacher", default="teacher")
    parser.add_argument("--skip", type=int, default=500, help="frames left out at the start (warm-up)")
    args = parser.parse_args(argv)
    events = read_hops(args.folder)
    print(format_table(hop_rows(events, args.boats.split(","), args.teacher, window(events, args.skip, None))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
