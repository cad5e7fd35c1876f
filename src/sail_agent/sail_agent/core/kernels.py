"""The compiled per-frame passes of SharedAgent.step: input checks and target counts, updates and choices.

Per-boat integers live in one (5, B) int64 ``memory`` (rows below), the learner's numbers in one
float64 ``settings`` vector: few arguments keep each call's dispatch cheap.
"""

from __future__ import annotations

import numba
import numpy as np

from sail_agent.core.actions import STRAIGHT
from sail_agent.core.discretiser import cells_from_dots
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


# Columns of the per-run schedule rows of ``learn_and_act_runs``: the phase (a PHASE_* code), the step it began,
# the frames of an anchor phase, the frames of the run, the window of the summed reward.
R_PHASE, R_PHASE_START, R_ANCHOR_STEPS, R_TOTAL_STEPS, R_MEASURE_EVERY = range(5)
PHASE_TEACH, PHASE_ANCHOR, PHASE_DONE = 1, 2, 3
SCHEDULE_COLUMNS = 5


@numba.njit(cache=True, inline="always")
def _eventful(rewards, is_teacher, target_reward, schedule, step):
    """Whether frame ``step`` may change run's schedule or close a summed-reward window: then SharedAgent.step
    itself takes the frame. A TEACH phase ends only on a teacher's target, an ANCHOR phase after its frames."""
    if step % schedule[R_MEASURE_EVERY] == 0:
        return True
    phase = schedule[R_PHASE]
    if phase == PHASE_DONE:
        return False
    if step >= schedule[R_TOTAL_STEPS]:
        return True
    if phase == PHASE_ANCHOR:
        return step - schedule[R_PHASE_START] >= schedule[R_ANCHOR_STEPS]
    for b in range(rewards.shape[0]):
        if is_teacher[b] and rewards[b] >= target_reward:
            return True
    return False


@numba.njit(cache=True)
def learn_and_act_runs(fast, states, rewards, applied, present, is_teacher, target_reward, targets,  # noqa: PLR0913
                       steps, window_sums, schedules, q, q_offsets, dots, dot_offsets, norms, norm_offsets, settings,
                       roles, memory, uniforms, actions, eventful):
    # (Arrays as arguments, not packed: a tuple of arrays costs a per-frame kernel call twice the dispatch.)
    """SharedAgent.step of the tabular learner for every run r with fast[r], their boats stacked run after run
    (B = memory.shape[2] per run), on a frame that changes nothing but Q and the boats' memory: the same input
    checks and target counts, the summed reward, the nearest generator (``dots`` from the run's own matmul),
    updates and choices as that call, into the run's rows of ``actions``.

    Each run's Q-table (m, 3), dots (B, m) and generator norms (m,) are rows ``*_offsets[r]:*_offsets[r + 1]``
    of the flat ``q``, ``dots`` and ``norms``; ``uniforms[r]`` (B, 2) are the frame's draws of its Generator.
    A run whose frame may change its schedule or close a window (``_eventful``), or whose input is faulty, is
    left untouched with eventful[r] set: SharedAgent.step must take its frame. Returns the number of runs
    without fast[r] or with eventful[r]."""
    n_boats = memory.shape[2]
    left = 0
    for r in range(fast.shape[0]):
        eventful[r] = False
        if not fast[r]:
            left += 1
            continue
        lo, hi = r * n_boats, (r + 1) * n_boats
        step = steps[r] + 1
        if _eventful(rewards[lo:hi], is_teacher, target_reward, schedules[r], step):
            eventful[r] = True
            left += 1
            continue
        boat, _, frame_sum = prepare_frame(states[lo:hi], rewards[lo:hi], applied[lo:hi], present, is_teacher,
                                           target_reward, targets[r])
        if boat >= 0:
            eventful[r] = True
            left += 1
            continue
        steps[r] = step
        window_sums[r] += frame_sum
        m = norm_offsets[r + 1] - norm_offsets[r]
        run_q = q[q_offsets[r]:q_offsets[r + 1]].reshape((m, 3))
        run_dots = dots[dot_offsets[r]:dot_offsets[r + 1]].reshape((n_boats, m))
        cells_from_dots(run_dots, norms[norm_offsets[r]:norm_offsets[r + 1]], memory[r, CELL])
        learn_and_act(run_q, settings[r], rewards[lo:hi], applied[lo:hi], present, roles[r], memory[r], uniforms[r])
        for b in range(n_boats):
            actions[lo + b] = memory[r, ACTION, b]
    return left
