"""``SailingEnv``: one boat of the paper's sailing world as a Gymnasium environment (registered as SailBoat-v0)."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np
from sail_perception.core import PerceptionConfig
from sail_sim.core import Course, WorldConfig

from sail_bringup.envs import spaces
from sail_bringup.envs.fleet import Fleet, StartJitter
from sail_bringup.envs.render import CourseRaster

MAX_EPISODE_STEPS = 3000  # SailBoat-v0's time limit: 75 s of sim time, about twice the teacher's first round


class SailingEnv(gym.Env):
    """One sailing boat learning to sail a course's round, after the paper (``sail_sim.core.World``).

    ### Description
    A boat sails in a navigable area under a true wind from East-North-East (10 m/s) and must enter the
    course's target areas in turn (default course: 200 m x 80 m, east then west: a round). It can only
    turn; the sail trims itself, so its speed is the wind's doing, and it cannot sail within about 30 deg
    of the wind (a tack is needed to go upwind). The world, referee and perception are the project's
    cores, called as the headless trainer calls them.

    ### Action Space
    ``Discrete(3)``, the paper's actions (``sail_agent.core``'s indices, mapped by ``yaw_rate_of_action``):

    | Num | Action                                        |
    |-----|-----------------------------------------------|
    | 0   | turn left (counter-clockwise) at the turn rate |
    | 1   | straight                                      |
    | 2   | turn right (clockwise) at the turn rate       |

    The turn rate is the world's ``max_yaw_rate_radps`` (1 deg per frame at 40 frames/s by default).

    ### Observation Space
    ``Box(72,)`` float32 for the default perception: ``sail_perception.core.NearnessFourier``'s state of
    the boat, the float64 state rounded once to float32 (what ``perception_node`` publishes):

    | Index  | Observation                                                            | Min  | Max   |
    |--------|------------------------------------------------------------------------|------|-------|
    | 0      | a0 of the target nearness exp(-d / 25 m), x 0.5                        | 0    | 0.5   |
    | 1-34   | a1, b1, ..., a17, b17 of the target nearness, x 2                      | -4   | 4     |
    | 35     | a0 of the boundary nearness, x 0.5                                     | 0    | 0.5   |
    | 36-69  | a1, b1, ..., a17, b17 of the boundary nearness, x 2                    | -4   | 4     |
    | 70, 71 | apparent wind x, y in the boat frame (m/s, the direction it flows), x 0.5 | -27.4, -10 | 5, 10 |

    The wind bounds are derived from the physics in ``spaces.apparent_wind_bounds_mps`` (with gusts
    there is none: +-inf); every finite bound is widened by one float32 step for the rounding. Other
    perception settings change the size and bounds accordingly.

    ### Rewards
    The World's, per frame, by precedence: -10000 on a boundary contact, -2000 on a stall (slower
    than 1 m/s heading into the wind's dead zone, once per stall), +1000 on entering the current
    target, else -1 (``WorldConfig`` reward fields).

    ### Starting State
    Frame 0 of the World with the boat at rest at the course's first start (the default course: the
    middle, heading across the wind). With ``start_jitter`` a ``StartJitter``, the start moves uniformly
    within a disc of ``radius_m`` and the heading within +- ``heading_deg``, kept inside the area, 2 m
    clear of the boundary and outside the targets.

    ### Episode End
    1. Termination: the boat completes a round (enters the last target of the course), or, with
       ``terminate_on_contact`` (the default), touches the boundary. Without it a contact is only its
       reward: the World zeroes the velocity and the boat may turn away (or, with
       ``WorldConfig.contact_resets_to_start``, the World puts it back at the course's start, unjittered).
    2. Truncation: SailBoat-v0 wraps the environment in a TimeLimit of MAX_EPISODE_STEPS = 3000 frames
       (``gymnasium.make(..., max_episode_steps=N)`` sets another); the class itself never truncates.

    ### Seeding
    ``reset(seed=...)`` seeds ``self.np_random``, from which each reset draws the World's seed (its wind
    shifts and gusts, off by default) and then the jittered start: the same seed and actions give the
    same trajectory bit for bit.

    ### Arguments
    ``render_mode`` (None or "rgb_array": the course from above, north up, the boat a triangle),
    ``world_config`` (``sail_sim.core.WorldConfig``), ``course`` (a ``Course``, a course YAML file, or
    None for sail_sim's default course), ``perception_config`` (``PerceptionConfig``; default: the
    paper's, with the world's ray count), ``start_jitter``, ``terminate_on_contact``, and
    ``teacher_actions``: if true, ``info["teacher_action"]`` is the scripted teacher's action
    (``sail_teleop.core.Autopilot``) for the returned observation, for imitation learning.

    ### Info
    ``frame``, ``events`` (names of the last frame's events: target_reached, round_complete,
    boundary_contact, stall), ``target_index``, ``rounds_completed``, ``pose`` (x m, y m, yaw rad),
    and ``teacher_action`` when asked for.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 40}

    def __init__(self, render_mode: str | None = None, world_config: WorldConfig | None = None,
                 course: Course | str | os.PathLike | None = None, perception_config: PerceptionConfig | None = None,
                 start_jitter: StartJitter | None = None, terminate_on_contact: bool = True,
                 teacher_actions: bool = False):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        self.render_mode = render_mode
        self.fleet = Fleet(("boat",), world_config, course, perception_config, start_jitter, teacher_actions)
        self.world = self.fleet.world
        self.terminate_on_contact = bool(terminate_on_contact)
        self.metadata = {**self.metadata, "render_fps": self.fleet.world_config.frame_rate_hz}
        self.action_space = spaces.action_space()
        self.observation_space = spaces.observation_space(self.fleet.world_config, self.fleet.perception_config)
        self._raster = CourseRaster(self.fleet.course) if render_mode == "rgb_array" else None
        self._actions = np.zeros(1, dtype=np.int64)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.fleet.reset(self.np_random)
        return self.fleet.states()[0], self.fleet.info(0)

    def step(self, action):
        if not self.action_space.contains(action):
            raise ValueError(f"action must be one of 0, 1, 2 (Discrete(3)), got {action!r}")
        self._actions[0] = action
        result = self.fleet.step(self._actions)
        terminated = bool(result.round_complete[0] or (self.terminate_on_contact and result.boundary_contact[0]))
        return self.fleet.states()[0], float(result.reward[0]), terminated, False, self.fleet.info(0, result)

    def render(self):
        if self._raster is None:
            return None
        obs = self.fleet.observation
        return self._raster.frame(obs.pose, obs.target_index)
