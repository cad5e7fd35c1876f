"""The agent's configuration (every number of the paper's procedure is a field) and its phases."""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
import enum
import math

from sail_common.world import WorldDescription, WorldMismatch

DISCRETISERS = ("random", "kmeans")
_BC = {"td_weight": 0.0, "demo_loss": "cross_entropy", "learning_rate": 0.001, "train_every_steps": 16}
# The learners by name (``AgentConfig.learner``): each preset's AgentConfig values, the defaults of those fields
# (a field set beside the preset overrides it; ``AgentConfig.preset``). The same names everywhere: agent_node's
# ``learner``, the launch files' ``learner:=``, ``sail-experiment --learner``, ``sail-demo --learner``.
PRESETS = {
    "paper": {},  # the paper's tabular Q-learning on a Voronoi partition
    "dqfd": {},  # DQfD: a Q-network, one-step TD on every transition + large margin on the teacher's (network_step)
    "margin": {"td_weight": 0.0},  # the teacher's large margin alone
    "bc": _BC,  # behaviour cloning of the teacher's demonstrations, the robots' own frames unused
    "bc_td": {**_BC, "td_weight": 0.1, "train_every_steps": 8},  # bc plus a little one-step TD
    # bc taught also from the robots' own states: the teacher takes over a robot in trouble while its own boat is
    # anchored (HG-DAgger; sail_agent.core.takeover), and those frames are learnt as the teacher's.
    "bc_takeover": {**_BC, "takeover": True},
}
LEARNERS = tuple(PRESETS)


def preset_values(learner: str) -> dict:
    """Preset ``learner``'s AgentConfig values, its name included (``AgentConfig(**preset_values(name))``)."""
    if learner not in PRESETS:
        raise ValueError(f"learner {learner!r} is not one of {LEARNERS}")
    return {**PRESETS[learner], "learner": learner}
TABULAR_LEARNERS = ("paper",)  # the others learn a Q-network
DEMO_LOSSES = ("margin", "cross_entropy")
# AgentConfig fields that are the world's, and their names in the WorldDescription.
WORLD_FIELDS = {"turn_rate_radps": "turn_rate_radps", "target_reward": "reward_target",
                "targets_per_round": "targets_per_round"}


class Phase(enum.Enum):
    """The phases of the paper's semi-autonomous schedule (plus greedy evaluation)."""

    RECORD = "record"      # teacher sails its first round(s), robots anchored, states recorded
    TEACH = "teach"        # robots released and learning; teacher's transitions update Q too
    ANCHOR = "anchor"      # teacher anchored and not updating; robots learning
    DONE = "done"          # total_steps reached: everybody acts, Q is frozen
    EVALUATE = "evaluate"  # evaluate=True: robots released and greedy, no updates, no schedule


@dataclass(frozen=True)
class AgentConfig:
    """Learning and schedule parameters; defaults are the paper's where it gives them.

    epsilon is left open by the paper (0.1 here). Steps count frames since the agent started,
    the recording phase included. The last three fields are the world's: None until
    ``in_world`` sets them from the world description (a SharedAgent needs them).
    """

    m: int = 100                      # number of Voronoi generators (discrete states)
    alpha: float = 0.001              # learning rate
    gamma: float = 0.999              # discount per frame
    epsilon: float = 0.1              # probability of a softmax (instead of greedy) choice
    beta: float = 0.1                 # softmax inverse temperature, 1 / reward unit
    discretiser: str = "random"       # "random" (the paper) or "kmeans" (its future work)
    kmeans_iterations: int = 20       # Lloyd iterations of scipy's kmeans2
    record_rounds: int = 1            # teacher rounds recorded before partitioning
    teach_rounds: int = 10            # teacher rounds per TEACH phase
    anchor_steps: int = 500_000       # frames per ANCHOR phase
    total_steps: int = 3_000_000      # frames until DONE
    measure_every_steps: int = 10_000  # window of the summed-reward measurement, frames
    seed: int = 0                     # seed of the agent's one numpy Generator
    evaluate: bool = False            # greedy acting, no updates, no schedule
    learner: str = "paper"            # one of LEARNERS: its preset gives the defaults (``preset``)
    takeover: bool = False            # learn the teacher's takeovers of robots in ANCHOR (take_teacher_actions)
    # A teacher's reaction time, frames: each demonstration's state is labelled with the action the teacher applied
    # this many frames later (a person acts on what they saw about 0.25 s before; the scripted teacher at once: 0).
    reaction_steps: int = 0
    # The dqfd learner (unused by "paper"): network size, optimiser, replay and the DQfD loss weights.
    hidden_units: int = 64            # ReLU units of the one hidden layer
    learning_rate: float = 0.003      # Adam step size
    batch_size: int = 64              # demonstrations (and as many robot transitions) per update
    train_every_steps: int = 8        # frames between updates
    pretrain_updates: int = 4000      # updates on the demonstrations alone when recording ends
    target_update_updates: int = 1000  # updates between copies to the target network
    replay_capacity: int = 200_000    # robot transitions kept (the newest)
    td_weight: float = 1.0            # weight of the one-step TD loss (0: learn from the margin alone)
    margin_weight: float = 1.0        # weight of the large-margin loss on the teacher's transitions
    margin: float = 0.8               # l(a_E, a) of the large-margin loss, in scaled reward units
    demo_loss: str = "margin"         # the demonstrations' term: "margin" (DQfD) or "cross_entropy"
    reward_scale: float = 0.001       # rewards enter the network's TD targets multiplied by this
    turn_rate_radps: float | None = None  # the world's: yaw rate of a turn action
    target_reward: float | None = None    # the world's: a reward >= this means the boat entered its target
    targets_per_round: int | None = None  # the world's: targets of the course, one round

    def __post_init__(self):
        problems = []
        if self.m < 1:
            problems.append(f"m = {self.m} must be >= 1")
        for name in ("alpha", "gamma", "epsilon"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                problems.append(f"{name} = {value} must be in [0, 1]")
        if not (math.isfinite(self.beta) and self.beta >= 0.0):
            problems.append(f"beta = {self.beta} must be finite and >= 0")
        if self.discretiser not in DISCRETISERS:
            problems.append(f"discretiser = {self.discretiser!r} must be one of {DISCRETISERS}")
        problems += self._network_problems()
        for name in ("kmeans_iterations", "record_rounds", "measure_every_steps"):
            if getattr(self, name) < 1:
                problems.append(f"{name} = {getattr(self, name)} must be >= 1")
        for name in ("teach_rounds", "anchor_steps", "total_steps", "seed", "reaction_steps"):
            if getattr(self, name) < 0:
                problems.append(f"{name} = {getattr(self, name)} must be >= 0")
        problems += self._world_problems()
        if problems:
            raise ValueError("invalid AgentConfig: " + "; ".join(problems))

    def _network_problems(self) -> list[str]:
        problems = [f"{name} = {getattr(self, name)!r} must be one of {choices}" for name, choices in
                    (("learner", LEARNERS), ("demo_loss", DEMO_LOSSES)) if getattr(self, name) not in choices]
        problems += [f"{name} = {getattr(self, name)} must be >= 1" for name in
                    ("hidden_units", "batch_size", "train_every_steps", "target_update_updates", "replay_capacity")
                    if getattr(self, name) < 1]
        if self.pretrain_updates < 0:
            problems.append(f"pretrain_updates = {self.pretrain_updates} must be >= 0")
        for name in ("learning_rate", "td_weight", "margin_weight", "margin", "reward_scale"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                problems.append(f"{name} = {value} must be finite and >= 0")
        if self.reward_scale == 0.0 or self.learning_rate == 0.0:
            problems.append("reward_scale and learning_rate must be > 0")
        return problems

    def _world_problems(self) -> list[str]:
        problems = []
        if self.turn_rate_radps is not None and not (math.isfinite(self.turn_rate_radps) and self.turn_rate_radps > 0):
            problems.append(f"turn_rate_radps = {self.turn_rate_radps} must be finite and > 0")
        if self.target_reward is not None and not math.isfinite(self.target_reward):
            problems.append(f"target_reward = {self.target_reward} must be finite")
        if self.targets_per_round is not None and self.targets_per_round < 1:
            problems.append(f"targets_per_round = {self.targets_per_round} must be >= 1")
        return problems

    @property
    def missing_world(self) -> list[str]:
        """The world's fields not yet set."""
        return [name for name in WORLD_FIELDS if getattr(self, name) is None]

    def in_world(self, world: WorldDescription, source: str = "the agent config") -> AgentConfig:
        """This config with the world's turn rate, target reward and targets per round.

        A value already set must be the world's: else ``WorldMismatch`` names both values of each.
        """
        problems = []
        for name, world_name in WORLD_FIELDS.items():
            value = getattr(self, name)
            try:
                if value is not None:
                    world.expect(world_name, value, f"{source} ({name})")
            except WorldMismatch as exc:
                problems.append(str(exc))
        if problems:
            raise WorldMismatch("; ".join(problems))
        return replace(self, **{name: getattr(world, world_name) for name, world_name in WORLD_FIELDS.items()})

    @classmethod
    def preset(cls, learner: str, **values) -> AgentConfig:
        """The config of preset ``learner``: its values (PRESETS) under ``values``."""
        return cls(**{**preset_values(learner), **values, "learner": learner})

    @property
    def network(self) -> bool:
        """Whether the learner is a Q-network (dqfd and its variants), not the paper's tabular Q."""
        return self.learner not in TABULAR_LEARNERS

    def as_dict(self) -> dict:
        """Every field, for checkpoints and logs."""
        return asdict(self)

