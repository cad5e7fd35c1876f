"""Every field of a checkpoint checked before the agent uses it: presence, type or dtype, shape, range, finiteness.

A checkpoint's SHA-256 only tells an intact file from a damaged one; anybody can write a file with a
valid one. The compiled kernels index Q, the replays and the per-boat memory with the file's numbers
without bounds checks, so a cell index, an action, a replay counter or a shape that this code never
writes must be refused before the agent is built: ``CheckpointInvalid`` names the field.
"""

from __future__ import annotations

from dataclasses import fields as dataclass_fields
from typing import NoReturn

import numpy as np

from sail_agent.core.actions import N_ACTIONS
from sail_agent.core.checkpoint import FORMAT, CheckpointInvalid
from sail_agent.core.config import AgentConfig, Phase

HEADER_KEYS = ("format", "version", "learner_rng", "config", "boat_names", "teacher_boats", "state_size", "m",
               "step", "schedule", "rng")
# Steps, frames, updates and transitions ever added: far beyond any run, within int64 (2^62 in messages).
MAX_COUNT = 2 ** 62
SCHEDULE_PHASES = tuple(p.value for p in Phase if p is not Phase.EVALUATE)
# The types of the AgentConfig fields whose default is None (the world's values).
_WORLD_KINDS = {"turn_rate_radps": float, "target_reward": float, "targets_per_round": int}


def is_int(value) -> bool:
    """A JSON integer (bool is not one)."""
    return isinstance(value, int) and not isinstance(value, bool)


def check_count(label, name: str, value, low: int = 0, high: int = MAX_COUNT) -> int:
    """``value`` as an int in [low, high]; else CheckpointInvalid naming ``name``."""
    if not is_int(value) or not low <= value <= high:
        top = "2^62" if high == MAX_COUNT else high
        raise CheckpointInvalid(f"{label}: field {name!r} is {value!r}, expected an integer in [{low}, {top}]")
    return value


def check_pcg64_state(label, name: str, state) -> dict:
    """A PCG64 ``bit_generator.state`` as numpy writes it: 128-bit state and odd increment, a 32-bit buffer."""
    ok = isinstance(state, dict) and set(state) == {"bit_generator", "state", "has_uint32", "uinteger"} \
        and state["bit_generator"] == "PCG64" and isinstance(state["state"], dict) \
        and set(state["state"]) == {"state", "inc"}
    if ok:
        inner = state["state"]
        ok = all(is_int(inner[k]) and 0 <= inner[k] < 2 ** 128 for k in ("state", "inc")) and inner["inc"] % 2 == 1 \
            and state["has_uint32"] in (0, 1) and is_int(state["has_uint32"]) \
            and is_int(state["uinteger"]) and 0 <= state["uinteger"] < 2 ** 32
    if not ok:
        raise CheckpointInvalid(f"{label}: field {name!r} is not a PCG64 generator state")
    return state


# AgentConfig fields a checkpoint written before they existed lacks: it holds their defaults.
LATER_FIELDS = ("takeover", "reaction_steps")


def _config(label, values) -> AgentConfig:
    """The AgentConfig of the header's ``config``: exactly its fields (LATER_FIELDS may be missing), each of its
    type, valid together."""
    if not isinstance(values, dict):
        raise CheckpointInvalid(f"{label}: field 'config' is not a mapping")
    defaults = AgentConfig()
    names = [f.name for f in dataclass_fields(AgentConfig)]
    values = {**{name: getattr(defaults, name) for name in LATER_FIELDS if name not in values}, **values}
    missing, unknown = sorted(set(names) - set(values)), sorted(set(values) - set(names))
    if missing or unknown:
        raise CheckpointInvalid(f"{label}: field 'config' lacks {missing} or has unknown {unknown}")
    for name in names:
        value, kind = values[name], _WORLD_KINDS.get(name, type(getattr(defaults, name)))
        if name in _WORLD_KINDS and value is None:
            continue
        fits = isinstance(value, kind) if kind in (str, bool) else \
            (is_int(value) if kind is int else (is_int(value) or isinstance(value, float)))
        if not fits:
            raise CheckpointInvalid(f"{label}: field 'config.{name}' is {value!r}, not of type {kind.__name__}")
    try:
        return AgentConfig(**values)
    except (ValueError, OverflowError) as exc:
        raise CheckpointInvalid(f"{label}: field 'config': {exc}") from None


def _names(label, name: str, value) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise CheckpointInvalid(f"{label}: field {name!r} is not a list of names")
    return value


def _schedule(label, schedule, step: int) -> None:
    if not isinstance(schedule, dict) or set(schedule) != {"phase", "phase_start_step", "phase_start_targets",
                                                           "history"}:
        raise CheckpointInvalid(f"{label}: field 'schedule' is not a schedule's state")
    if schedule["phase"] not in SCHEDULE_PHASES:
        raise CheckpointInvalid(f"{label}: field 'schedule.phase' is {schedule['phase']!r}, not one of "
                                f"{list(SCHEDULE_PHASES)}")
    check_count(label, "schedule.phase_start_step", schedule["phase_start_step"], 0, step)
    check_count(label, "schedule.phase_start_targets", schedule["phase_start_targets"])
    history = schedule["history"]
    if not isinstance(history, list) or not all(
            isinstance(c, list) and len(c) == 4 and is_int(c[0]) and 0 <= c[0] <= step
            and c[1] in SCHEDULE_PHASES and c[2] in SCHEDULE_PHASES and isinstance(c[3], str) for c in history):
        raise CheckpointInvalid(f"{label}: field 'schedule.history' is not a list of [step, phase, phase, reason]")


def check_header(label, header: dict) -> AgentConfig:
    """The saved AgentConfig, once every header field has been checked (CheckpointInvalid names the first bad one)."""
    missing, unknown = sorted(set(HEADER_KEYS) - set(header)), sorted(set(header) - set(HEADER_KEYS))
    if missing or unknown:
        raise CheckpointInvalid(f"{label}: the {FORMAT} header lacks {missing} or has unknown {unknown}")
    config = _config(label, header["config"])
    _names(label, "boat_names", header["boat_names"])
    _names(label, "teacher_boats", header["teacher_boats"])
    check_count(label, "state_size", header["state_size"], 1)
    check_count(label, "m", header["m"], config.m, config.m)
    step = check_count(label, "step", header["step"])
    _schedule(label, header["schedule"], step)
    check_pcg64_state(label, "rng", header["rng"])
    if config.network:
        check_pcg64_state(label, "learner_rng", header["learner_rng"])
    elif header["learner_rng"] is not None:
        raise CheckpointInvalid(f"{label}: field 'learner_rng' is set, but the {config.learner} learner has none")
    return config


class Fields:
    """A checkpoint's arrays, each handed out only once checked; ``finish`` refuses arrays nobody asked for."""

    def __init__(self, label, arrays: dict[str, np.ndarray]):
        self.label = label
        self._arrays = arrays
        self._taken: set[str] = set()

    def fail(self, name: str, problem: str) -> NoReturn:
        raise CheckpointInvalid(f"{self.label}: field {name!r} {problem}")

    def array(self, name: str, dtype, shape: tuple, low=None, high=None, finite: bool = False) -> np.ndarray:
        """Array ``name`` of exactly ``dtype`` and ``shape`` (None: any length), values in [low, high), finite."""
        a = self._arrays.get(name)
        if a is None:
            self.fail(name, "is missing")
        self._taken.add(name)
        if a.dtype != np.dtype(dtype):
            self.fail(name, f"has dtype {a.dtype}, expected {np.dtype(dtype)}")
        if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape, strict=True)):
            wanted = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "")
            self.fail(name, f"has shape {a.shape}, expected {wanted})")
        if finite and not np.isfinite(a).all():
            self.fail(name, "is not finite everywhere")
        if low is not None and a.size and a.min() < low:
            self.fail(name, f"holds {a.min()}, below {low}")
        if high is not None and a.size and a.max() >= high:
            self.fail(name, f"holds {a.max()}, expected below {high}")
        return a

    def finish(self) -> None:
        extra = sorted(set(self._arrays) - self._taken)
        if extra:
            raise CheckpointInvalid(f"{self.label}: fields {extra} are no fields of this checkpoint")


def check_common(f: Fields, n_boats: int, state_size: int, step: int) -> None:
    """The arrays every learner has: recorded states, target counts, the summed-reward measurement."""
    f.array("recorded", np.float64, (None, state_size), finite=True)
    f.array("targets", np.int64, (n_boats,), low=0, high=MAX_COUNT)
    rows = f.array("summed_reward", np.float64, (None, 2), finite=True)
    steps = rows[:, 0]
    if rows.size and (np.any(steps != np.round(steps)) or steps.min() < 1 or steps.max() > step
                      or np.any(np.diff(steps) <= 0)):
        f.fail("summed_reward", f"has window ends that are not increasing steps in [1, {step}]")
    f.array("window_sum", np.float64, (1,), finite=True)


def check_paper(f: Fields, config: AgentConfig, n_boats: int, state_size: int) -> None:
    """The tabular learner's arrays: Q, the partition (none while recording), the boats' pending transitions."""
    f.array("q", np.float64, (config.m, N_ACTIONS), finite=True)
    generators = f.array("generators", np.float64, (None, state_size), finite=True)
    if generators.shape[0] not in (0, config.m):
        f.fail("generators", f"has {generators.shape[0]} rows, expected 0 (no partition yet) or m = {config.m}")
    for name in ("actions", "prev_action"):
        f.array(name, np.int64, (n_boats,), low=0, high=N_ACTIONS)
    f.array("prev_cell", np.int64, (n_boats,), low=0, high=config.m)
    f.array("has_prev", np.bool_, (n_boats,))


def _check_network(f: Fields, prefix: str, state_size: int, hidden: int) -> None:
    shapes = {"w1": (state_size, hidden), "b1": (hidden,), "w2": (hidden, N_ACTIONS), "b2": (N_ACTIONS,)}
    for name, shape in shapes.items():
        f.array(f"{prefix}{name}", np.float64, shape, finite=True)
        f.array(f"{prefix}m_{name}", np.float64, shape, finite=True)
        f.array(f"{prefix}v_{name}", np.float64, shape, low=0.0, finite=True)
    f.array(f"{prefix}mean", np.float64, (state_size,), finite=True)
    f.array(f"{prefix}inv_scale", np.float64, (state_size,), finite=True)
    f.array(f"{prefix}updates", np.int64, (1,), low=0, high=MAX_COUNT)


def _check_replay(f: Fields, prefix: str, capacity: int, state_size: int) -> None:
    added = int(f.array(f"{prefix}_added", np.int64, (1,), low=0, high=MAX_COUNT)[0])
    held = min(added, capacity)
    f.array(f"{prefix}_states", np.float32, (held, state_size), finite=True)
    f.array(f"{prefix}_next", np.float32, (held, state_size), finite=True)
    f.array(f"{prefix}_actions", np.int64, (held,), low=0, high=N_ACTIONS)
    f.array(f"{prefix}_rewards", np.float64, (held,), finite=True)


def check_dqfd(f: Fields, config: AgentConfig, n_boats: int, state_size: int, demo_capacity: int) -> None:
    """The network learner's arrays: both networks with their Adam moments, both replays, the boats' memory."""
    for name in ("actions", "prev_action"):
        f.array(name, np.int64, (n_boats,), low=0, high=N_ACTIONS)
    f.array("prev_state", np.float64, (n_boats, state_size), finite=True)
    f.array("has_prev", np.bool_, (n_boats,))
    f.array("demo_rows", np.int64, (n_boats, max(1, config.reaction_steps)), low=0, high=demo_capacity - 1)
    f.array("demo_streak", np.int64, (n_boats,), low=0, high=MAX_COUNT)
    started_frames = f.array("net_started_frames", np.int64, (2,), low=0, high=MAX_COUNT)
    if started_frames[0] > 1:
        f.fail("net_started_frames", f"says started = {started_frames[0]}, expected 0 or 1")
    for prefix in ("net_", "target_net_"):
        _check_network(f, prefix, state_size, config.hidden_units)
    _check_replay(f, "demos", demo_capacity, state_size)
    _check_replay(f, "robots", config.replay_capacity, state_size)
