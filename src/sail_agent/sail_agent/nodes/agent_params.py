"""agent_node's parameters: the learner's and the schedule's (AgentConfig), the boats, checkpoints, timing."""

from __future__ import annotations

from dataclasses import dataclass

from sail_common.params import ParamSpec
from sail_common.qos import STEPPING_MODES

from sail_agent.core import DISCRETISERS, WORLD_FIELDS, AgentConfig

_DEFAULTS = AgentConfig()


def _boats_check(value):
    if not value:
        return "boats must not be empty"
    if len(set(value)) != len(value):
        return f"boats must be distinct, got {list(value)}"
    return None


SPECS = [
    ParamSpec("boats", ["teacher", "robot1", "robot2"], "every boat the agent serves, in update order",
              read_only=True, check=_boats_check),
    ParamSpec("teacher_boats", ["teacher"], "boats driven by the teacher (their applied actions teach Q)",
              read_only=True),
    ParamSpec("mode", "realtime", "stepping mode of the sim (QoS of the per-frame streams)",
              choices=STEPPING_MODES, read_only=True),
    ParamSpec("state_size", 72, "length of every state vector; other lengths are dropped", low=1, high=100000,
              read_only=True),
    ParamSpec("m", _DEFAULTS.m, "number of Voronoi generators (discrete states)", low=1, high=100000,
              read_only=True),
    ParamSpec("alpha", _DEFAULTS.alpha, "learning rate", low=0.0, high=1.0, read_only=True),
    ParamSpec("gamma", _DEFAULTS.gamma, "discount per frame", low=0.0, high=1.0, read_only=True),
    ParamSpec("epsilon", _DEFAULTS.epsilon, "probability of a softmax instead of a greedy choice", low=0.0,
              high=1.0, read_only=True),
    ParamSpec("beta", _DEFAULTS.beta, "softmax inverse temperature (1/reward unit)", low=0.0, high=1000.0,
              read_only=True),
    ParamSpec("discretiser", _DEFAULTS.discretiser, "how generators are chosen from the recorded states",
              choices=DISCRETISERS, read_only=True),
    ParamSpec("kmeans_iterations", _DEFAULTS.kmeans_iterations, "Lloyd iterations of k-means", low=1, high=10000,
              read_only=True),
    ParamSpec("record_rounds", _DEFAULTS.record_rounds, "teacher rounds recorded before partitioning", low=1,
              high=1000, read_only=True),
    ParamSpec("teach_rounds", _DEFAULTS.teach_rounds, "teacher rounds per teaching phase", low=0, high=100000,
              read_only=True),
    ParamSpec("anchor_steps", _DEFAULTS.anchor_steps, "frames per anchor phase", low=0, high=10**12,
              read_only=True),
    ParamSpec("total_steps", _DEFAULTS.total_steps, "frames until the schedule is done", low=0, high=10**12,
              read_only=True),
    ParamSpec("measure_every_steps", _DEFAULTS.measure_every_steps, "window of the summed-reward measurement",
              low=1, high=10**12, read_only=True),
    ParamSpec("seed", _DEFAULTS.seed, "seed of the agent's random generator", low=0, high=2**62, read_only=True),
    ParamSpec("evaluate", False, "greedy acting without updates or schedule (needs resume from a checkpoint)",
              read_only=True),
    ParamSpec("checkpoint_path", "", "checkpoint file ('' = no checkpoints)", read_only=True),
    ParamSpec("checkpoint_interval_steps", 100_000, "frames between periodic checkpoints (0 = only on shutdown "
              "and on request)", low=0, high=10**12, read_only=True),
    ParamSpec("resume", False, "load checkpoint_path at start if it exists (it must match these parameters "
              "and the world)", read_only=True),
    ParamSpec("missing_boat_timeout_s", 0.5, "steady-clock time after a frame's first message after which it "
              "goes on without the boats still missing", low=0.001, high=60.0, read_only=True),
]


@dataclass(frozen=True)
class AgentNodeParams:
    boats: list
    teacher_boats: list
    mode: str
    state_size: int
    m: int
    alpha: float
    gamma: float
    epsilon: float
    beta: float
    discretiser: str
    kmeans_iterations: int
    record_rounds: int
    teach_rounds: int
    anchor_steps: int
    total_steps: int
    measure_every_steps: int
    seed: int
    evaluate: bool
    checkpoint_path: str
    checkpoint_interval_steps: int
    resume: bool
    missing_boat_timeout_s: float

    def agent_config(self) -> AgentConfig:
        """The AgentConfig of these parameters; its world values are unset (``in_world`` sets them)."""
        names = [n for n in AgentConfig.__dataclass_fields__ if n not in WORLD_FIELDS]
        return AgentConfig(**{n: getattr(self, n) for n in names})
