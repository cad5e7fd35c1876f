"""The resume file of a run (``run_state.npz``): everything it needs to go on bit for bit, as data only.

It is the agent checkpoint's container (an uncompressed .npz with a JSON header and a SHA-256, read
with pickles disallowed) under the format ``sail_bringup.run_state``: the header holds the run's
config, the step, the world's frame, generator state and wind variation, the teacher's memory, the
loop's counters, the wall time, the learning curve and the agent checkpoint's own header; the arrays
the agent checkpoint's arrays (prefixed ``agent.``; restored as ``SharedAgent.load`` restores a
checkpoint, every field checked), the world's per-boat state and wind, the last rewards, the event
counts, the round log and the kept track. World and teacher are
rebuilt from the config (which must be the interrupted run's) and given back their state.

The SHA-256 only tells an intact file from a damaged one, so every field is checked before use:
presence, dtype, shape, range and finiteness; a problem is a ``RunStateError`` naming the file and
the field. Written atomically (temp, fsync, rename, fsync dir).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from sail_agent.core import CheckpointError, SharedAgent
from sail_agent.core.agent_state import agent_contents, agent_from_contents
from sail_agent.core.checkpoint import encode_checkpoint, read_checkpoint, write_atomic
from sail_agent.core.checkpoint_fields import MAX_COUNT, Fields, check_count, check_pcg64_state
from sail_sim.core import World
from sail_sim.core.kernels import (
    I_ANCHORED,
    I_CONTACT_LATCHED,
    I_ROUNDS,
    I_STALL_LATCHED,
    I_TARGET,
    N_ISTATE,
    N_STATE,
    S_U,
    S_V,
    S_X,
    S_Y,
    S_YAW,
    S_YAW_RATE,
)
from sail_sim.core.world import restore_world_state, world_state

from sail_bringup.exp_config import ExperimentConfig
from sail_bringup.exp_files import RUN_STATE_NAME, RunStateError
from sail_bringup.exp_loop import FrameLoop, make_autopilot

RUN_STATE_FORMAT = "sail_bringup.run_state"
RUN_STATE_VERSION = 3
HEADER_KEYS = ("format", "version", "config", "step", "agent", "world", "autopilot", "loop", "wall_time_s", "curve")
AGENT_PREFIX = "agent."  # the agent checkpoint's arrays
# Bounds of a restored world, far beyond any sailing and small enough that a frame's arithmetic stays finite.
MAX_SPEED_MPS = 1_000.0  # boat speeds and the wind
MAX_WIND_VARIATION = 1_000.0  # the wind's shift (rad) and gust fraction


def save_run_state(folder: Path, config: ExperimentConfig, loop: FrameLoop, track: np.ndarray,
                   wall_time_s: float, curve: list[dict]) -> None:
    """Write the resume file (world, teacher, agent, counters) atomically, with a SHA-256."""
    world_values, world_arrays = world_state(loop.world)
    agent_header, agent_arrays = agent_contents(loop.agent)
    header = {"config": config.as_dict(), "step": loop.agent.step_count, "agent": agent_header,
              "world": world_values, "autopilot": loop.autopilot.state(),
              "loop": {"frame": loop.frame, "anchoring_known": loop.anchoring_known,
                       "teaching": teaching_state(loop)},
              "wall_time_s": wall_time_s, "curve": curve}
    arrays = {**{AGENT_PREFIX + k: v for k, v in agent_arrays.items()},
              **{f"world_{k}": v for k, v in world_arrays.items()}, "rewards": loop.rewards, "counts": loop.counts,
              "round_log": np.array(loop.round_log, dtype=np.int64).reshape(-1, 3), "track": track}
    write_atomic(folder / RUN_STATE_NAME, encode_checkpoint(header, arrays, RUN_STATE_FORMAT, RUN_STATE_VERSION))


def _fail(path: Path, problem: str):
    raise RunStateError(f"{path}: {problem}; delete it to start the run afresh")


def _read(path: Path, config: ExperimentConfig) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and arrays of an intact resume file of this run's configuration."""
    try:
        header, arrays = read_checkpoint(path, path, RUN_STATE_FORMAT, RUN_STATE_VERSION)
    except CheckpointError as exc:
        raise RunStateError(f"{exc}; delete it to start the run afresh") from None
    missing, unknown = sorted(set(HEADER_KEYS) - set(header)), sorted(set(header) - set(HEADER_KEYS))
    if missing or unknown:
        _fail(path, f"the header lacks {missing} or has unknown {unknown}")
    try:
        saved = ExperimentConfig.from_dict(header["config"])
    except (TypeError, ValueError, KeyError, AttributeError, OverflowError) as exc:
        _fail(path, f"field 'config' is not a run's configuration ({exc})")
    differences = config.training_differences(saved)
    if differences:
        raise RunStateError(f"{path}: the interrupted run was configured differently: "
                            + "; ".join(differences) + " (use another --out, or delete the run folder)")
    return header, arrays


def _number(path: Path, name: str, value, bound: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not abs(value) <= bound:
        _fail(path, f"field {name!r} is {value!r}, expected a number within +-{bound}")
    return float(value)


def _world(path: Path, config: ExperimentConfig, header: dict, fields: Fields) -> World:
    """The run's world, rebuilt from the config, with the file's checked state."""
    world = World(config.world, config.course_at(header["step"]), config.trainer.boats)
    values = header["world"]
    if not isinstance(values, dict) or \
            set(values) != {"frame", "rng", "wind_shift_rad", "wind_gust_fraction", "restart_rng"}:
        _fail(path, "field 'world' is not a world's state")
    check_count(path, "world.frame", values["frame"], header["step"], header["step"])
    check_pcg64_state(path, "world.rng", values["rng"])
    check_pcg64_state(path, "world.restart_rng", values["restart_rng"])
    _number(path, "world.wind_shift_rad", values["wind_shift_rad"], MAX_WIND_VARIATION)
    _number(path, "world.wind_gust_fraction", values["wind_gust_fraction"], MAX_WIND_VARIATION)
    n = world.n_boats
    state = fields.array("world_state", np.float64, (n, N_STATE), finite=True)
    low, high = world.course.boundary.min(axis=0), world.course.boundary.max(axis=0)
    margin = float(np.hypot(*(high - low)))
    limits = ((S_X, low[0] - margin, high[0] + margin), (S_Y, low[1] - margin, high[1] + margin),
              (S_YAW, -math.pi, math.pi), (S_U, -MAX_SPEED_MPS, MAX_SPEED_MPS), (S_V, -MAX_SPEED_MPS, MAX_SPEED_MPS),
              (S_YAW_RATE, -config.world.max_yaw_rate_radps, config.world.max_yaw_rate_radps))
    for column, lo, hi in limits:
        if np.any(state[:, column] < lo) or np.any(state[:, column] > hi):
            fields.fail("world_state", f"column {column} leaves [{lo:.6g}, {hi:.6g}]")
    istate = fields.array("world_istate", np.int64, (n, N_ISTATE), low=0, high=MAX_COUNT)
    for column, hi in ((I_TARGET, len(world.course.targets)), (I_ANCHORED, 2), (I_STALL_LATCHED, 2),
                       (I_CONTACT_LATCHED, 2), (I_ROUNDS, MAX_COUNT)):
        if np.any(istate[:, column] >= hi):
            fields.fail("world_istate", f"column {column} holds {istate[:, column].max()}, expected below {hi}")
    wind = fields.array("world_wind", np.float64, (2,), finite=True)
    if np.hypot(*wind) > MAX_SPEED_MPS:
        fields.fail("world_wind", f"is {wind.tolist()}, faster than {MAX_SPEED_MPS} m/s")
    restore_world_state(world, values, {"state": state, "istate": istate, "wind": wind})
    return world


def _autopilot(path: Path, config: ExperimentConfig, world: World, state):
    """The run's teacher, rebuilt from the config, with the file's checked memory."""
    autopilot = make_autopilot(config, world.course)
    n_targets = len(world.course.targets)
    _teacher_state(path, "autopilot", state, n_targets, config.trainer.teacher_model == "person-model")
    autopilot.restore(state)
    return autopilot


def _teacher_state(path: Path, name: str, state, n_targets: int, person: bool) -> None:
    """A teacher's state: a PersonTeacher's (``person``) or an Autopilot's."""
    if person:
        _person_teacher_state(path, name, state, n_targets)
    else:
        _pilot_state(path, name, state, n_targets)


def _person_teacher_state(path: Path, name: str, state, n_targets: int) -> None:
    """A PersonTeacher's state: its Autopilot's, its frame, the action wanted, the key held (KeyState) and the
    person's (``_person_state``)."""
    if not isinstance(state, dict) or set(state) != {"autopilot", "person", "frame", "wanted", "keys"}:
        _fail(path, f"field {name!r} is not the person teacher's state")
    _pilot_state(path, f"{name}.autopilot", state["autopilot"], n_targets)
    check_count(path, f"{name}.frame", state["frame"])
    check_count(path, f"{name}.wanted", state["wanted"], 0, 2)
    keys = state["keys"]
    if not isinstance(keys, list) or len(keys) != 3 or keys[0] not in (-1, 0, 1) or isinstance(keys[0], bool):
        _fail(path, f"field '{name}.keys' is not [direction, held since, held until]")
    for v in keys[1:]:
        if v is not None:
            _number(path, f"{name}.keys", v, 1e12)
    _person_state(path, f"{name}.person", state["person"])


def _person_state(path: Path, name: str, person) -> None:
    """A PersonModel's state: generator, counts, times, the key held, the decisions pending."""
    names = {"rng", "counts", "now_s", "wanted", "held", "pressed_s", "next_repeat_s", "ready_s", "done_seq", "pending"}
    if not isinstance(person, dict) or set(person) != names:
        _fail(path, f"field {name!r} is not the person's state")
    check_pcg64_state(path, f"{name}.rng", person["rng"])
    if not isinstance(person["counts"], list) or len(person["counts"]) != 3:
        _fail(path, f"field '{name}.counts' is not [decisions, wrong, late]")
    for v in person["counts"]:
        check_count(path, f"{name}.counts", v)
    for field in ("wanted", "held"):
        check_count(path, f"{name}.{field}", person[field], 0, 2)
    check_count(path, f"{name}.done_seq", person["done_seq"], -1)
    for field in ("now_s", "pressed_s", "next_repeat_s", "ready_s"):
        if person[field] is not None:
            _number(path, f"{name}.{field}", person[field], 1e12)
    pending = person["pending"]
    if not isinstance(pending, list) or any(not isinstance(p, list) or len(p) != 4 or not isinstance(p[3], bool)
                                            for p in pending):
        _fail(path, f"field '{name}.pending' is not a list of [due s, decision, action, wrong]")
    for due, seq, action, _wrong in pending:
        _number(path, f"{name}.pending", due, 1e12)
        check_count(path, f"{name}.pending", seq)
        check_count(path, f"{name}.pending", action, 0, 2)


def _loop(path: Path, config: ExperimentConfig, header: dict, fields: Fields, agent: SharedAgent) -> FrameLoop:
    world = _world(path, config, header, fields)
    autopilot = _autopilot(path, config, world, header["autopilot"])
    n, step = world.n_boats, header["step"]
    loop = FrameLoop(config, world, agent, autopilot, fields.array("rewards", np.float64, (n,), finite=True))
    loop.counts[:] = fields.array("counts", np.int64, (4, n), low=0, high=MAX_COUNT)
    log = fields.array("round_log", np.int64, (None, 3), low=0, high=MAX_COUNT)
    if len(log) and (log[:, 0].min() < 1 or log[:, 0].max() > step or log[:, 1].max() >= n):
        fields.fail("round_log", f"has a row that is not (frame in [1, {step}], boat in [0, {n}), contacts)")
    loop.round_log = [tuple(int(v) for v in row) for row in log]
    values = header["loop"]
    if not isinstance(values, dict) or set(values) != {"frame", "anchoring_known", "teaching"} or \
            not isinstance(values["anchoring_known"], bool):
        _fail(path, "field 'loop' is not the frame loop's state")
    loop.frame = check_count(path, "loop.frame", values["frame"], step, step)
    loop.anchoring_known = values["anchoring_known"]
    restore_teaching(path, loop, values["teaching"])
    return loop


def teaching_state(loop: FrameLoop) -> dict:
    """The takeover's state (exp_teaching), None when the run has none, and the robots it sailed last frame."""
    return {"takeover": None if loop.takeover is None else loop.takeover.state(), "taught": loop.taught.tolist()}


def _pilot_state(path: Path, name: str, state, n_targets: int) -> None:
    if not isinstance(state, dict) or set(state) != {"target_index", "side", "desired_heading_rad", "last_xy"}:
        _fail(path, f"field {name!r} is not the teacher's state")
    check_count(path, f"{name}.target_index", state["target_index"], 0, n_targets - 1)
    check_count(path, f"{name}.side", state["side"], 0, 1)
    if state["desired_heading_rad"] is not None:
        _number(path, f"{name}.desired_heading_rad", state["desired_heading_rad"], 1e6)
    last = state["last_xy"]
    if last is not None and (not isinstance(last, list) or len(last) != 2):
        _fail(path, f"field '{name}.last_xy' is not null or [x, y]")
    for v in last or ():
        _number(path, f"{name}.last_xy", v, 1e12)


def _check_takeover(path: Path, state, loop: FrameLoop) -> None:
    keys = {"in_control", "held_frames", "takeovers", "frames_in_control", "target", "mark_m", "since", "last_xy",
            "pilots"}
    if not isinstance(state, dict) or set(state) != keys:
        _fail(path, "field 'loop.teaching.takeover' is not the takeover's state")
    takeover, n_targets = loop.takeover, len(loop.world.course.targets)
    if state["in_control"] != -1 and state["in_control"] not in takeover.robots.tolist():
        _fail(path, f"field 'loop.teaching.takeover.in_control' is {state['in_control']!r}, not -1 or a robot")
    for name in ("held_frames", "takeovers", "frames_in_control"):
        check_count(path, f"loop.teaching.takeover.{name}", state[name])
    n = len(takeover.robots)
    best = state["mark_m"]
    if not isinstance(best, list) or len(best) != n or \
            any(v is not None and _number(path, "loop.teaching.takeover.mark_m", v, 1e12) < 0 for v in best):
        _fail(path, "field 'loop.teaching.takeover.mark_m' is not a distance (or null) per robot")
    for name, high in (("since", MAX_COUNT), ("target", n_targets - 1)):
        if not isinstance(state[name], list) or len(state[name]) != n:
            _fail(path, f"field 'loop.teaching.takeover.{name}' is not a count per robot")
        for v in state[name]:
            check_count(path, f"loop.teaching.takeover.{name}", v, 0, high)
    _check_positions(path, "loop.teaching.takeover.last_xy", state["last_xy"], n)
    pilots = state["pilots"]
    if not isinstance(pilots, dict) or set(pilots) != {str(b) for b in takeover.robots.tolist()}:
        _fail(path, "field 'loop.teaching.takeover.pilots' is not a teacher's state per robot")
    person = loop.config.trainer.teacher_model == "person-model"
    for b, pilot in pilots.items():
        _teacher_state(path, f"loop.teaching.takeover.pilots.{b}", pilot, n_targets, person)


def _check_positions(path: Path, name: str, rows, n: int) -> None:
    """``rows``: n entries, each null or [x, y] of finite numbers."""
    if not isinstance(rows, list) or len(rows) != n or \
            any(row is not None and (not isinstance(row, list) or len(row) != 2) for row in rows):
        _fail(path, f"field {name!r} is not null or [x, y] per robot")
    for row in rows:
        for v in row or ():
            _number(path, name, v, 1e12)


def restore_teaching(path: Path, loop: FrameLoop, state) -> None:
    """Give the loop's takeover the file's checked state (refused: RunStateError)."""
    if not isinstance(state, dict) or set(state) != {"takeover", "taught"}:
        _fail(path, "field 'loop.teaching' is not the teaching's state")
    if (state["takeover"] is None) != (loop.takeover is None):
        _fail(path, "field 'loop.teaching.takeover' does not match the run's configuration")
    taught = state["taught"]
    if not isinstance(taught, list) or len(taught) != loop.n_boats or not all(isinstance(v, bool) for v in taught):
        _fail(path, "field 'loop.teaching.taught' is not a bool per boat")
    if loop.takeover is not None:
        _check_takeover(path, state["takeover"], loop)
        loop.takeover.restore(state["takeover"])
    loop.taught[:] = taught


def load_run_state(path: Path, config: ExperimentConfig, state_size: int,
                   track: np.ndarray) -> tuple[FrameLoop, float, list[dict]]:
    """The FrameLoop a resume file holds (``track`` filled in place), the run's wall time and learning curve;
    RunStateError naming the file and the field when any field is not what ``save_run_state`` writes."""
    header, arrays = _read(path, config)
    try:
        return _restore(path, config, state_size, track, header, arrays)
    except CheckpointError as exc:  # a field check of checkpoint_fields: it names the file and the field
        raise RunStateError(f"{exc}; delete it to start the run afresh") from None


def _restore(path: Path, config: ExperimentConfig, state_size: int, track: np.ndarray, header: dict,
             arrays: dict[str, np.ndarray]) -> tuple[FrameLoop, float, list[dict]]:
    step = check_count(path, "step", header["step"], 0, config.agent.total_steps)
    agent_arrays = {k[len(AGENT_PREFIX):]: v for k, v in arrays.items() if k.startswith(AGENT_PREFIX)}
    fields = Fields(path, {k: v for k, v in arrays.items() if not k.startswith(AGENT_PREFIX)})
    t = config.trainer
    if not isinstance(header["agent"], dict):
        _fail(path, "field 'agent' is not an agent checkpoint's header")
    try:
        agent = agent_from_contents(SharedAgent, f"{path} (its agent checkpoint)", header["agent"], agent_arrays,
                                    (config.agent, t.boats, t.teacher_boats, state_size))
    except CheckpointError as exc:
        _fail(path, f"the agent's checkpoint in it is unusable: {exc}")
    if agent.step_count != step:
        _fail(path, f"agent at step {agent.step_count}, run state at {step}")
    loop = _loop(path, config, header, fields, agent)
    kept = fields.array("track", np.float64, track.shape)
    if np.isinf(kept).any():
        fields.fail("track", "holds an infinite pose")
    fields.finish()
    wall = _number(path, "wall_time_s", header["wall_time_s"], 1e12)
    curve = header["curve"]
    if wall < 0 or not isinstance(curve, list) or not all(isinstance(p, dict) for p in curve):
        _fail(path, "fields 'wall_time_s' or 'curve' are not a wall time >= 0 and a list of curve points")
    track[:] = kept
    return loop, wall, curve
