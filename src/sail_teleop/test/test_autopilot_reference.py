"""The autopilot's decisions frame by frame against a recorded reference.

``data/autopilot_decisions.npz`` holds, for each run below, the action and tack of every frame
and the SHA-256 of the desired headings (float64 bytes), as the autopilot decided them on x86-64
with this workspace's pinned numpy and numba. A change to the decision code that is meant to keep
the decisions (a refactor) must reproduce them bit for bit. To record anew after a deliberate
change of behaviour: ``python src/sail_teleop/test/test_autopilot_reference.py``.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
import pytest
from sail_sim.core import Course, World, WorldConfig, default_course
from sail_teleop.core import Autopilot
from sail_teleop.core.evaluation import random_start

REFERENCE = Path(__file__).with_name("data") / "autopilot_decisions.npz"


def concave_course() -> Course:
    """A spit of land between targets: the corner waypoint, and shore contacts (the escape heading)."""
    boundary = [(-60, -60), (60, -60), (60, 60), (10, 60), (0, 0), (-10, 60), (-60, 60)]
    targets = ([(25, 15), (40, 15), (40, 30), (25, 30)], [(-40, 15), (-25, 15), (-25, 30), (-40, 30)],
               [(-8, -45), (8, -45), (8, -33), (-8, -33)])
    return Course(boundary=boundary, targets=targets, starts=[(0.0, -10.0, 0.0)],
                  target_names=("a", "b", "c")).validate()


def runs() -> dict[str, tuple]:
    """name -> (course, world config, start pose or None, frames)."""
    course, world = default_course(), WorldConfig()
    gusty = WorldConfig(seed=3, wind_shift_std_deg=5.0, wind_gust_std_fraction=0.1, contact_resets_to_start=True)
    table = {f"default_seed{s}": (course, world, random_start(course, world, np.random.default_rng(s)), 20_000)
             for s in (0, 1, 2)}
    table["concave"] = (concave_course(), world, None, 12_000)
    table["shore"] = (course, world, (-99.95, 13.7, math.radians(-38.0)), 3_000)
    table["gusty_resets"] = (course, gusty, random_start(course, gusty, np.random.default_rng(103)), 10_000)
    return table


def decisions(course: Course, world_config: WorldConfig, start, frames: int):
    """(actions, tacks, SHA-256 of the desired headings) of ``frames`` frames of one boat."""
    world = World(world_config, course, ("teacher",))
    if start is not None:
        world.place_boat(0, *start)
    pilot = Autopilot(course, world_config)
    actions = np.empty(frames, np.uint8)
    sides = np.empty(frames, np.uint8)
    headings = np.empty(frames)
    cmd = np.zeros(1)
    for k in range(frames):
        action = pilot.act(world.observe(), 0)
        actions[k], sides[k], headings[k] = action, pilot.side, pilot.desired_heading_rad
        cmd[0] = pilot.yaw_rates_radps[action]
        world.step(cmd)
    return actions, sides, hashlib.sha256(headings.tobytes()).hexdigest()


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as data:
        return {name: data[name] for name in data.files}


@pytest.mark.parametrize("name", list(runs()))
def test_decisions_match_the_recorded_reference(reference, name):
    actions, sides, digest = decisions(*runs()[name])
    for what, got in (("actions", actions), ("sides", sides)):
        want = reference[f"{name}_{what}"]
        differ = np.flatnonzero(got != want)
        assert differ.size == 0, f"{name}: {what} differ first at frame {differ[0]} of {want.size}"
    assert digest == str(reference[f"{name}_headings_sha256"])


def record(path: Path = REFERENCE) -> None:
    table = {}
    for name, run in runs().items():
        actions, sides, digest = decisions(*run)
        table.update({f"{name}_actions": actions, f"{name}_sides": sides, f"{name}_headings_sha256": np.array(digest)})
    path.parent.mkdir(exist_ok=True)
    np.savez_compressed(path, **table)


if __name__ == "__main__":
    record()
