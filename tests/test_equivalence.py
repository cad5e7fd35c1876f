"""The node graph in lockstep and the headless trainer in wire-exact mode follow the same trajectory.

Same seed and configuration: for 5,000 frames, every frame's state vectors (as the agent
received them), rewards, applied teacher actions, chosen actions and phase are equal, and so
are the partition's generators, the discrete states and the Q-table at the end, to the bit;
for the best learner (``bc``, a Q-network), its weights at the end.
"""

from dataclasses import replace

import numpy as np
import pytest
from sail_agent.core import AgentConfig, SharedAgent, preset_values
from sail_bringup.exp_config import ExperimentConfig, TrainerConfig
from sail_bringup.exp_loop import FrameLoop, make_autopilot
from sail_bringup.graph import InProcessGraph
from sail_bringup.scenario import GraphConfig, graph_specs
from sail_common.testing import spin_until
from sail_sim.core import World

FRAMES = 5_000
M = 20
SEED = 7


class StepLog:
    """Wraps SharedAgent.step of one agent to keep what each frame went in and came out."""

    def __init__(self, agent: SharedAgent, frames: int):
        self.frames = frames
        self.rows = []
        self.q_at_end = None
        self.network_at_end = None
        self._step = agent.step
        self._agent = agent
        agent.step = self  # the instance attribute shadows the method for this object only

    def __call__(self, states, rewards, applied, present=None, taught=None):
        decision = self._step(states, rewards, applied, present, taught)
        if len(self.rows) < self.frames:
            self.rows.append((np.array(states, dtype=np.float64), np.array(rewards, dtype=np.float64),
                              np.array(applied), decision.actions.copy(), decision.phase))
            if len(self.rows) == self.frames:
                self.q_at_end = self._agent.q.copy()
                network = self._agent.network
                self.network_at_end = None if network is None else {k: v.copy() for k, v in network.params.items()}
        return decision


def agent_config(learner: str) -> AgentConfig:
    g = GraphConfig()
    return replace(AgentConfig(), m=M, seed=SEED, discretiser=g.discretiser, teach_rounds=g.teach_rounds,
                   anchor_steps=g.anchor_steps, total_steps=g.total_steps, measure_every_steps=g.measure_every_steps,
                   **preset_values(learner))


def headless_log(learner: str) -> tuple[StepLog, SharedAgent]:
    config = replace(ExperimentConfig(), agent=agent_config(learner),
                     trainer=replace(TrainerConfig(), wire_exact=True))
    course = config.make_course()
    t = config.trainer
    agent = SharedAgent(config.agent, t.boats, t.teacher_boats, 72)
    log = StepLog(agent, FRAMES)
    FrameLoop(config, World(config.world, course, t.boats), agent, make_autopilot(config, course)).run(FRAMES)
    return log, agent


def graph_log(context, learner: str) -> tuple[StepLog, SharedAgent]:
    # Timeouts above any process stall: a frame stepped without a boat would change the trajectory.
    cfg = replace(GraphConfig(), m=M, seed=SEED, lockstep_timeout_s=10.0,
                  agent_parameters=(("missing_boat_timeout_s", 10.0), *preset_values(learner).items()))
    graph = InProcessGraph(graph_specs(cfg), context)
    try:
        node = graph.nodes["agent_node"]
        # The agent is made once the world description came, in the callback that subscribes its inputs: no
        # frame can reach it before the next callback.
        spin_until(graph.executor, lambda: node.agent is not None, 30.0, "the agent's world")
        agent = node.agent
        log = StepLog(agent, FRAMES)
        spin_until(graph.executor, lambda: len(log.rows) >= FRAMES, 300.0, f"{FRAMES} frames of the graph")
        return log, agent
    finally:
        graph.destroy()


@pytest.mark.slow
@pytest.mark.parametrize("learner", ["paper", "bc"])
def test_graph_in_lockstep_and_the_wire_exact_trainer_agree(ros_context, learner):
    graph, graph_agent = graph_log(ros_context, learner)
    headless, headless_agent = headless_log(learner)
    phases = [row[4] for row in headless.rows]
    assert phases[0].value == "record" and "teach" in [p.value for p in phases], "the run must reach teaching"
    for k, (g, h) in enumerate(zip(graph.rows, headless.rows, strict=True)):
        for name, a, b in zip(("states", "rewards", "applied", "actions", "phase"), g, h, strict=True):
            same = a == b if name == "phase" else np.array_equal(a, b)
            assert same, f"frame {k}: {name} differ:\ngraph    {a}\nheadless {b}"
    if learner != "paper":
        assert graph_agent.config == headless_agent.config and graph_agent.config.learner == learner
        for name, value in headless.network_at_end.items():
            np.testing.assert_array_equal(graph.network_at_end[name], value, err_msg=name)
        assert headless_agent.network.updates > headless_agent.config.pretrain_updates
        return
    np.testing.assert_array_equal(graph_agent.discretiser.generators, headless_agent.discretiser.generators)
    states = np.concatenate([row[0] for row in headless.rows[-500:]])
    np.testing.assert_array_equal(graph_agent.discretiser.nearest(states), headless_agent.discretiser.nearest(states))
    assert np.count_nonzero(headless.q_at_end) > 0
    np.testing.assert_array_equal(graph.q_at_end, headless.q_at_end)
