"""Compile (or load from numba's cache) every kernel the agent runs, before its first frame.

With an empty numba cache the first call of each kernel takes seconds: the first frame, the end of the
recording (the partition, or the network's pre-training) and the first update would each stall a lockstep
graph past its timeouts. ``compile_kernels`` runs a scratch agent of the same learner through every phase's
first frames on made-up inputs (a few recorded frames, a teacher round of target rewards, learning frames,
some of them taught by the teacher's takeover), so that the real agent's kernels are compiled before a node
listens; the scratch agent is then dropped. Kernels are typed by their arguments' types, not their sizes, so a
scratch agent of a tiny partition and network compiles the same code.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from sail_agent.core.agent import SharedAgent
from sail_agent.core.config import AgentConfig, Phase
from sail_agent.core.takeover import NO_TEACHER, take_teacher_actions

RECORDED_FRAMES = 8  # made-up teacher states recorded before its round ends


def compile_kernels(config: AgentConfig, boat_names: Sequence[str], teacher_boats: Sequence[str],
                    state_size: int) -> SharedAgent:
    """Step a scratch agent like ``config``'s through recording, its end and a few learning frames; returns it
    (what it went through shows which kernels ran)."""
    scratch = replace(config, m=2, kmeans_iterations=1, record_rounds=1, teach_rounds=1, anchor_steps=1,
                      total_steps=10**6, evaluate=False, pretrain_updates=1, batch_size=2, hidden_units=2,
                      train_every_steps=1)
    # The schedule needs a teacher to reach its learning frames; an evaluating agent may have none (which
    # boat teaches changes no kernel's types).
    agent = SharedAgent(scratch, boat_names, list(teacher_boats) or list(boat_names[:1]), state_size)
    rng = np.random.default_rng(0)
    n = len(boat_names)
    applied = np.ones(n, dtype=np.int64)
    targets = RECORDED_FRAMES + scratch.targets_per_round
    taught = np.zeros(n, dtype=np.bool_)
    for k in range(targets + 4):
        rewards = np.full(n, -1.0)
        if RECORDED_FRAMES <= k < targets:
            rewards[agent.is_teacher] = scratch.target_reward  # the teacher's round: the recording ends
        decision = agent.step(rng.normal(size=(n, state_size)), rewards, applied, taught=taught)
        teacher_actions = np.where(agent.is_teacher, NO_TEACHER, applied)  # the teacher takes over every robot
        take_teacher_actions(Phase.ANCHOR, np.array(decision.actions, dtype=np.int64), teacher_actions, taught)
    return agent
