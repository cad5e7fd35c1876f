"""What both environments step: a World, the perception's state of each boat, its starts and its teachers.

``Fleet`` calls the cores exactly as the headless trainer does (``sail_bringup.exp_loop``): the World's
scans and apparent wind go through ``NearnessFourier.state``, an action index becomes the World's yaw
rate through ``sail_agent.core.yaw_rate_of_action`` at the world's turn rate, the rewards and events are
the World's ``StepResult``. The state is the float64 one rounded once to float32.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os

import numpy as np
from sail_agent.core import yaw_rate_of_action
from sail_perception.core import NearnessFourier, PerceptionConfig
from sail_sim.core import Course, StepResult, World, WorldConfig, default_course
from sail_sim.core.starts import jittered_start


@dataclass(frozen=True)
class StartJitter:
    """A seeded variation of each boat's course start: the position uniform in a disc of ``radius_m`` about
    it, the heading uniform within +- ``heading_deg`` of its heading (the trainer's evaluation defaults)."""

    radius_m: float = 5.0
    heading_deg: float = 45.0

    def __post_init__(self) -> None:
        for name in ("radius_m", "heading_deg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"StartJitter.{name} must be finite and >= 0, got {value}")


def course_of(course: Course | str | os.PathLike | None) -> Course:
    """A Course from a Course, a course YAML file, or None (sail_sim's default course)."""
    if course is None:
        return default_course()
    if isinstance(course, Course):
        return course.validate()
    return Course.from_yaml(course)


def perception_of(world_config: WorldConfig, perception_config: PerceptionConfig | None) -> PerceptionConfig:
    """The perception for the world's scans: the default one with the world's ray count, or the one given
    if its ray count is the world's."""
    if perception_config is None:
        return PerceptionConfig(n_rays=world_config.n_rays)
    if perception_config.n_rays != world_config.n_rays:
        raise ValueError(f"PerceptionConfig.n_rays = {perception_config.n_rays} differs from the world's "
                         f"WorldConfig.n_rays = {world_config.n_rays}")
    return perception_config


class Fleet:
    """The boats of an environment in one World, their states, and optionally each one's scripted teacher."""

    def __init__(self, boat_names: tuple[str, ...], world_config: WorldConfig | None, course, perception_config,
                 start_jitter: StartJitter | None, teacher_actions: bool):
        self.world_config = world_config or WorldConfig()
        self.course = course_of(course)
        self.perception_config = perception_of(self.world_config, perception_config)
        self.world = World(self.world_config, self.course, boat_names)
        self.perception = NearnessFourier(self.perception_config)
        self.start_jitter = start_jitter
        self.turn_rate_radps = self.world_config.max_yaw_rate_radps
        self.teachers = None
        if teacher_actions:
            from sail_teleop.core import Autopilot

            self.teachers = [Autopilot(self.course, self.world_config) for _ in boat_names]
        self.observation = self.world.observe()

    def reset(self, rng: np.random.Generator) -> None:
        """Frame 0: the World reseeded from ``rng`` (its wind variation), every boat released at its start
        (jittered from ``rng`` if the fleet has a StartJitter), every teacher back to its first target."""
        world = self.world
        world.seed = int(rng.integers(2**63))
        world.reset()
        if self.start_jitter is not None:
            for b in range(world.n_boats):
                x, y, yaw = jittered_start(self.course, world.start_poses[b], self.start_jitter.radius_m,
                                           self.start_jitter.heading_deg, rng)
                world.place_boat(b, x, y, yaw)
        for teacher in self.teachers or ():
            teacher.reset()
        self.observation = world.observe()

    def states(self) -> np.ndarray:
        """(B, state_size) float32: every boat's state at the current frame, a fresh array."""
        obs = self.observation
        return self.perception.state(obs.target_ranges, obs.boundary_ranges, obs.apparent_wind_body,
                                     dtype=np.float32)

    def step(self, actions: np.ndarray) -> StepResult:
        """One frame with an action index per boat (anchored boats hold); the World's rewards and events."""
        result = self.world.step(yaw_rate_of_action(actions, self.turn_rate_radps))
        if self.teachers is not None and self.world_config.contact_resets_to_start:
            for b in np.flatnonzero(result.boundary_contact):  # the world put the boat back at its start
                self.teachers[b].reset()
        self.observation = self.world.observe()
        return result

    def info(self, b: int, result: StepResult | None = None) -> dict:
        """Boat ``b``'s info: frame, events of the last frame (names), target, rounds, pose, teacher's action."""
        obs = self.observation
        info = {
            "frame": obs.frame,
            "events": () if result is None else tuple(result.events(b)),
            "target_index": int(obs.target_index[b]),
            "rounds_completed": int(self.world.rounds_completed[b]),
            "pose": obs.pose[b].copy(),
        }
        if self.teachers is not None:
            info["teacher_action"] = int(self.teachers[b].act(obs, b))
        return info

