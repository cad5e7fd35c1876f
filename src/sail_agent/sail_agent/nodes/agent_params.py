"""agent_node's parameters: the learner's and the schedule's (AgentConfig), the boats, checkpoints, timing.

``learner`` names one of sail_agent's presets (``PRESETS``); the preset's values are the defaults of the other
learner parameters, so agent_node declares ``learner`` first and the rest with its preset's defaults
(``specs``). A value given beside the preset (``-p``, a params file) overrides it.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

from sail_common.params import ParamSpec
from sail_common.qos import STEPPING_MODES

from sail_agent.core import DISCRETISERS, WORLD_FIELDS, AgentConfig
from sail_agent.core.config import DEMO_LOSSES, LEARNERS, PRESETS


def _boats_check(value):
    if not value:
        return "boats must not be empty"
    if len(set(value)) != len(value):
        return f"boats must be distinct, got {list(value)}"
    return None


# Every AgentConfig field but the world's, with its description and bounds; defaults are AgentConfig's.
LEARNER_SPECS = {
    "m": ("number of Voronoi generators (discrete states)", {"low": 1, "high": 100000}),
    "alpha": ("learning rate", {"low": 0.0, "high": 1.0}),
    "gamma": ("discount per frame", {"low": 0.0, "high": 1.0}),
    "epsilon": ("probability of a softmax instead of a greedy choice", {"low": 0.0, "high": 1.0}),
    "beta": ("softmax inverse temperature (1/reward unit)", {"low": 0.0, "high": 1000.0}),
    "discretiser": ("how generators are chosen from the recorded states", {"choices": DISCRETISERS}),
    "kmeans_iterations": ("Lloyd iterations of k-means", {"low": 1, "high": 10000}),
    "record_rounds": ("teacher rounds recorded before partitioning", {"low": 1, "high": 1000}),
    "teach_rounds": ("teacher rounds per teaching phase", {"low": 0, "high": 100000}),
    "anchor_steps": ("frames per anchor phase", {"low": 0, "high": 10**12}),
    "total_steps": ("frames until the schedule is done", {"low": 0, "high": 10**12}),
    "measure_every_steps": ("window of the summed-reward measurement", {"low": 1, "high": 10**12}),
    "seed": ("seed of the agent's random generator", {"low": 0, "high": 2**62}),
    "evaluate": ("greedy acting without updates or schedule (needs resume from a checkpoint)", {}),
    "takeover": ("learn the teacher's takeovers: pair every robot's <robot>/takeover record (one per frame) with its "
                 "frames; in ANCHOR a robot the teacher sails gets the teacher's command and its frames are learnt "
                 "as the teacher's", {}),
    "reaction_steps": ("dqfd: the teacher's reaction time, frames: a demonstration's state is labelled with the "
                       "action applied this many frames later (a person: about 0.25 s; the scripted teacher: 0)",
                       {"low": 0, "high": 10000}),
    "hidden_units": ("dqfd: ReLU units of the hidden layer", {"low": 1, "high": 100000}),
    "learning_rate": ("dqfd: Adam step size", {"low": 1e-9, "high": 10.0}),
    "batch_size": ("dqfd: demonstrations (and robot transitions) per update", {"low": 1, "high": 100000}),
    "train_every_steps": ("dqfd: frames between updates", {"low": 1, "high": 10**9}),
    "pretrain_updates": ("dqfd: updates on the demonstrations when recording ends", {"low": 0, "high": 10**9}),
    "target_update_updates": ("dqfd: updates between target-network copies", {"low": 1, "high": 10**9}),
    "replay_capacity": ("dqfd: robot transitions kept", {"low": 1, "high": 10**8}),
    "td_weight": ("dqfd: weight of the one-step TD loss", {"low": 0.0, "high": 1e6}),
    "margin_weight": ("dqfd: weight of the demonstrations' loss", {"low": 0.0, "high": 1e6}),
    "margin": ("dqfd: large margin of the teacher's action (scaled reward units)", {"low": 0.0, "high": 1e6}),
    "demo_loss": ("dqfd: the demonstrations' loss", {"choices": DEMO_LOSSES}),
    "reward_scale": ("dqfd: factor of the rewards in the TD targets", {"low": 1e-12, "high": 1e6}),
}
NODE_SPECS = [
    ParamSpec("boats", ["teacher", "robot1", "robot2"], "every boat the agent serves, in update order",
              read_only=True, check=_boats_check),
    ParamSpec("teacher_boats", ["teacher"], "boats driven by the teacher (their applied actions teach Q)",
              read_only=True),
    ParamSpec("mode", "realtime", "stepping mode of the sim (QoS of the per-frame streams)",
              choices=STEPPING_MODES, read_only=True),
    ParamSpec("state_size", 72, "length of every state vector; other lengths are dropped", low=1, high=100000,
              read_only=True),
    ParamSpec("checkpoint_path", "", "checkpoint file ('' = no checkpoints)", read_only=True),
    ParamSpec("checkpoint_interval_steps", 100_000, "frames between periodic checkpoints (0 = only on shutdown "
              "and on request)", low=0, high=10**12, read_only=True),
    ParamSpec("resume", False, "load checkpoint_path at start if it exists (it must match these parameters "
              "and the world)", read_only=True),
    ParamSpec("missing_boat_timeout_s", 0.5, "steady-clock time after a frame's first message after which it "
              "goes on without the boats still missing", low=0.001, high=60.0, read_only=True),
    ParamSpec("service_timeout_s", 1.0, "steady-clock time a set_anchored call waits for its reply before it is "
              "sent again", low=0.01, high=60.0, read_only=True),
    ParamSpec("anchoring", True, "whether the boats' world anchors them (a sim's <boat>/set_anchored and "
              "<boat>/anchored); false on a real boat, whose boats always sail", read_only=True),
    ParamSpec("service_retries", 2, "times a set_anchored call without a reply is sent again before its frame "
              "goes on without it (the next frame asks again)", low=0, high=100, read_only=True),
]
LEARNER = ParamSpec("learner", "paper", "the learner: one of sail_agent's presets (PRESETS: paper, the paper's "
                    "tabular Q on a Voronoi partition; dqfd, margin, bc, bc_td, bc_takeover, Q-networks from the "
                    "teacher's demonstrations; sail_agent README), whose values are the other learner parameters' "
                    "defaults", choices=LEARNERS, read_only=True)
# The learner fields some preset sets: a params file that lists one overrides every preset's value of it.
PRESET_FIELDS = sorted({name for values in PRESETS.values() for name in values})
if set(LEARNER_SPECS) | {"learner"} != {f.name for f in fields(AgentConfig)} - set(WORLD_FIELDS):
    raise ImportError("agent_params.LEARNER_SPECS must list every AgentConfig field but the world's and learner")


def specs(learner: str = "paper") -> list[ParamSpec]:
    """Every parameter but ``learner``, the learner's with preset ``learner``'s defaults."""
    defaults = AgentConfig.preset(learner)
    return NODE_SPECS[:4] + [ParamSpec(name, getattr(defaults, name), text, read_only=True, **bounds)
                             for name, (text, bounds) in LEARNER_SPECS.items()] + NODE_SPECS[4:]


SPECS = [LEARNER, *specs()]  # every parameter, with the paper preset's defaults


@dataclass(frozen=True)
class AgentNodeParams:
    boats: list
    teacher_boats: list
    mode: str
    state_size: int
    checkpoint_path: str
    checkpoint_interval_steps: int
    resume: bool
    missing_boat_timeout_s: float
    service_timeout_s: float
    anchoring: bool
    service_retries: int
    learner: dict  # every LEARNER_SPECS value and the learner's name, by name

    @classmethod
    def of(cls, **values) -> AgentNodeParams:
        """From every parameter's value (what ``sail_common.params.declare`` hands over)."""
        return cls(**{s.name: values[s.name] for s in NODE_SPECS},
                   learner={name: values[name] for name in (*LEARNER_SPECS, "learner")})

    @property
    def evaluate(self) -> bool:
        return self.learner["evaluate"]

    @property
    def robots(self) -> list:
        """The boats the agent drives: every boat but the teachers'."""
        return [b for b in self.boats if b not in self.teacher_boats]

    def agent_config(self) -> AgentConfig:
        """The AgentConfig of these parameters; its world values are unset (``in_world`` sets them)."""
        return AgentConfig(**self.learner)
