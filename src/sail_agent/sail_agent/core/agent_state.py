"""A SharedAgent's whole state as a checkpoint's header and arrays, and back (sail_agent.core.checkpoint).

Loading checks every field first (``checkpoint_fields``), then builds the agent and restores its
state in place; nothing of the file reaches a compiled kernel unchecked.

An agent that evaluates may serve other boats than the file's (a real boat acting on a policy learnt by
the sim's boats): what all boats share (Q and the partition, or the networks and their replays, the
step, the schedule, the generator, the measurements) comes from the file, and each boat's own memory
(its pending transition, last action and target count) starts fresh.
"""

from __future__ import annotations

import os

import numpy as np

from sail_agent.core.checkpoint import (
    FORMAT,
    VERSION,
    CheckpointForeign,
    CheckpointInvalid,
    CheckpointMismatch,
    check_expectations,
    encode_checkpoint,
    read_checkpoint,
    write_checkpoint,
)
from sail_agent.core.checkpoint_fields import Fields, check_common, check_dqfd, check_header, check_paper
from sail_agent.core.config import AgentConfig
from sail_agent.core.discretiser import Discretiser
from sail_agent.core.network_step import DEMO_CAPACITY


def save_agent(agent, path: str | os.PathLike) -> None:
    """Write ``agent``'s checkpoint atomically."""
    write_checkpoint(path, _header(agent), _arrays(agent))


def agent_bytes(agent) -> bytes:
    """``agent``'s checkpoint as the bytes ``save_agent`` would write."""
    return encode_checkpoint(_header(agent), _arrays(agent))


def agent_contents(agent) -> tuple[dict, dict[str, np.ndarray]]:
    """``agent``'s checkpoint as its header (with format name and version) and arrays, for a container of
    another file (``agent_from_contents`` takes them back)."""
    return {"format": FORMAT, "version": VERSION, **_header(agent)}, _arrays(agent)


def load_agent(cls, source: str | os.PathLike | bytes, config: AgentConfig | None = None, boat_names=None,
               teacher_boats=None, state_size: int | None = None, label=None):
    """A ``cls`` (SharedAgent) restored from ``source`` (a file, or a checkpoint's bytes called ``label``);
    CheckpointError naming the problem if it is unusable or does not match.

    Every given expectation must match the file; of the config only ``evaluate`` and
    ``total_steps`` may differ (the expected values then apply), and its world values are
    checked when set. With ``config.evaluate`` the boats and teacher boats may differ too: the
    agent serves the given boats with the file's shared parameters and fresh per-boat memory.
    """
    label = source if label is None else label
    header, arrays = read_checkpoint(source, label)
    return agent_from_contents(cls, label, header, arrays, (config, boat_names, teacher_boats, state_size))


def agent_from_contents(cls, label, header: dict, arrays: dict[str, np.ndarray], expected: tuple = (None,) * 4):
    """``load_agent`` of a checkpoint's header and arrays already read (``label`` names them in messages);
    ``expected`` is (config, boat_names, teacher_boats, state_size), None where anything goes."""
    config = expected[0]
    if header.get("format") != FORMAT or header.get("version") != VERSION:
        raise CheckpointForeign(f"{label}: format {header.get('format')!r} version {header.get('version')!r}, "
                                f"this code reads {FORMAT!r} version {VERSION}")
    saved = check_header(label, header)
    names, teachers = _boats(header, *expected)
    other_boats = (names, teachers) != (header["boat_names"], header["teacher_boats"])
    # Evaluating for other boats: the file's boats are not expected.
    check_expectations(label, header, saved, *((config, None, None, expected[3]) if other_boats else expected))
    if config is not None:
        saved = AgentConfig(**{**saved.as_dict(), "evaluate": config.evaluate, "total_steps": config.total_steps})
    n_boats, size = len(header["boat_names"]), header["state_size"]
    if saved.network and "demo_streak" not in arrays and saved.reaction_steps == 0:
        arrays = {**arrays, **later_arrays(n_boats)}  # a checkpoint from before the teacher's reaction time
    fields = Fields(label, arrays)
    check_common(fields, n_boats, size, header["step"])
    if saved.network:
        check_dqfd(fields, saved, n_boats, size, DEMO_CAPACITY)
    else:
        check_paper(fields, saved, n_boats, size)
    fields.finish()
    agent = _build(cls, label, saved, header, arrays, (names, teachers))
    if other_boats:
        arrays = {**arrays, **_fresh_boat_memory(agent)}
    if saved.network:
        agent.learner_step.restore(arrays, header["learner_rng"])
    else:
        agent.learner_step.restore(arrays)
    _restore(agent, header, arrays)
    return agent


def later_arrays(n_boats: int) -> dict[str, np.ndarray]:
    """The network learner's arrays a checkpoint written before they existed lacks, as a new run starts them."""
    return {"demo_rows": np.zeros((n_boats, 1), dtype=np.int64), "demo_streak": np.zeros(n_boats, dtype=np.int64)}


def _boats(header: dict, config, boat_names, teacher_boats, _state_size) -> tuple[list[str], list[str]]:
    """The boats and teacher boats the agent serves: the file's, or with ``config.evaluate`` the expected ones
    (teachers of the file that are among them when no teacher boats are expected)."""
    names, teachers = header["boat_names"], header["teacher_boats"]
    if config is None or not config.evaluate:
        return names, teachers
    names = names if boat_names is None else list(boat_names)
    teachers = [t for t in teachers if t in names] if teacher_boats is None else list(teacher_boats)
    return names, teachers


def _fresh_boat_memory(agent) -> dict[str, np.ndarray]:
    """The per-boat arrays of a just-built ``agent`` (its boats' memory as a new run starts it)."""
    per_boat = ("actions", "prev_action", "prev_cell", "prev_state", "has_prev", "demo_rows", "demo_streak")
    fresh = {k: np.array(v) for k, v in agent.learner_step.state().items() if k in per_boat}
    return {**fresh, "targets": np.array(agent.targets)}


def _build(cls, label, saved: AgentConfig, header: dict, arrays: dict[str, np.ndarray], boats: tuple):
    """The agent of checked fields serving ``boats`` (names, teacher boats); the learner's state not yet restored."""
    (names, teachers), size = boats, header["state_size"]
    discretiser = None
    if saved.network and saved.evaluate and not arrays["net_started_frames"][0]:
        raise CheckpointMismatch(f"{label}: evaluate needs a trained network, but the checkpoint is still recording")
    if not saved.network:
        generators = arrays["generators"]
        discretiser = Discretiser(generators) if generators.shape[0] else None
        if saved.evaluate and discretiser is None:
            raise CheckpointMismatch(f"{label}: evaluate needs a partition, but the checkpoint is still recording")
    try:
        if saved.network:
            agent = cls(saved, names, teachers, size)
        else:
            agent = cls(saved, names, teachers, size, discretiser=discretiser, q=arrays["q"])
    except ValueError as exc:
        raise CheckpointInvalid(f"{label}: {exc}") from None
    except MemoryError:
        raise CheckpointInvalid(f"{label}: its config needs more memory than there is "
                                f"(replay_capacity {saved.replay_capacity}, batch_size {saved.batch_size})") from None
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
