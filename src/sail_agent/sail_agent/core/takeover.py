"""The teacher's takeover of robots, as the agent takes it: the robots the teacher sails this frame.

A teacher may offer, for any frame, to sail a robot itself (sail_teleop's ``Takeover`` in the headless
trainer, autopilot_node's ``<robot>/takeover`` records in the graph): ``teacher_actions`` (B,) holds the
action it would sail each robot with, -1 for none. The offer is taken only while the agent is in ANCHOR, the
phase in which the teacher's own boat is anchored and the robots learn alone: the robot's action is then the
teacher's, and with the next frame's states its transition is the teacher's (``SharedAgent.step``'s
``taught``), learnt as a demonstration.
"""

from __future__ import annotations

import numba
import numpy as np

from sail_agent.core.config import Phase

NO_TEACHER = -1  # a robot the teacher does not sail this frame


def take_teacher_actions(phase: Phase, actions: np.ndarray, teacher_actions: np.ndarray, taught: np.ndarray) -> None:
    """In ANCHOR, every robot with a teacher's action sails it: ``actions`` (B,) takes it and ``taught`` (B,)
    marks it; in any other phase nothing is taken (``taught`` all False)."""
    _take(teacher_actions, actions, taught, phase is Phase.ANCHOR)


@numba.njit(cache=True)
def _take(teacher_actions, actions, taught, anchor):
    for b in range(teacher_actions.shape[0]):
        taught[b] = anchor and teacher_actions[b] >= 0
        if taught[b]:
            actions[b] = teacher_actions[b]
