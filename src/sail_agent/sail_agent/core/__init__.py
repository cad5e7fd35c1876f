"""The ROS-free core of sail_agent: partition, Q-learning, schedule, SharedAgent, checkpoints, frame inputs."""

from sail_agent.core.actions import (
    N_ACTIONS,
    STRAIGHT,
    TURN_LEFT,
    TURN_RIGHT,
    action_of_yaw_rate,
    yaw_rate_of_action,
)
from sail_agent.core.agent import Decision, InvalidInput, SharedAgent
from sail_agent.core.checkpoint import (
    CheckpointCorrupt,
    CheckpointError,
    CheckpointForeign,
    CheckpointInvalid,
    CheckpointMismatch,
)
from sail_agent.core.checkpointing import Checkpoints
from sail_agent.core.config import DISCRETISERS, LEARNERS, PRESETS, WORLD_FIELDS, AgentConfig, Phase, preset_values
from sail_agent.core.discretiser import Discretiser, PartitionError
from sail_agent.core.frame_inputs import FrameInput, FrameInputs
from sail_agent.core.measurements import Measurements, SStar, s_star_construction
from sail_agent.core.qlearning import (
    MAX_ENTROPY_BITS,
    QLearner,
    entropy_bits,
    select_action,
    softmax,
    update_q,
)
from sail_agent.core.schedule import PhaseChange, Schedule
from sail_agent.core.takeover import NO_TEACHER, take_teacher_actions

__all__ = [
    "N_ACTIONS", "STRAIGHT", "TURN_LEFT", "TURN_RIGHT", "action_of_yaw_rate", "yaw_rate_of_action", "Decision",
    "InvalidInput", "SharedAgent", "Checkpoints", "FrameInput", "FrameInputs", "CheckpointCorrupt",
    "CheckpointError", "CheckpointForeign", "CheckpointInvalid", "CheckpointMismatch", "DISCRETISERS", "LEARNERS",
    "PRESETS", "preset_values",
    "WORLD_FIELDS", "AgentConfig",
    "Phase", "Discretiser", "PartitionError", "Measurements", "SStar", "s_star_construction", "MAX_ENTROPY_BITS",
    "QLearner", "entropy_bits", "select_action", "softmax", "update_q", "PhaseChange", "Schedule", "NO_TEACHER",
    "take_teacher_actions",
]
