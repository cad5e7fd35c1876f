"""A SharedAgent's whole state as a checkpoint's header and arrays, and back (sail_agent.core.checkpoint)."""

from __future__ import annotations

import os

import numpy as np

from sail_agent.core.checkpoint import CheckpointMismatch, check_expectations, read_checkpoint, write_checkpoint
from sail_agent.core.config import AgentConfig
from sail_agent.core.discretiser import Discretiser


def save_agent(agent, path: str | os.PathLike) -> None:
    """Write ``agent``'s checkpoint atomically."""
    write_checkpoint(path, _header(agent), _arrays(agent))


def load_agent(cls, path: str | os.PathLike, config: AgentConfig | None = None, boat_names=None,
               teacher_boats=None, state_size: int | None = None):
    """A ``cls`` (SharedAgent) restored from ``path``; CheckpointError naming the problem if it does not match.

    Every given expectation must match the file; of the config only ``evaluate`` and
    ``total_steps`` may differ (the expected values then apply), and its world values are
    checked when set.
    """
    header, arrays = read_checkpoint(path)
    saved = AgentConfig(**header["config"])
    check_expectations(path, header, saved, config, boat_names, teacher_boats, state_size)
    if config is not None:
        saved = AgentConfig(**{**saved.as_dict(), "evaluate": config.evaluate, "total_steps": config.total_steps})
    if saved.learner == "dqfd":
        if saved.evaluate and not arrays["net_started_frames"][0]:
            raise CheckpointMismatch(f"{path}: evaluate needs a trained network, but the checkpoint is still recording")
        agent = cls(saved, header["boat_names"], header["teacher_boats"], header["state_size"])
        agent.learner_step.restore(arrays, header["learner_rng"])
    else:
        generators = arrays["generators"]
        discretiser = Discretiser(generators) if generators.shape[0] else None
        if saved.evaluate and discretiser is None:
            raise CheckpointMismatch(f"{path}: evaluate needs a partition, but the checkpoint is still recording")
        agent = cls(saved, header["boat_names"], header["teacher_boats"], header["state_size"],
                    discretiser=discretiser, q=arrays["q"])
        agent.learner_step.restore(arrays)
    _restore(agent, header, arrays)
    return agent


def _header(agent) -> dict:
    learner_rng = getattr(agent.learner_step, "rng", None)
    return {
        "learner_rng": learner_rng.bit_generator.state if learner_rng is not None else None,
        "config": agent.config.as_dict(),
        "boat_names": list(agent.boat_names),
        "teacher_boats": list(agent.teacher_boats),
        "state_size": agent.state_size,
        "m": agent.config.m,
        "step": agent.step_count,
        "schedule": agent.schedule.state(),
        "rng": agent.rng.bit_generator.state,
    }


def _arrays(agent) -> dict[str, np.ndarray]:
    return {
        **agent.learner_step.state(),
        "recorded": agent.recorded_states,
        "targets": agent.targets,
        "summed_reward": agent.summed_reward.array,
        "window_sum": np.array([agent.summed_reward.window_sum]),
    }


def _restore(agent, header: dict, arrays: dict[str, np.ndarray]) -> None:
    agent.step_count = int(header["step"])
    agent.schedule.restore(header["schedule"])
    agent.rng.bit_generator.state = header["rng"]
    agent.targets[:] = arrays["targets"]
    agent.recording.restore(arrays["recorded"])
    agent.summed_reward.restore(arrays["summed_reward"], arrays["window_sum"][0])
