"""Gymnasium and PettingZoo environments over the project's cores (no ROS).

``SailingEnv`` is one boat (Gymnasium), registered as "SailBoat-v0" when this package is imported;
``SailingParallelEnv`` the paper's three boats (PettingZoo ParallelEnv, ``parallel_env(**kwargs)``).
Both step ``sail_sim.core.World`` with ``sail_perception.core.NearnessFourier``'s state as the
observation and the paper's three actions; their docstrings are the spec.

    import gymnasium as gym
    import sail_bringup.envs  # registers SailBoat-v0
    env = gym.make("SailBoat-v0", start_jitter=sail_bringup.envs.StartJitter())
"""

import gymnasium

from sail_bringup.envs.fleet import StartJitter
from sail_bringup.envs.parallel import SailingParallelEnv, parallel_env
from sail_bringup.envs.sailing import MAX_EPISODE_STEPS, SailingEnv

ENV_ID = "SailBoat-v0"

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="sail_bringup.envs.sailing:SailingEnv",
                       max_episode_steps=MAX_EPISODE_STEPS)

__all__ = ["ENV_ID", "MAX_EPISODE_STEPS", "SailingEnv", "SailingParallelEnv", "StartJitter", "parallel_env"]
