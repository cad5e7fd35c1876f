"""The three actions of the paper: turn left, go straight, turn right, at the world's turn rate.

Index 0 = turn left (+turn rate, counter-clockwise as REP-103 yaw), 1 = straight, 2 = turn right
(-turn rate). The turn rate is the world's (``WorldDescription.turn_rate_radps``: one full turn
step per frame), so every caller passes it.
"""

from __future__ import annotations

import math

import numpy as np

TURN_LEFT = 0
STRAIGHT = 1
TURN_RIGHT = 2
N_ACTIONS = 3


def yaw_rate_of_action(action, turn_rate_radps: float):
    """The commanded yaw rate (rad/s) of an action index or an array of them."""
    return turn_rate_radps * (1 - np.asarray(action, dtype=np.int64)).astype(np.float64)


def action_of_yaw_rate(yaw_rate_radps, turn_rate_radps: float):
    """The action whose yaw rate is nearest to ``yaw_rate_radps`` (scalar or array).

    Used for the teacher, whose applied yaw rate the sim reports in ``odom``; a non-finite yaw
    rate is refused with ValueError.
    """
    if isinstance(yaw_rate_radps, float):  # one boat's (agent_node, every frame): no array on the way
        if not math.isfinite(yaw_rate_radps):
            raise ValueError(f"yaw rate must be finite, got {yaw_rate_radps!r}")
        return 1 - max(-1, min(1, round(yaw_rate_radps / turn_rate_radps)))  # round: half to even, as np.rint
    w = np.asarray(yaw_rate_radps, dtype=np.float64)
    if not np.all(np.isfinite(w)):
        raise ValueError(f"yaw rate must be finite, got {yaw_rate_radps!r}")
    steps = np.clip(np.rint(w / turn_rate_radps), -1, 1).astype(np.int64)
    action = 1 - steps
    return int(action) if action.ndim == 0 else action
