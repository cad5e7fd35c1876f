"""SharedAgent: one frame of the shared learner for all boats, used by agent_node and the headless trainer.

Both ``agent_node`` and ``sail-experiment`` call ``SharedAgent.step`` once per
frame with every boat's inputs, so the graph and the trainer cannot drift apart.

Timing (docs/ARCHITECTURE.md): at the call for frame t+1, ``states[i]`` is
s_{t+1}, ``rewards[i]`` is r_t (the reward of the frame just finished) and
``applied_actions[i]`` the action boat i applied during t -> t+1 (the teacher's
from its odom twist; ignored for robots, whose own choice is used). The agent

1. validates the inputs of present boats (finite states and rewards, actions in
   0..2) and refuses bad ones with ``InvalidInput`` before changing anything;
2. counts targets (reward >= target_reward) and adds the frame's summed reward to
   the measurement window;
3. records the teacher's states while in RECORD, then advances the schedule
   (building the partition on leaving RECORD);
4. updates Q(s_t, a_t) for every boat that learned in the phase the transition
   happened in, in the fixed order of ``boat_names``, so results are deterministic;
5. selects a_{t+1} for each released robot (greedy in EVALUATE) and remembers
   (s_{t+1}, a_{t+1}) for the boats that learn in the new phase.

A boat that is not ``present`` (its messages are missing) is neither updated nor
given an action (it keeps its last one), and its next transition starts afresh, as
after an anchored gap: no update ever spans a frame the boat did not report or was
anchored in. The RNG is one seeded PCG64 Generator; every frame draws exactly two
uniforms per boat, and the partition draws from it once, so a run resumed from a
checkpoint repeats the uninterrupted one exactly.

Roles per phase (``anchored`` is what the world must apply from this frame on):

| phase    | teacher             | robots                         |
| -------- | ------------------- | ------------------------------ |
| RECORD   | sails, recorded     | anchored                       |
| TEACH    | sails, updates Q    | released, select, update Q     |
| ANCHOR   | anchored, no update | released, select, update Q     |
| DONE     | sails, no update    | released, select (mixture), Q frozen |
| EVALUATE | sails, no update    | released, greedy, Q frozen     |
"""

from __future__ import annotations

from dataclasses import dataclass
import os
from typing import NamedTuple

import numba
import numpy as np

from sail_agent.core.actions import STRAIGHT
from sail_agent.core.config import AgentConfig, Phase
from sail_agent.core.discretiser import Discretiser, cells_from_dots
from sail_agent.core.qlearning import QLearner, _select, _update
from sail_agent.core.schedule import PhaseChange, Schedule


class InvalidInput(ValueError):
    """A present boat's input is malformed (the frame is refused and nothing changes)."""


class Decision(NamedTuple):
    """What one frame decided, for every boat in ``boat_names`` order (a NamedTuple: cheap per frame)."""

    step: int                     # frames seen so far, this one included
    phase: Phase                  # phase from this frame on
    actions: np.ndarray           # (B,) int64: robots' choices; teachers' applied action; absent boats keep theirs
    anchored: np.ndarray          # (B,) bool: anchoring wanted from this frame on (read-only)
    phase_change: PhaseChange | None
    summed_reward_row: tuple[int, float] | None  # (step, summed reward of the window) when a window closed


@dataclass(frozen=True)
class Measurements:
    """The paper's measurements so far."""

    summed_reward: np.ndarray      # (n, 2): step at the window's end, summed reward of all boats in it
    entropy_bits: np.ndarray | None  # (m,) H(s) per state, None before the partition exists


@numba.njit(cache=True)
def _prepare(states, rewards, applied, present, is_teacher, target_reward, targets):
    """Validate present boats' inputs: (boat, fault code, 0) on a fault; else count targets and return
    (-1, targets of the slowest teacher, summed reward of present boats)."""
    n_boats, d = states.shape
    for b in range(n_boats):
        if not present[b]:
            continue
        for k in range(d):
            if not np.isfinite(states[b, k]):
                return b, 1, 0.0
        if not np.isfinite(rewards[b]):
            return b, 2, 0.0
        if is_teacher[b] and (applied[b] < 0 or applied[b] > 2):
            return b, 3, 0.0
    total = 0.0
    slowest_teacher = -1
    for b in range(n_boats):
        if present[b]:
            total += rewards[b]
            if rewards[b] >= target_reward:
                targets[b] += 1
        if is_teacher[b] and (slowest_teacher < 0 or targets[b] < slowest_teacher):
            slowest_teacher = targets[b]
    return -1, max(slowest_teacher, 0), total


_INPUT_FAULTS = {1: "non-finite state", 2: "non-finite reward", 3: "applied action not in 0..2"}


# Rows of the per-phase-pair role matrix and of the per-boat transition memory.
IS_TEACHER, LEARNS_OLD, ACTS_NEW, LEARNS_NEW = 0, 1, 2, 3
PREV_CELL, PREV_ACTION, HAS_PREV = 0, 1, 2


@numba.njit(cache=True)
def _frame(has_partition, generator_norms, dots, cells, q, learning, greedy_only, rewards, applied, present,
           roles, memory, uniforms, actions):
    """Steps 4 and 5 of SharedAgent.step (see the module docstring), in one compiled pass.

    ``learning`` = (alpha, gamma, epsilon, beta); ``roles`` (4, B) bool and ``memory``
    (3, B) int64 rows as named above; few arguments keep the call's dispatch cheap.
    """
    n_boats = present.shape[0]
    alpha, gamma, epsilon, beta = learning[0], learning[1], learning[2], learning[3]
    if has_partition:
        cells_from_dots(dots, generator_norms, cells)
        for b in range(n_boats):
            if present[b] and roles[LEARNS_OLD, b] and memory[HAS_PREV, b]:
                a = applied[b] if roles[IS_TEACHER, b] else memory[PREV_ACTION, b]
                _update(q, memory[PREV_CELL, b], a, rewards[b], cells[b], alpha, gamma)
    for b in range(n_boats):
        if not present[b]:
            memory[HAS_PREV, b] = 0
            continue
        if roles[IS_TEACHER, b]:
            actions[b] = applied[b]
        elif roles[ACTS_NEW, b] and has_partition:
            actions[b] = _select(q[cells[b]], uniforms[b, 0], uniforms[b, 1], epsilon, beta, greedy_only)
        else:
            actions[b] = STRAIGHT
        if has_partition and roles[LEARNS_NEW, b]:
            memory[PREV_CELL, b] = cells[b]
            memory[PREV_ACTION, b] = actions[b]
            memory[HAS_PREV, b] = 1
        else:
            memory[HAS_PREV, b] = 0


@dataclass(frozen=True)
class _Roles:
    learns: np.ndarray
    acts: np.ndarray
    anchored: np.ndarray


def _roles(is_teacher: np.ndarray) -> dict[Phase, _Roles]:
    robot = ~is_teacher
    none = np.zeros_like(is_teacher)
    table = {
        Phase.RECORD: (none, none, robot),
        Phase.TEACH: (np.ones_like(is_teacher), robot, none),
        Phase.ANCHOR: (robot, robot, is_teacher),
        Phase.DONE: (none, robot, none),
        Phase.EVALUATE: (none, robot, none),
    }
    roles = {}
    for phase, arrays in table.items():
        frozen = []
        for a in arrays:
            a = np.array(a, dtype=np.bool_)
            a.setflags(write=False)
            frozen.append(a)
        roles[phase] = _Roles(*frozen)
    return roles


class SharedAgent:
    """The shared Q-learner of all boats with the paper's schedule; ``step`` once per frame."""

    def __init__(self, config: AgentConfig, boat_names, teacher_boats, state_size: int,
                 discretiser: Discretiser | None = None, q: np.ndarray | None = None):
        self.config = config
        self.boat_names = tuple(boat_names)
        self.teacher_boats = tuple(teacher_boats)
        self.state_size = int(state_size)
        if not self.boat_names or len(set(self.boat_names)) != len(self.boat_names):
            raise ValueError(f"boat names must be non-empty and distinct, got {list(self.boat_names)}")
        unknown = [t for t in self.teacher_boats if t not in self.boat_names]
        if unknown:
            raise ValueError(f"teacher boats {unknown} are not among the boats {list(self.boat_names)}")
        if not self.teacher_boats and not config.evaluate:
            raise ValueError("the schedule needs at least one teacher boat (or evaluate=True)")
        if self.state_size < 1:
            raise ValueError(f"state_size must be >= 1, got {state_size}")
        if discretiser is not None and (discretiser.m != config.m or discretiser.state_size != self.state_size):
            raise ValueError(f"partition is {discretiser.m} x {discretiser.state_size}, "
                             f"expected m = {config.m} x state_size = {self.state_size}")
        if config.evaluate and discretiser is None:
            raise ValueError("evaluate=True needs a partition: load a checkpoint that has one")
        n = len(self.boat_names)
        self.is_teacher = np.array([b in self.teacher_boats for b in self.boat_names], dtype=np.bool_)
        self._teacher_index = np.flatnonzero(self.is_teacher)
        self._roles = _roles(self.is_teacher)
        self.rng = np.random.Generator(np.random.PCG64(config.seed))
        self.schedule = Schedule(config)
        self.learner = QLearner(config.m, config.alpha, config.gamma, config.epsilon, config.beta, q)
        self.discretiser = discretiser
        self.step_count = 0
        self.targets = np.zeros(n, dtype=np.int64)
        self.actions = np.full(n, STRAIGHT, dtype=np.int64)
        self._memory = np.zeros((3, n), dtype=np.int64)
        self._memory[PREV_ACTION] = STRAIGHT
        self.prev_cell, self.prev_action = self._memory[PREV_CELL], self._memory[PREV_ACTION]
        self._role_pairs: dict[tuple[Phase, Phase], np.ndarray] = {}
        self._learning = np.array([config.alpha, config.gamma, config.epsilon, config.beta])
        self._cells = np.zeros(n, dtype=np.int64)
        self._uniforms = np.zeros((n, 2), dtype=np.float64)
        self._all_present = np.ones(n, dtype=np.bool_)
        self._recorded: list[np.ndarray] = []
        self._recorded_keys: set[bytes] = set()
        self._summed_rows: list[tuple[int, float]] = []
        self._window_sum = 0.0
        self._set_partition(discretiser)

    # --- the per-frame call ---------------------------------------------------------------

    @property
    def n_boats(self) -> int:
        return len(self.boat_names)

    @property
    def phase(self) -> Phase:
        """The phase whose roles apply now (EVALUATE overrides the schedule)."""
        return Phase.EVALUATE if self.config.evaluate else self.schedule.phase

    @property
    def anchored(self) -> np.ndarray:
        """(B,) anchoring the current phase wants."""
        return self._roles[self.phase].anchored

    @property
    def has_prev(self) -> np.ndarray:
        """(B,) bool: which boats have a transition pending (updated at the next frame)."""
        return self._memory[HAS_PREV].astype(bool)

    @property
    def q(self) -> np.ndarray:
        """The shared Q-table (m, 3), live."""
        return self.learner.q

    def teacher_targets(self) -> int:
        """Targets entered by the slowest teacher boat (all teachers must sail a round)."""
        return int(self.targets[self._teacher_index].min()) if len(self._teacher_index) else 0

    def step(self, states, rewards, applied_actions, present=None) -> Decision:
        """One frame for all boats; see the module docstring for the order of events."""
        n, d = self.n_boats, self.state_size
        states = np.ascontiguousarray(states, dtype=np.float64)
        rewards = np.ascontiguousarray(rewards, dtype=np.float64)
        applied = np.ascontiguousarray(applied_actions, dtype=np.int64)
        present = self._all_present if present is None else np.ascontiguousarray(present, dtype=np.bool_)
        if states.shape != (n, d) or rewards.shape != (n,) or applied.shape != (n,) or present.shape != (n,):
            raise InvalidInput(f"expected states ({n}, {d}), rewards, applied actions and present ({n},); got "
                               f"{states.shape}, {rewards.shape}, {applied.shape}, {present.shape}")
        boat, code_or_targets, frame_sum = _prepare(states, rewards, applied, present, self.is_teacher,
                                         self.config.target_reward, self.targets)
        if boat >= 0:
            raise InvalidInput(f"boat {self.boat_names[boat]}: {_INPUT_FAULTS[code_or_targets]}")
        self.step_count += 1
        step = self.step_count
        self._window_sum += frame_sum
        row = None
        if step % self.config.measure_every_steps == 0:
            row = (step, self._window_sum)
            self._summed_rows.append(row)
            self._window_sum = 0.0

        old_phase = self.phase
        old = self._roles[old_phase]
        change = None
        if not self.config.evaluate:
            if self.schedule.phase is Phase.RECORD:
                self._record(states, present)
            change = self.schedule.advance(step, code_or_targets, len(self._recorded))
            if change is not None and change.previous is Phase.RECORD and self.discretiser is None:
                self._set_partition(Discretiser.from_recorded(
                    np.asarray(self._recorded), self.config.m, self.config.discretiser, self.rng,
                    self.config.kmeans_iterations))
                self._recorded, self._recorded_keys = [], set()
        new_phase = self.phase
        new = self._roles[new_phase]
        roles = self._role_pairs.get((old_phase, new_phase))
        if roles is None:
            roles = self._role_pairs[(old_phase, new_phase)] = np.array(
                [self.is_teacher, old.learns, new.acts, new.learns], dtype=np.bool_)
        self.rng.random(out=self._uniforms)
        has_partition = self.discretiser is not None
        if has_partition:
            np.matmul(states, self._generators_t, out=self._dots)
        _frame(has_partition, self._generator_norms, self._dots, self._cells, self.learner.q, self._learning,
               self.config.evaluate, rewards, applied, present, roles, self._memory, self._uniforms, self.actions)
        return Decision(step, new_phase, self.actions.copy(), new.anchored, change, row)

    def _record(self, states: np.ndarray, present: np.ndarray) -> None:
        # A stalled teacher repeats its state: keep distinct states only, so m of them suffice.
        for b in self._teacher_index:
            if present[b]:
                key = states[b].tobytes()
                if key not in self._recorded_keys:
                    self._recorded_keys.add(key)
                    self._recorded.append(states[b].copy())

    def _set_partition(self, discretiser: Discretiser | None) -> None:
        self.discretiser = discretiser
        if discretiser is None:  # typed placeholders keep the compiled kernel's signature
            self._generators_t = np.zeros((self.state_size, 1))
            self._generator_norms = np.zeros(1)
            self._dots = np.zeros((self.n_boats, 1))
        else:
            self._generators_t = discretiser.generators_t
            self._generator_norms = discretiser.generator_norms
            self._dots = np.zeros((self.n_boats, discretiser.m))

    # --- measurements -----------------------------------------------------------------------

    @property
    def recorded_states(self) -> np.ndarray:
        """(N, D) the teacher states recorded so far (empty once the partition is built)."""
        return np.asarray(self._recorded).reshape(-1, self.state_size)

    @property
    def measurements(self) -> Measurements:
        """Summed reward per window as (step, sum) rows, and per-state entropy once a partition exists."""
        rows = np.array(self._summed_rows, dtype=np.float64).reshape(-1, 2)
        entropy = self.learner.entropy() if self.discretiser is not None else None
        return Measurements(rows, entropy)

    # --- checkpoints ------------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> None:
        """Write a checkpoint atomically (see sail_agent.core.checkpoint)."""
        from sail_agent.core.checkpoint import write_checkpoint

        write_checkpoint(path, self._header(), self._arrays())

    @classmethod
    def load(cls, path: str | os.PathLike, config: AgentConfig | None = None, boat_names=None,
             teacher_boats=None, state_size: int | None = None) -> SharedAgent:
        """Read a checkpoint, refusing it (CheckpointError naming the problem) if it does not match.

        Every given expectation must match the file; of the config only ``evaluate``
        and ``total_steps`` may differ (the expected values then apply).
        """
        from sail_agent.core.checkpoint import check_expectations, read_checkpoint

        header, arrays = read_checkpoint(path)
        saved = AgentConfig(**header["config"])
        check_expectations(path, header, saved, config, boat_names, teacher_boats, state_size)
        if config is not None:
            saved = AgentConfig(**{**saved.as_dict(), "evaluate": config.evaluate,
                                   "total_steps": config.total_steps})
        generators = arrays["generators"]
        discretiser = Discretiser(generators) if generators.shape[0] else None
        if saved.evaluate and discretiser is None:
            from sail_agent.core.checkpoint import CheckpointMismatch

            raise CheckpointMismatch(f"{path}: evaluate needs a partition, but the checkpoint is still recording")
        agent = cls(saved, header["boat_names"], header["teacher_boats"], header["state_size"],
                    discretiser=discretiser, q=arrays["q"])
        agent._restore(header, arrays)
        return agent

    def _header(self) -> dict:
        return {
            "config": self.config.as_dict(),
            "boat_names": list(self.boat_names),
            "teacher_boats": list(self.teacher_boats),
            "state_size": self.state_size,
            "m": self.config.m,
            "step": self.step_count,
            "schedule": self.schedule.state(),
            "rng": self.rng.bit_generator.state,
        }

    def _arrays(self) -> dict[str, np.ndarray]:
        g = self.discretiser.generators if self.discretiser is not None else np.zeros((0, self.state_size))
        return {
            "q": self.learner.q,
            "generators": g,
            "recorded": self.recorded_states,
            "targets": self.targets,
            "actions": self.actions,
            "prev_cell": self.prev_cell,
            "prev_action": self.prev_action,
            "has_prev": self.has_prev,
            "summed_reward": np.array(self._summed_rows, dtype=np.float64).reshape(-1, 2),
            "window_sum": np.array([self._window_sum]),
        }

    def _restore(self, header: dict, arrays: dict[str, np.ndarray]) -> None:
        self.step_count = int(header["step"])
        self.schedule.restore(header["schedule"])
        self.rng.bit_generator.state = header["rng"]
        for name in ("targets", "actions", "prev_cell", "prev_action"):
            getattr(self, name)[:] = arrays[name]
        self._memory[HAS_PREV] = arrays["has_prev"]
        self._recorded = [row.copy() for row in arrays["recorded"]]
        self._recorded_keys = {row.tobytes() for row in self._recorded}
        self._summed_rows = [(int(s), float(v)) for s, v in arrays["summed_reward"]]
        self._window_sum = float(arrays["window_sum"][0])




