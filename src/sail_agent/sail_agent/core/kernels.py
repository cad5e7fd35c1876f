"""The compiled per-frame passes of SharedAgent.step: input checks and target counts, updates and choices.

Per-boat integers live in one (5, B) int64 ``memory`` (rows below), the learner's numbers in one
float64 ``settings`` vector: few arguments keep each call's dispatch cheap.
"""

from __future__ import annotations

import numba
import numpy as np

from sail_agent.core.actions import STRAIGHT
from sail_agent.core.qlearning import select_action, update_q

# Rows of the per-phase-pair role matrix (bool, (4, B)).
IS_TEACHER, LEARNS_OLD, ACTS_NEW, LEARNS_NEW = 0, 1, 2, 3
# Rows of the per-boat memory: the pending transition (s_t's cell, a_t, whether there is one),
# this frame's cell and the action chosen for the next frame.
PREV_CELL, PREV_ACTION, HAS_PREV, CELL, ACTION = 0, 1, 2, 3, 4
MEMORY_ROWS = 5
# Entries of the settings vector.
ALPHA, GAMMA, EPSILON, BETA, GREEDY_ONLY, HAS_PARTITION = 0, 1, 2, 3, 4, 5

INPUT_FAULTS = {1: "non-finite state", 2: "non-finite reward", 3: "applied action not in 0..2"}


@numba.njit(cache=True)
def prepare_frame(states, rewards, applied, present, is_teacher, target_reward, targets):
    """Validate present boats' inputs: (boat, fault code of INPUT_FAULTS, 0) on a fault; else count
    targets into ``targets`` and return (-1, targets of the slowest teacher, summed reward of present boats)."""
    n_boats, d = states.shape
    for b in range(n_boats):
        if not present[b]:
            continue
        for k in range(d):
            if not np.isfinite(states[b, k]):
                return b, 1, 0.0
        if not np.isfinite(rewards[b]):
            return b, 2, 0.0
        if is_teacher[b] and (applied[b] < 0 or applied[b] > 2):
            return b, 3, 0.0
    total = 0.0
    slowest_teacher = -1
    for b in range(n_boats):
        if present[b]:
            total += rewards[b]
            if rewards[b] >= target_reward:
                targets[b] += 1
        if is_teacher[b] and (slowest_teacher < 0 or targets[b] < slowest_teacher):
            slowest_teacher = targets[b]
    return -1, max(slowest_teacher, 0), total


@numba.njit(cache=True, inline="always")
def _learn(q, settings, rewards, applied, present, roles, memory):
    """Update Q(s_t, a_t) of every present boat that learned in the old phase, in boat order."""
    for b in range(present.shape[0]):
        if present[b] and roles[LEARNS_OLD, b] and memory[HAS_PREV, b]:
            a = applied[b] if roles[IS_TEACHER, b] else memory[PREV_ACTION, b]
            update_q(q, memory[PREV_CELL, b], a, rewards[b], memory[CELL, b], settings[ALPHA], settings[GAMMA])


@numba.njit(cache=True, inline="always")
def _act(q, settings, applied, present, roles, memory, uniforms):
    """Choose a_{t+1} of every present boat and remember (s_{t+1}, a_{t+1}) for those that learn next."""
    has_partition = settings[HAS_PARTITION] != 0.0
    greedy_only = settings[GREEDY_ONLY] != 0.0
    for b in range(present.shape[0]):
        if not present[b]:
            memory[HAS_PREV, b] = 0
            continue
        cell = memory[CELL, b]
        if roles[IS_TEACHER, b]:
            memory[ACTION, b] = applied[b]
        elif roles[ACTS_NEW, b] and has_partition:
            memory[ACTION, b] = select_action(q[cell], uniforms[b, 0], uniforms[b, 1], settings[EPSILON],
                                              settings[BETA], greedy_only)
        else:
            memory[ACTION, b] = STRAIGHT
        if has_partition and roles[LEARNS_NEW, b]:
            memory[PREV_CELL, b] = cell
            memory[PREV_ACTION, b] = memory[ACTION, b]
            memory[HAS_PREV, b] = 1
        else:
            memory[HAS_PREV, b] = 0


@numba.njit(cache=True)
def learn_and_act(q, settings, rewards, applied, present, roles, memory, uniforms):
    """Steps 4 and 5 of SharedAgent.step in one compiled pass; ``memory[CELL]`` holds this frame's cells."""
    if settings[HAS_PARTITION] != 0.0:
        _learn(q, settings, rewards, applied, present, roles, memory)
    _act(q, settings, applied, present, roles, memory, uniforms)
