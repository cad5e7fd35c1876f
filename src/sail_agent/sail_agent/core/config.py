"""The agent's configuration (every number of the paper's procedure is a field) and its phases."""

from __future__ import annotations

from dataclasses import asdict, dataclass
import enum
import math

DISCRETISERS = ("random", "kmeans")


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

    epsilon is left open by the paper (0.1 here). Steps count frames since the
    agent started, the recording phase included.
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
    target_reward: float = 1000.0     # a reward >= this means the boat entered its target
    measure_every_steps: int = 10_000  # window of the summed-reward measurement, frames
    seed: int = 0                     # seed of the agent's one numpy Generator
    evaluate: bool = False            # greedy acting, no updates, no schedule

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
        for name in ("kmeans_iterations", "record_rounds", "measure_every_steps"):
            if getattr(self, name) < 1:
                problems.append(f"{name} = {getattr(self, name)} must be >= 1")
        for name in ("teach_rounds", "anchor_steps", "total_steps", "seed"):
            if getattr(self, name) < 0:
                problems.append(f"{name} = {getattr(self, name)} must be >= 0")
        if not math.isfinite(self.target_reward):
            problems.append(f"target_reward = {self.target_reward} must be finite")
        if problems:
            raise ValueError("invalid AgentConfig: " + "; ".join(problems))

    def as_dict(self) -> dict:
        """Every field, for checkpoints and logs."""
        return asdict(self)
