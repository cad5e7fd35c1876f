"""``SailingParallelEnv``: the paper's three boats in one world as a PettingZoo ParallelEnv."""

from __future__ import annotations

import os

import numpy as np
from pettingzoo import ParallelEnv
from sail_perception.core import PerceptionConfig
from sail_sim.core import Course, WorldConfig

from sail_bringup.envs import spaces
from sail_bringup.envs.fleet import Fleet, StartJitter
from sail_bringup.envs.render import CourseRaster
from sail_bringup.envs.sailing import MAX_EPISODE_STEPS

BOATS = ("teacher", "robot1", "robot2")


class SailingParallelEnv(ParallelEnv):
    """The paper's three boats (agents "teacher", "robot1", "robot2") sailing the same world at once.

    Every agent has ``SailingEnv``'s spaces, actions, rewards and info (see its docstring): each boat
    is steered by its own action, sees its own state and gets its own World reward. The boats do not
    collide; they share the World (frame, wind). Boat b starts at the course's start b (the default
    course: three starts 25 m apart), jittered per boat with ``start_jitter``.

    ### Episode End
    An agent terminates when its boat completes a round, or touches the boundary with
    ``terminate_on_contact`` (the default); its boat is then anchored (held, reward 0, no events) and the
    agent leaves ``agents``. Every agent still sailing is truncated after ``max_episode_steps`` frames
    (MAX_EPISODE_STEPS = 3000 by default). ``step`` takes the actions of the agents in ``agents``.

    ### Seeding
    ``reset(seed=...)`` seeds the environment's generator (``np_random``), from which each reset draws the
    World's seed and then the jittered starts, boat by boat: same seed and actions, same trajectories.
    ``info["teacher_action"]`` (with ``teacher_actions``) gives each boat its own scripted teacher.
    """

    metadata = {"name": "sailing_v0", "render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(self, render_mode: str | None = None, world_config: WorldConfig | None = None,
                 course: Course | str | os.PathLike | None = None, perception_config: PerceptionConfig | None = None,
                 start_jitter: StartJitter | None = None, terminate_on_contact: bool = True,
                 teacher_actions: bool = False, max_episode_steps: int = MAX_EPISODE_STEPS):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if max_episode_steps < 1:
            raise ValueError(f"max_episode_steps must be >= 1, got {max_episode_steps}")
        self.render_mode = render_mode
        self.fleet = Fleet(BOATS, world_config, course, perception_config, start_jitter, teacher_actions)
        self.world = self.fleet.world
        self.terminate_on_contact = bool(terminate_on_contact)
        self.max_episode_steps = int(max_episode_steps)
        self.metadata = {**self.metadata, "render_fps": self.fleet.world_config.frame_rate_hz}
        self.possible_agents = list(BOATS)
        self.agents: list[str] = []
        self._index = {name: b for b, name in enumerate(BOATS)}
        observation_space = spaces.observation_space(self.fleet.world_config, self.fleet.perception_config)
        self.observation_spaces = {a: observation_space for a in BOATS}
        self.action_spaces = {a: spaces.action_space() for a in BOATS}
        self._raster = CourseRaster(self.fleet.course) if render_mode == "rgb_array" else None
        self.np_random = None
        self._steps = 0

    def observation_space(self, agent: str):
        return self.observation_spaces[agent]

    def action_space(self, agent: str):
        return self.action_spaces[agent]

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None or self.np_random is None:
            self.np_random = np.random.default_rng(seed)
        self.fleet.reset(self.np_random)
        self.agents = list(BOATS)
        self._steps = 0
        states = self.fleet.states()
        return ({a: states[b] for b, a in enumerate(BOATS)},
                {a: self.fleet.info(b) for b, a in enumerate(BOATS)})

    def step(self, actions: dict):
        missing = [a for a in self.agents if a not in actions]
        unknown = [a for a in actions if a not in self.agents]
        if missing or unknown:
            raise ValueError(f"step needs exactly one action per agent in {self.agents}: "
                             f"missing {missing}, not sailing {unknown}")
        commands = np.full(len(BOATS), 1, dtype=np.int64)  # anchored boats hold whatever they are given
        for agent, action in actions.items():
            if not self.action_spaces[agent].contains(action):
                raise ValueError(f"the action of {agent} must be one of 0, 1, 2 (Discrete(3)), got {action!r}")
            commands[self._index[agent]] = action
        result = self.fleet.step(commands)
        self._steps += 1
        states = self.fleet.states()
        observations, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for agent in self.agents:
            b = self._index[agent]
            observations[agent] = states[b]
            rewards[agent] = float(result.reward[b])
            terminations[agent] = bool(result.round_complete[b]
                                       or (self.terminate_on_contact and result.boundary_contact[b]))
            truncations[agent] = not terminations[agent] and self._steps >= self.max_episode_steps
            infos[agent] = self.fleet.info(b, result)
        for agent in list(self.agents):
            if terminations[agent] or truncations[agent]:
                self.world.set_anchored(self._index[agent], True)
                self.agents.remove(agent)
        return observations, rewards, terminations, truncations, infos

    def render(self):
        if self._raster is None:
            return None
        obs = self.fleet.observation
        return self._raster.frame(obs.pose, obs.target_index)

    def close(self):
        pass


def parallel_env(**kwargs) -> SailingParallelEnv:
    """PettingZoo's constructor convention: ``parallel_env(**kwargs)`` is ``SailingParallelEnv(**kwargs)``."""
    return SailingParallelEnv(**kwargs)
