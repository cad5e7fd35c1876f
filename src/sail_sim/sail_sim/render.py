"""Draw the scene like the paper's Fig. 1 to a PNG (matplotlib, Agg): the navigable area,
the targets with the current one highlighted, the wind arrow, each boat's dead-zone sector,
the boats and their recent tracks.

CLI: ``python -m sail_sim.render --out scene.png [--frames N] [--course FILE] [--seed S]``
sails every boat for N frames (a seeded random walk of turn commands) and draws the result.
"""

from __future__ import annotations

import argparse
from collections import deque
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
from matplotlib.patches import Polygon, Wedge  # noqa: E402 - after choosing the backend
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sail_sim.core import Course, World, WorldConfig  # noqa: E402

BOAT_COLORS = ("tab:orange", "tab:purple", "tab:blue", "tab:red", "tab:brown", "tab:pink")


class Tracks:
    """The last ``length`` positions of every boat, for drawing."""

    def __init__(self, n_boats: int, length: int = 2000):
        self.points = [deque(maxlen=length) for _ in range(n_boats)]

    def add(self, pose: np.ndarray) -> None:
        """Record one frame's poses (B, 3)."""
        for b, (x, y, _) in enumerate(pose):
            self.points[b].append((x, y))


def draw_course(ax, course: Course, current=(), fontsize: float = 9.0) -> None:
    """The navigable area and the targets, named, on matplotlib axes ``ax``; the targets whose indices are in
    ``current`` highlighted."""
    ax.add_patch(Polygon(course.boundary, closed=True, facecolor="#e8f4ff", edgecolor="black", lw=2))
    for k, (name, target) in enumerate(zip(course.target_names, course.targets, strict=True)):
        bright = k in current
        ax.add_patch(Polygon(target, closed=True, facecolor="limegreen" if bright else "#c8eec8",
                             edgecolor="darkgreen", lw=2.5 if bright else 1.0, alpha=0.9 if bright else 0.6))
        cx, cy = target.mean(axis=0)
        ax.text(cx, cy, name + (" (current)" if bright else ""), ha="center", va="center", fontsize=fontsize)


def draw_boat(ax, x: float, y: float, yaw: float, color: str, length_m: float = 5.0) -> None:
    """A boat's hull, a triangle ``length_m`` long pointing along ``yaw`` (rad, CCW from east)."""
    hull = np.array([[3.0, 0.0], [-2.0, 1.2], [-2.0, -1.2]]) * (length_m / 5.0)
    c, s = math.cos(yaw), math.sin(yaw)
    ax.add_patch(Polygon(hull @ np.array([[c, s], [-s, c]]) + (x, y), closed=True, facecolor=color,
                         edgecolor="black", lw=0.8))


def draw_wind(ax, tail, wind, length_m: float, label: str, fontsize: float = 9.0) -> None:
    """An arrow ``length_m`` long from ``tail`` (x, y) along the wind (the air's velocity, where it flows TO)
    and its label."""
    tail = np.asarray(tail, dtype=float)
    direction = np.asarray(wind, dtype=float) / float(np.linalg.norm(wind))
    ax.annotate("", xy=tail + length_m * direction, xytext=tail,
                arrowprops=dict(arrowstyle="-|>", lw=2.0, color="tab:blue"))
    ax.text(tail[0] - 2.0, tail[1] + 3.0, label, ha="right", fontsize=fontsize, color="tab:blue")


def render_scene(world: World, path: str | Path, tracks: Tracks | None = None, title: str | None = None,
                 dead_zone_radius_m: float = 12.0, highlight_boats=None) -> Path:
    """Draw ``world`` as it is now to the PNG ``path``; return the path.

    The current targets of ``highlight_boats`` (names or indices; default every boat) are highlighted.
    """
    obs = world.observe()
    course = world.course
    fig, ax = plt.subplots(figsize=(12, 5.5), dpi=100)
    shown = range(world.n_boats) if highlight_boats is None else [world.boat_index(b) for b in highlight_boats]
    draw_course(ax, course, current=set(int(obs.target_index[b]) for b in shown))
    wind = obs.true_wind_map
    speed = float(np.linalg.norm(wind))
    from_deg = math.degrees(math.atan2(-wind[1], -wind[0])) if speed > 0 else world.config.true_wind_from_deg
    half = world.config.dead_zone_half_angle_deg
    for b, name in enumerate(world.boat_names):
        color = BOAT_COLORS[b % len(BOAT_COLORS)]
        x, y, yaw = obs.pose[b]
        ax.add_patch(Wedge((x, y), dead_zone_radius_m, from_deg - half, from_deg + half, facecolor="none",
                           edgecolor="gray", hatch="///", lw=0.5, alpha=0.6))
        if tracks is not None and tracks.points[b]:
            pts = np.array(tracks.points[b])
            ax.plot(pts[:, 0], pts[:, 1], color=color, lw=1.0, alpha=0.8)
        draw_boat(ax, x, y, yaw, color)
        label = name + (" (anchored)" if obs.anchored[b] else "")
        ax.annotate(label, (x, y), xytext=(5, 6), textcoords="offset points", fontsize=8, color=color)
    xmin, ymin = course.boundary.min(axis=0)
    xmax, ymax = course.boundary.max(axis=0)
    if speed > 0:
        draw_wind(ax, (xmax - 15.0, ymax + 6.0), wind, 12.0, f"wind {speed:.1f} m/s from {from_deg:.1f} deg")
    ax.set_xlim(xmin - 8.0, xmax + 8.0)
    ax.set_ylim(ymin - 8.0, ymax + 14.0)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(title or f"frame {obs.frame} ({obs.frame / world.config.frame_rate_hz:.1f} s)")
    return save_figure(fig, path)


def save_figure(fig, path: str | Path) -> Path:
    """Write ``fig`` to ``path`` (its folder made if need be), laid out tightly, and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sail_sim.render", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="scene.png", help="PNG to write")
    parser.add_argument("--frames", type=int, default=400, help="frames to sail before drawing")
    parser.add_argument("--course", default="", help="course YAML ('' = the default course)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random turn commands")
    args = parser.parse_args(argv)
    course = Course.from_yaml(args.course) if args.course else None
    world = World(WorldConfig(), course)
    tracks = Tracks(world.n_boats)
    rng = np.random.default_rng(args.seed)
    cmd = np.zeros(world.n_boats)
    max_rate = world.config.max_yaw_rate_radps
    tracks.add(world.observe().pose)
    for _ in range(max(0, args.frames)):
        cmd = np.clip(cmd + rng.normal(0.0, 0.1 * max_rate, world.n_boats), -max_rate, max_rate)
        world.step(cmd)
        tracks.add(world.observe().pose)
    print(render_scene(world, args.out, tracks))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
