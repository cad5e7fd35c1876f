"""``sail-lake``: write generated lakes' course files and draw a sample of them.

``sail-lake SEED [SEED ...] --out DIR_OR_FILE.yaml [--png FILE.png]``: each seed's sailable lake (the first
draw the scripted teacher sails cleanly, sail_teleop's ``sailable_lake``) as a course YAML, ``DIR/lake_SEED.yaml``
or, for one seed, the ``.yaml`` file named; ``--png`` draws every seed's lake into one grid (the targets in
sailing order, the starts as boats, the wind). The check sails in sail_sim's default world unless
``--contact-resets`` (the demo's rule) is given: the world the lake is meant for.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import math
from pathlib import Path
import sys

COLUMNS = 4  # lakes per row of the PNG


def lake_comment(lake) -> str:
    """The comment heading a lake's course file: what it is and how to draw it again."""
    return (f"Generated lake: seed {lake.seed}, draw {lake.attempt} (sail_sim.core.draw_lake(seed, attempt)), kept by "
            f"the scripted teacher's check (clean in {lake.clean_fraction:.0%} of its rounds).\n"
            "Map metres, ENU; starts are x m, y m, yaw deg.")


def write_lake_yaml(lake, path: str | Path) -> Path:
    """Write a SailableLake's course to ``path`` with ``lake_comment`` at its head; return the path."""
    from sail_sim.core import write_course_yaml

    return write_course_yaml(lake.course, path, lake_comment(lake))


def lake_paths(seeds: Sequence[int], out: Path) -> list[Path]:
    """Where each seed's file goes: ``out`` itself for one seed and a ``.yaml`` name, else ``out/lake_SEED.yaml``."""
    if out.suffix.lower() in (".yaml", ".yml"):
        if len(seeds) != 1:
            raise ValueError(f"--out {out}: one file holds one lake, got {len(seeds)} seeds (give a folder)")
        return [out]
    return [out / f"lake_{seed}.yaml" for seed in seeds]


def draw_lakes(lakes, world_config, path: str | Path, columns: int = COLUMNS) -> Path:
    """One PNG of ``lakes`` (SailableLake) in a grid, ``columns`` a row; return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from sail_sim.core import diameter_m
    from sail_sim.render import BOAT_COLORS, draw_boat, draw_course, draw_wind, save_figure

    rows = math.ceil(len(lakes) / columns)
    fig, axes = plt.subplots(rows, columns, figsize=(4.0 * columns, 4.0 * rows), dpi=90, squeeze=False)
    wind = world_config.true_wind_map()
    for ax, lake in zip(axes.flat, lakes):  # noqa: B905 - the grid may have more axes than lakes
        course = lake.course
        draw_course(ax, course, fontsize=8.0)
        lo, hi = course.boundary.min(axis=0), course.boundary.max(axis=0)
        size = float(max(hi - lo))
        for b, (x, y, yaw) in enumerate(course.starts):
            draw_boat(ax, x, y, yaw, BOAT_COLORS[b % len(BOAT_COLORS)], length_m=0.04 * size)
        draw_wind(ax, (hi[0], hi[1] + 0.08 * size), wind, 0.12 * size, "wind", fontsize=8.0)
        ax.set_xlim(lo[0] - 0.05 * size, hi[0] + 0.05 * size)
        ax.set_ylim(lo[1] - 0.05 * size, hi[1] + 0.15 * size)
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
        ax.set_title(f"seed {lake.seed} (draw {lake.attempt}): {diameter_m(course.boundary):.0f} m across, "
                     f"{len(course.targets)} targets", fontsize=9)
    for ax in list(axes.flat)[len(lakes):]:
        ax.axis("off")
    return save_figure(fig, path)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="sail-lake", description=__doc__.split("\n\n")[0])
    p.add_argument("seeds", type=int, nargs="+", metavar="SEED", help="lake seeds (integers >= 0)")
    p.add_argument("--out", type=Path, default=None, help="a folder (lake_SEED.yaml each) or, for one seed, a .yaml")
    p.add_argument("--png", type=Path, default=None, help="draw the lakes into this PNG")
    p.add_argument("--columns", type=int, default=COLUMNS, help="lakes per row of the PNG (default %(default)s)")
    p.add_argument("--contact-resets", action=argparse.BooleanOptionalAction, default=False,
                   help="check the lakes in a world where a boat that touches restarts at its start (sail-demo's "
                        "default; sail_sim's default is --no-contact-resets)")
    args = p.parse_args(argv)
    if args.out is None and args.png is None:
        p.error("nothing to write: give --out, --png or both")
    if min(args.seeds) < 0 or args.columns < 1:
        p.error("seeds must be >= 0 and --columns at least 1")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    from sail_sim.core import WorldConfig
    from sail_teleop.core import sailable_lake

    world = WorldConfig(contact_resets_to_start=args.contact_resets)
    try:
        paths = lake_paths(args.seeds, args.out) if args.out is not None else []
        lakes = [sailable_lake(seed, world) for seed in args.seeds]
    except ValueError as exc:
        print(f"sail-lake: error: {exc}", file=sys.stderr)
        return 2
    for lake, path in zip(lakes, paths):  # noqa: B905 - no paths without --out
        write_lake_yaml(lake, path)
        refused = f", {len(lake.rejected)} draws refused before" if lake.rejected else ""
        print(f"seed {lake.seed}: draw {lake.attempt}{refused} -> {path}")
    if args.png is not None:
        print(draw_lakes(lakes, world, args.png, args.columns))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
