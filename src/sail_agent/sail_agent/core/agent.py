"""SharedAgent: one frame of the shared learner for all boats, the one call of agent_node and the headless trainer.

The phases' roles, the timing of a transition and the order of updates are in the package README.
"""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np

from sail_agent.core.agent_state import agent_bytes, load_agent, save_agent
from sail_agent.core.config import AgentConfig, Phase
from sail_agent.core.discretiser import Discretiser
from sail_agent.core.kernels import INPUT_FAULTS, prepare_frame
from sail_agent.core.learner_step import LearnerStep
from sail_agent.core.measurements import Measurements, SummedReward
from sail_agent.core.network_step import NetworkStep
from sail_agent.core.recording import Recording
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


def _check_setup(config: AgentConfig, boat_names: tuple, teacher_boats: tuple, state_size: int,
                 discretiser: Discretiser | None) -> None:
    if not boat_names or len(set(boat_names)) != len(boat_names):
        raise ValueError(f"boat names must be non-empty and distinct, got {list(boat_names)}")
    unknown = [t for t in teacher_boats if t not in boat_names]
    if unknown:
        raise ValueError(f"teacher boats {unknown} are not among the boats {list(boat_names)}")
    if not teacher_boats and not config.evaluate:
        raise ValueError("the schedule needs at least one teacher boat (or evaluate=True)")
    if config.missing_world:
        raise ValueError(f"AgentConfig has no world: {config.missing_world} unset "
                         "(AgentConfig.in_world(description) sets them from the world)")
    if state_size < 1:
        raise ValueError(f"state_size must be >= 1, got {state_size}")
    if discretiser is not None and (discretiser.m != config.m or discretiser.state_size != state_size):
        raise ValueError(f"partition is {discretiser.m} x {discretiser.state_size}, "
                         f"expected m = {config.m} x state_size = {state_size}")
    if config.evaluate and discretiser is None and not config.network:
        raise ValueError("evaluate=True needs a partition: load a checkpoint that has one")


def checked_taught(taught, applied: np.ndarray, present: np.ndarray, is_teacher: np.ndarray,
                   boat_names: tuple) -> np.ndarray | None:
    """The taught mask of the present robots, checked (InvalidInput), or None when no present robot was taught."""
    taught = np.ascontiguousarray(taught, dtype=np.bool_)
    if taught.shape != is_teacher.shape:
        raise InvalidInput(f"expected taught {is_teacher.shape}; got {taught.shape}")
    taught = taught & present & ~is_teacher
    bad = np.flatnonzero(taught & ((applied < 0) | (applied > 2)))
    if len(bad):
        raise InvalidInput(f"boat {boat_names[bad[0]]}: applied action not in 0..2")
    return taught if taught.any() else None


class SharedAgent:
    """The shared Q-learner of all boats with the paper's schedule; ``step`` once per frame."""

    def __init__(self, config: AgentConfig, boat_names, teacher_boats, state_size: int,
                 discretiser: Discretiser | None = None, q: np.ndarray | None = None):
        self.config = config
        self.boat_names = tuple(boat_names)
        self.teacher_boats = tuple(teacher_boats)
        self.state_size = int(state_size)
        _check_setup(config, self.boat_names, self.teacher_boats, self.state_size, discretiser)
        n = len(self.boat_names)
        self.is_teacher = np.array([b in self.teacher_boats for b in self.boat_names], dtype=np.bool_)
        self._teacher_index = np.flatnonzero(self.is_teacher)
        self.rng = np.random.Generator(np.random.PCG64(config.seed))
        self.schedule = Schedule(config)
        if config.network:
            self.learner_step = NetworkStep(config, self.is_teacher, self.state_size)
        else:
            self.learner_step = LearnerStep(config, self.is_teacher, self.state_size, q)
            self.learner_step.set_partition(discretiser)
        self.recording = Recording(self.state_size)
        self.summed_reward = SummedReward(config.measure_every_steps)
        self.step_count = 0
        self.targets = np.zeros(n, dtype=np.int64)
        self._all_present = np.ones(n, dtype=np.bool_)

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
        return self.learner_step.anchored(self.phase)

    @property
    def learner(self):
        """The paper learner's QLearner: the shared Q-table and its entropy (None for the dqfd learner)."""
        return getattr(self.learner_step, "learner", None)

    @property
    def q(self) -> np.ndarray:
        """The shared Q-table (m, 3), live; (0, 3) for the dqfd learner, whose Q is a network."""
        return self.learner_step.q

    @property
    def network(self):
        """The dqfd learner's QNetwork (None for the paper learner)."""
        return getattr(self.learner_step, "net", None)

    @property
    def discretiser(self) -> Discretiser | None:
        """The partition, None while recording and for the dqfd learner."""
        return getattr(self.learner_step, "discretiser", None)

    @property
    def actions(self) -> np.ndarray:
        """(B,) live: each boat's latest action."""
        return self.learner_step.actions

    @property
    def prev_cell(self) -> np.ndarray:
        return self.learner_step.prev_cell

    @property
    def prev_action(self) -> np.ndarray:
        return self.learner_step.prev_action

    @property
    def has_prev(self) -> np.ndarray:
        """(B,) bool: which boats have a transition pending (updated at the next frame)."""
        return self.learner_step.has_prev

    @property
    def recorded_states(self) -> np.ndarray:
        """(N, D) the teacher states recorded so far (empty once the partition is built)."""
        return self.recording.states

    @property
    def measurements(self) -> Measurements:
        """Summed reward per window as (step, sum) rows, and per-state entropy once a partition exists."""
        entropy = self.learner.entropy() if self.discretiser is not None else None
        return Measurements(self.summed_reward.array, entropy)

    def step(self, states, rewards, applied_actions, present=None, taught=None) -> Decision:
        """One frame for all boats: ``states`` (B, D) s_{t+1}, ``rewards`` (B,) r_t, ``applied_actions`` (B,)
        a_t as applied (read for teachers), ``present`` (B,) bool (None: all), ``taught`` (B,) bool (None: none):
        the robots whose a_t the teacher chose (it had taken them over), whose transition is then the
        teacher's, learnt with the applied action as a demonstration.

        Checks the present boats' inputs (InvalidInput, nothing changed), counts targets and the
        window's reward, records (RECORD), advances the schedule, updates Q and chooses a_{t+1}."""
        n, d = self.n_boats, self.state_size
        states = np.ascontiguousarray(states, dtype=np.float64)
        rewards = np.ascontiguousarray(rewards, dtype=np.float64)
        applied = np.ascontiguousarray(applied_actions, dtype=np.int64)
        present = self._all_present if present is None else np.ascontiguousarray(present, dtype=np.bool_)
        if states.shape != (n, d) or rewards.shape != (n,) or applied.shape != (n,) or present.shape != (n,):
            raise InvalidInput(f"expected states ({n}, {d}), rewards, applied actions and present ({n},); got "
                               f"{states.shape}, {rewards.shape}, {applied.shape}, {present.shape}")
        if taught is not None:
            taught = checked_taught(taught, applied, present, self.is_teacher, self.boat_names)
        boat, code_or_targets, frame_sum = prepare_frame(states, rewards, applied, present, self.is_teacher,
                                                         self.config.target_reward, self.targets)
        if boat >= 0:
            raise InvalidInput(f"boat {self.boat_names[boat]}: {INPUT_FAULTS[code_or_targets]}")
        self.step_count += 1
        step = self.step_count
        row = self.summed_reward.add(step, frame_sum)
        old_phase = self.phase
        change = None if self.config.evaluate else self._advance(step, states, present, code_or_targets)
        new_phase = self.phase
        actions = self.learner_step.step(states, rewards, applied, present, (old_phase, new_phase), self.rng, taught)
        return Decision(step, new_phase, actions.copy(), self.learner_step.anchored(new_phase), change, row)

    def forget_pending(self) -> None:
        """The frames broke off (the stamps jumped: a restarted world): no transition spans the break, so
        the pending ones are dropped and every boat starts anew at the next frame."""
        self.learner_step.has_prev = np.zeros(self.n_boats, dtype=np.bool_)

    def _advance(self, step: int, states: np.ndarray, present: np.ndarray, teacher_targets: int):
        if self.schedule.phase is Phase.RECORD:
            self.recording.add(states, present, self._teacher_index)
        change = self.schedule.advance(step, teacher_targets, len(self.recording))
        if change is not None and change.previous is Phase.RECORD and len(self.recording):
            c = self.config
            if c.network:
                self.learner_step.start(self.recording.states)
            else:
                self.learner_step.set_partition(Discretiser.from_recorded(
                    self.recording.states, c.m, c.discretiser, self.rng, c.kmeans_iterations))
            self.recording.clear()
        return change

    def save(self, path: str | os.PathLike) -> None:
        """Write a checkpoint atomically (see sail_agent.core.checkpoint)."""
        save_agent(self, path)

    def checkpoint_bytes(self) -> bytes:
        """The checkpoint ``save`` writes, as bytes (``load`` takes them back)."""
        return agent_bytes(self)

    @classmethod
    def load(cls, path: str | os.PathLike | bytes, config: AgentConfig | None = None, boat_names=None,
             teacher_boats=None, state_size: int | None = None, label=None) -> SharedAgent:
        """Read a checkpoint (a file, or its bytes, called ``label`` in messages), refusing it (CheckpointError
        naming the problem) if any field is not what ``save`` writes or it does not match.

        Every given expectation must match the file; of the config only ``evaluate`` and
        ``total_steps`` may differ (the expected values then apply), and its world values
        (when set) must be the file's.
        """
        return load_agent(cls, path, config, boat_names, teacher_boats, state_size, label)


def teacher_rounds(agent: SharedAgent) -> int:
    """Rounds the slowest teacher of ``agent`` has completed since the start."""
    teacher_targets = int(agent.targets[agent.is_teacher].min()) if agent.is_teacher.any() else 0
    return teacher_targets // agent.config.targets_per_round


def progress(agent: SharedAgent) -> dict:
    """Where ``agent``'s schedule stands (``Schedule.progress``; the phase is EVALUATE's when evaluating)."""
    c = agent.config
    state = agent.schedule.progress(agent.step_count, teacher_rounds(agent) * c.targets_per_round)
    if c.evaluate:
        state.update(phase=Phase.EVALUATE.value, teacher_rounds_left=0, anchor_steps_left=0, released=True)
    return state
