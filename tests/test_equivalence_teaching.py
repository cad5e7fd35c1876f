"""The teacher's takeover of robots and the world's restarts are the same in the graph and the headless trainer.

The lockstep graph with autopilot_node watching both robots (``takeover_boats``), agent_node taking its offers
(the learner ``bc_takeover``) and sim_node restarting every boat after each round (``restart_every_rounds``), and the
wire-exact headless trainer with the same learner and world: for every frame the agent's inputs, the
taught robots, its decisions and the commands the robots sailed are equal, and so are the network's weights
at the end. The schedule is short, so that the teacher is anchored and takes robots over within the frames
compared. And every node compiled its kernels before frame 0: no kernel is typed anew while the graph's
frames run (with an empty numba cache, each new type stalls its frame for seconds).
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
from sail_sim.core import World, WorldConfig

from tests.graph_helpers import KernelsAtFrameZero

FRAMES = 6_000
SEED = 5
SCHEDULE = {"teach_rounds": 1, "anchor_steps": 100_000, "total_steps": 200_000, "measure_every_steps": 1_000}
RESTART_EVERY_ROUNDS = 1


class StepLog:
    """Wraps SharedAgent.step of one agent to keep what each frame went in and came out."""

    def __init__(self, agent: SharedAgent, frames: int):
        self.frames, self.rows, self.network_at_end = frames, [], None
        self._step, self._agent = agent.step, agent
        agent.step = self  # the instance attribute shadows the method for this object only

    def __call__(self, states, rewards, applied, present=None, taught=None):
        decision = self._step(states, rewards, applied, present, taught)
        if len(self.rows) < self.frames:
            taught_row = np.zeros(len(applied), dtype=bool) if taught is None else np.array(taught)
            self.rows.append((np.array(states, dtype=np.float64), np.array(rewards, dtype=np.float64),
                              np.array(applied), taught_row, decision.phase))
            if len(self.rows) == self.frames:
                self.network_at_end = {k: v.copy() for k, v in self._agent.network.params.items()}
        return decision


def headless_log() -> tuple[StepLog, FrameLoop]:
    agent = replace(AgentConfig(), seed=SEED, **SCHEDULE, **preset_values("bc_takeover"))
    config = replace(ExperimentConfig(), agent=agent,
                     world=replace(WorldConfig(), seed=SEED, restart_every_rounds=RESTART_EVERY_ROUNDS),
                     trainer=replace(TrainerConfig(), wire_exact=True))
    course, t = config.make_course(), config.trainer
    shared = SharedAgent(config.agent, t.boats, t.teacher_boats, 72)
    log = StepLog(shared, FRAMES)
    loop = FrameLoop(config, World(config.world, course, t.boats), shared, make_autopilot(config, course))
    loop.run(FRAMES)
    return log, loop


def graph_log(context) -> tuple[StepLog, object, dict]:
    robots = ["robot1", "robot2"]
    cfg = replace(GraphConfig(), seed=SEED, lockstep_timeout_s=10.0, **SCHEDULE,
                  agent_parameters=(("missing_boat_timeout_s", 10.0), ("learner", "bc_takeover")),
                  sim_parameters=(("restart_every_rounds", RESTART_EVERY_ROUNDS),),
                  autopilot_parameters=(("takeover_boats", robots),))
    graph = InProcessGraph(graph_specs(cfg), context)
    try:
        node = graph.nodes["agent_node"]
        kernels = KernelsAtFrameZero(graph.nodes["sim_node"])
        spin_until(graph.executor, lambda: node.agent is not None, 30.0, "the agent's world")
        log = StepLog(node.agent, FRAMES)
        spin_until(graph.executor, lambda: len(log.rows) >= FRAMES, 300.0, f"{FRAMES} frames of the graph")
        return log, graph.nodes["autopilot_node"], kernels.typed_since()
    finally:
        graph.destroy()


@pytest.mark.slow
def test_takeover_and_restarts_agree_between_the_graph_and_the_wire_exact_trainer(ros_context):
    graph, autopilot, typed_while_running = graph_log(ros_context)
    assert typed_while_running == {}, sorted(typed_while_running)
    headless, loop = headless_log()
    taught = np.array([row[3] for row in headless.rows])
    phases = [row[4].value for row in headless.rows]
    assert "anchor" in phases, "the run must reach the anchor phase"
    assert taught[:, 1:].any(axis=0).all(), "the teacher must take over each robot"
    assert not taught[:, 0].any()
    for k, (g, h) in enumerate(zip(graph.rows, headless.rows, strict=True)):
        for name, a, b in zip(("states", "rewards", "applied", "taught", "phase"), g, h, strict=True):
            same = a == b if name == "phase" else np.array_equal(a, b)
            assert same, f"frame {k}: {name} differ:\ngraph    {a}\nheadless {b}"
    for name, value in headless.network_at_end.items():
        np.testing.assert_array_equal(graph.network_at_end[name], value, err_msg=name)
    assert autopilot.watch.offers >= loop.takeover.frames_in_control > 0
