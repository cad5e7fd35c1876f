"""Measuring the scripted teacher on sail_sim's World: seeded varied starts and the rounds it sails.

Used by the tests and by ``bench/bench_autopilot.py``, so both report the same figures.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from sail_sim.core import Course, World, WorldConfig

from sail_teleop.core.autopilot import Autopilot, AutopilotConfig


def random_start(course: Course, world_config: WorldConfig, rng: np.random.Generator,
                 clearance_m: float = 15.0) -> tuple[float, float, float]:
    """A start pose (x m, y m, yaw rad), uniform over the area ``clearance_m`` clear of the boundary and
    outside every target, heading anywhere outside the dead zone (a boat at rest inside it stalls
    at once, whoever steers)."""
    lo, hi = course.boundary.min(axis=0), course.boundary.max(axis=0)
    wind_from = math.radians(world_config.true_wind_from_deg)
    dead_zone = math.radians(world_config.dead_zone_half_angle_deg)
    for _ in range(100_000):
        xy = lo + (hi - lo) * rng.random(2)
        if not course.inside_area(xy)[0] or course.distance_to_boundary(xy)[0] < clearance_m:
            continue
        if any(course.inside_target(i, xy)[0] for i in range(len(course.targets))):
            continue
        yaw = float(rng.uniform(-math.pi, math.pi))
        if abs((yaw - wind_from + math.pi) % (2 * math.pi) - math.pi) > dead_zone:
            return float(xy[0]), float(xy[1]), yaw
    raise ValueError(f"no start {clearance_m} m clear of the boundary and outside the targets")


@dataclass
class Sail:
    """One boat steered by an Autopilot in a World, with what the referee reported."""

    world: World
    pilot: Autopilot
    rounds: list[tuple[int, int]] = field(default_factory=list)  # (frames, boundary contacts) per round
    contacts: int = 0
    stalls: int = 0
    frames: int = 0
    target_mismatches: int = 0  # frames where the teacher's target differed from the referee's
    actions: set = field(default_factory=set)
    desired_off_wind_deg: list[float] = field(default_factory=list)
    _round_start: int = 0
    _round_contacts: int = 0

    @classmethod
    def start(cls, course: Course, world_config: WorldConfig, pose=None,
              config: AutopilotConfig | None = None) -> Sail:
        world = World(world_config, course, ("teacher",))
        if pose is not None:
            world.place_boat(0, *pose)
        return cls(world, Autopilot(course, world_config, config))

    def run(self, rounds: int, max_frames: int) -> Sail:
        """Sail until ``rounds`` rounds are complete in all or ``max_frames`` more frames have passed."""
        world, pilot = self.world, self.pilot
        wind_from = math.radians(world.config.true_wind_from_deg)
        cmd = np.zeros(1)
        for _ in range(max_frames):
            if len(self.rounds) >= rounds:
                break
            obs = world.observe()
            action = pilot.act(obs, 0)
            self.actions.add(action)
            self.target_mismatches += int(pilot.target_index != obs.target_index[0])
            self.desired_off_wind_deg.append(
                abs(math.degrees((pilot.desired_heading_rad - wind_from + math.pi) % (2 * math.pi) - math.pi)))
            cmd[0] = pilot.yaw_rates_radps[action]
            result = world.step(cmd)
            self.frames += 1
            contact = int(result.boundary_contact[0])
            self.contacts += contact
            self._round_contacts += contact
            self.stalls += int(result.stall[0])
            if result.round_complete[0]:
                self.rounds.append((self.frames - self._round_start, self._round_contacts))
                self._round_start, self._round_contacts = self.frames, 0
        return self


@dataclass(frozen=True)
class RoundFigures:
    """Round success and steps per round over several seeded starts."""

    rounds: int
    clean_fraction: float  # rounds without boundary contact
    steps_mean: float
    steps_std: float
    first_steps_mean: float  # the first round, from the start pose
    first_steps_std: float
    full_steps_mean: float  # later rounds, from target to target
    full_steps_std: float
    stalls: int
    incomplete: int  # starts that did not complete their rounds in time
    target_mismatches: int


def round_figures(course: Course, world_config: WorldConfig, n_starts: int, rounds_per_start: int = 2,
                  seed: int = 0, max_frames_per_round: int = 4000,
                  config: AutopilotConfig | None = None) -> RoundFigures:
    """Sail ``rounds_per_start`` rounds from each of ``n_starts`` random starts (seeds seed .. seed + n - 1)."""
    rounds, first, full = [], [], []
    stalls = incomplete = mismatches = 0
    for k in range(n_starts):
        rng = np.random.default_rng(seed + k)
        sail = Sail.start(course, world_config, random_start(course, world_config, rng), config)
        sail.run(rounds_per_start, max_frames_per_round * rounds_per_start)
        incomplete += int(len(sail.rounds) < rounds_per_start)
        rounds += sail.rounds
        if sail.rounds:
            first.append(sail.rounds[0][0])
            full += [frames for frames, _ in sail.rounds[1:]]
        stalls += sail.stalls
        mismatches += sail.target_mismatches
    steps = np.array([frames for frames, _ in rounds], dtype=float)

    def mean_std(values):
        return (float(np.mean(values)), float(np.std(values))) if len(values) else (math.nan, math.nan)

    return RoundFigures(len(rounds), sum(c == 0 for _, c in rounds) / max(1, len(rounds)), *mean_std(steps),
                        *mean_std(first), *mean_std(full), stalls, incomplete, mismatches)
