"""The teacher taking over robots in the headless trainer: sail_teleop's ``Takeover`` on the trainer's frames.

Every frame the supervision proposes the robot the teacher would sail and its action (it watches the robots in
every phase); the proposal is taken only while the agent is in ANCHOR (the teacher's own boat anchored): the
robot's action is then the teacher's, and the agent learns that frame as the teacher's with the next frame's
states (``SharedAgent.step``'s ``taught``). agent_node takes autopilot_node's proposals the same way.
"""

from __future__ import annotations

import numpy as np
from sail_agent.core import NO_TEACHER, Phase, take_teacher_actions


def make_takeover(config, course, world_config=None):
    """The teacher's supervision of every robot (sail_teleop core), in ``world_config`` (default: the config's)."""
    from sail_teleop.core.takeover import Takeover

    t = config.trainer
    robots = [b for b, name in enumerate(t.boats) if name not in t.teacher_boats]
    return Takeover(course, config.world if world_config is None else world_config, robots, config.teacher)


def teacher_takes(takeover, obs, phase: Phase, actions: np.ndarray, taught: np.ndarray,
                  teacher_actions: np.ndarray) -> None:
    """This frame's proposal of ``takeover``, as the agent takes it (``take_teacher_actions``): applied to
    ``actions`` (B,) in ANCHOR, ``taught`` (B,) set to the robot the teacher sails; ``teacher_actions`` (B,) is
    scratch."""
    boat, action = takeover.propose(obs)
    teacher_actions[:] = NO_TEACHER
    if boat >= 0:
        teacher_actions[boat] = action
    take_teacher_actions(phase, actions, teacher_actions, taught)
    if boat >= 0 and taught[boat]:
        takeover.accepted(boat)
