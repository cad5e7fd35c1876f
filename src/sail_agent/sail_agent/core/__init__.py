"""The ROS-free core of sail_agent: partition, Q-learning, schedule, SharedAgent, checkpoints.

``SharedAgent`` holds one frame's logic for all boats; agent_node and the headless
trainer both call ``SharedAgent.step`` once per frame.
"""

from sail_agent.core.actions import (
    ACTION_NAMES,
    DEFAULT_TURN_RATE_RADPS,
    N_ACTIONS,
    STRAIGHT,
    TURN_LEFT,
    TURN_RIGHT,
    action_of_yaw_rate,
    yaw_rate_of_action,
)
from sail_agent.core.agent import Decision, InvalidInput, Measurements, SharedAgent
from sail_agent.core.checkpoint import (
    CheckpointCorrupt,
    CheckpointError,
    CheckpointForeign,
    CheckpointMismatch,
)
from sail_agent.core.config import DISCRETISERS, AgentConfig, Phase
from sail_agent.core.discretiser import Discretiser, PartitionError
from sail_agent.core.measurements import SStar, s_star_construction
from sail_agent.core.qlearning import (
    MAX_ENTROPY_BITS,
    QLearner,
    entropy_bits,
    selection_probabilities,
    softmax,
)
from sail_agent.core.schedule import PhaseChange, Schedule

__all__ = [
    "ACTION_NAMES", "DEFAULT_TURN_RATE_RADPS", "N_ACTIONS", "STRAIGHT", "TURN_LEFT", "TURN_RIGHT",
    "action_of_yaw_rate", "yaw_rate_of_action", "Decision", "InvalidInput", "Measurements", "SharedAgent",
    "CheckpointCorrupt", "CheckpointError", "CheckpointForeign", "CheckpointMismatch", "DISCRETISERS",
    "AgentConfig", "Phase", "Discretiser", "PartitionError", "SStar", "s_star_construction", "MAX_ENTROPY_BITS",
    "QLearner", "entropy_bits", "selection_probabilities", "softmax", "PhaseChange", "Schedule",
]
