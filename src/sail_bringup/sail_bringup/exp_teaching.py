"""The headless trainer's teaching beyond the paper's: the teacher taking over robots, and many lakes in one run.

``teacher_takes``: sail_teleop's ``Takeover`` on the trainer's frames.

Every frame the supervision proposes the robot the teacher would sail and its action (it watches the robots in
every phase); the proposal is taken only while the agent is in ANCHOR (the teacher's own boat anchored): the
robot's action is then the teacher's, and the agent learns that frame as the teacher's with the next frame's
states (``SharedAgent.step``'s ``taught``). agent_node takes autopilot_node's proposals the same way.

``sail_to``: the run moves on to another lake (``TrainerConfig.train_lakes``): a World on the new course takes
over the old one's frame, generators, wind and anchoring with every boat at the new course's starts; the
teacher and its supervision are made for the new course (the supervision's counts go on), and no transition
spans the move.
"""

from __future__ import annotations

import numpy as np
from sail_agent.core import NO_TEACHER, Phase, take_teacher_actions


def sail_to(loop, course) -> None:
    """Move ``loop`` (a FrameLoop) and all its boats to ``course`` (see the module docstring)."""
    from sail_sim.core import World
    from sail_sim.core.kernels import I_ANCHORED
    from sail_sim.core.world import restore_world_state, world_state

    from sail_bringup.exp_loop import make_autopilot

    old, config = loop.world, loop.config
    world = World(old.config, course, old.boat_names, seed=old.seed)
    values, arrays = world_state(old)  # the frame, the generators and the wind go on
    _, fresh = world_state(world)  # every boat at the new course's starts, at rest
    fresh["wind"] = arrays["wind"]
    fresh["istate"][:, I_ANCHORED] = arrays["istate"][:, I_ANCHORED]
    restore_world_state(world, values, fresh)
    loop.world, loop.autopilot = world, make_autopilot(config, course)
    if loop.takeover is not None:
        old_takeover, loop.takeover = loop.takeover, make_takeover(config, course)
        loop.takeover.takeovers, loop.takeover.frames_in_control = old_takeover.takeovers, \
            old_takeover.frames_in_control  # the run's counts go on
    loop.taught[:] = False
    loop.agent.forget_pending()


def make_takeover(config, course, world_config=None):
    """The teacher's supervision of every robot (sail_teleop core), in ``world_config`` (default: the config's);
    with ``teacher_model`` person-model a robot taken over is sailed by a person's hands too (a PersonTeacher per
    robot, seeded by the run's seed and the robot)."""
    from sail_teleop.core import PersonConfig, PersonTeacher
    from sail_teleop.core.takeover import Takeover

    t = config.trainer
    world_config = config.world if world_config is None else world_config
    robots = [b for b, name in enumerate(t.boats) if name not in t.teacher_boats]
    make_pilot = None
    if t.teacher_model == "person-model":
        def make_pilot(robot: int):
            return PersonTeacher(course, world_config, config.teacher,
                                 PersonConfig(seed=config.world.seed * 1000 + robot))
    return Takeover(course, world_config, robots, config.teacher, make_pilot)


def teacher_takes(takeover, obs, phase: Phase, actions: np.ndarray, taught: np.ndarray,
                  teacher_actions: np.ndarray) -> None:
    """This frame's proposal of ``takeover``, as the agent takes it (``take_teacher_actions``): applied to
    ``actions`` (B,) in ANCHOR, ``taught`` (B,) set to the robot the teacher sails; ``teacher_actions`` (B,) is
    scratch."""
    boat, action = takeover.propose(obs)
    teacher_actions[:] = NO_TEACHER
    new = boat >= 0 and not taught[boat]
    if boat >= 0:
        teacher_actions[boat] = action
    take_teacher_actions(phase, actions, teacher_actions, taught)
    if boat >= 0 and taught[boat]:
        takeover.accepted(boat, new)
