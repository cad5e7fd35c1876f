"""The ``dqfd`` learner's half of a frame: transitions into replay, DQfD updates, the robots' choices.

Same roles and timing as the tabular ``LearnerStep`` (see the package README): at frame t+1 every
present boat with a pending transition (s_t, a_t) adds (s_t, a_t, r_t, s_{t+1}) to a replay
memory (the teacher's, with its applied action, to the demonstrations, which are kept for the
whole run; the robots' to a ring of ``replay_capacity``); then the robots that act choose a_{t+1}
by the paper's mixture rule on the network's Q(s_{t+1}, .). The teacher's transitions are kept
from the first frame on, also while the schedule records. When recording ends (``start``), the
network standardises its inputs by the recorded teacher states and is pre-trained on the
demonstrations alone for ``pretrain_updates`` updates, as DQfD does; from then on, in frames where
some boat learns, every ``train_every_steps`` frames (before that frame's transitions are stored)
one Adam update on a batch of ``batch_size`` demonstrations plus ``batch_size`` robot transitions
(once there are any, and only when the TD term is on). The
target network follows every ``target_update_updates`` updates. Rewards enter scaled by
``reward_scale`` (Q in units of 1/reward_scale rewards), so the mixture rule's beta is
``beta / reward_scale`` on these Q-values. Minibatches are drawn from a Generator of the learner's
own, so the agent's draw budget per frame stays the paper's.
"""

from __future__ import annotations

import numba
import numpy as np

from sail_agent.core.actions import N_ACTIONS, STRAIGHT
from sail_agent.core.config import AgentConfig, Phase
from sail_agent.core.learner_step import roles_by_phase
from sail_agent.core.network import Batch, LossWeights, QNetwork, choose_action
from sail_agent.core.replay import Replay, store

DEMO_CAPACITY = 1_000_000  # teacher transitions kept: more than a paper run's teacher sails


class NetworkStep:
    """Replay, DQfD updates and choices for all boats; ``step`` once per frame."""

    def __init__(self, config: AgentConfig, is_teacher: np.ndarray, state_size: int):
        n = len(is_teacher)
        self.config = config
        self.is_teacher = np.asarray(is_teacher, dtype=np.bool_)
        self._roles = roles_by_phase(self.is_teacher)
        self.rng = np.random.Generator(np.random.PCG64([config.seed, 0xD0F0]))
        self.net = QNetwork(state_size, config.hidden_units, N_ACTIONS, self.rng)
        self.target = QNetwork(state_size, config.hidden_units, N_ACTIONS, self.rng)
        self.target.copy_params_from(self.net)
        self.demos = Replay(DEMO_CAPACITY, state_size)
        self.robots = Replay(config.replay_capacity, state_size)
        self.weights = LossWeights(config.td_weight, config.margin_weight, config.margin, config.gamma,
                                   config.demo_loss == "cross_entropy")
        self.started = False
        self.frames = 0
        self.actions = np.full(n, STRAIGHT, dtype=np.int64)
        self.prev_action = np.full(n, STRAIGHT, dtype=np.int64)
        self.prev_state = np.zeros((n, state_size))
        self._has_prev = np.zeros(n, dtype=np.bool_)
        self._uniforms = np.zeros((n, 2))
        self._rule = np.array([config.epsilon, config.beta / config.reward_scale, float(config.evaluate),
                               config.reward_scale])
        # A teacher's reaction time: the rows of each boat's last demonstrations, and how many it stored in a row.
        self.demo_rows = np.zeros((n, max(1, config.reaction_steps)), dtype=np.int64)
        self.demo_streak = np.zeros(n, dtype=np.int64)
        self._memory = (self.prev_state, self.prev_action, self._has_prev, self.actions, self.demo_rows,
                        self.demo_streak, config.reaction_steps)
        self._nobody = np.zeros(n, dtype=np.bool_)  # acts on the network before pre-training
        self._replays = (self.demos.buffers, self.robots.buffers)
        self._batches = {robots: _batch_buffers(config.batch_size, state_size, robots) for robots in (False, True)}
        self._phase_masks: dict[tuple[Phase, Phase], tuple[tuple[np.ndarray, ...], bool]] = {}

    @property
    def has_prev(self) -> np.ndarray:
        """(B,) bool: which boats have a transition pending (stored at the next frame)."""
        return self._has_prev.copy()

    @has_prev.setter
    def has_prev(self, value) -> None:
        self._has_prev[:] = value

    @property
    def q(self) -> np.ndarray:
        """No Q-table: (0, 3). The network's Q-values are ``net.q(states)``."""
        return np.zeros((0, N_ACTIONS))

    def anchored(self, phase: Phase) -> np.ndarray:
        """(B,) read-only: the boats anchored in ``phase``."""
        return self._roles[phase][2]

    def start(self, recorded_states: np.ndarray) -> None:
        """Recording is over: standardise by the recorded states and pre-train on the demonstrations."""
        self.net.set_standardisation(recorded_states)
        self.target.copy_params_from(self.net)
        for _ in range(self.config.pretrain_updates):
            self._update(with_robots=False)
        self.started = True

    def _masks(self, phases: tuple[Phase, Phase]) -> tuple[tuple[np.ndarray, ...], bool]:
        """((which boats' transitions are kept, which robots act, which boats teach), whether anybody learns)
        of a phase pair."""
        masks = self._phase_masks.get(phases)
        if masks is None:
            old, new = self._roles[phases[0]], self._roles[phases[1]]
            keep = (old[0] & ~self.is_teacher) if self.config.td_weight else np.zeros_like(old[0])
            keep = keep | (self.is_teacher & ~old[2])  # the teacher's transitions whenever it sails
            masks = self._phase_masks[phases] = ((keep, new[1] & ~self.is_teacher, self.is_teacher),
                                                 bool(old[0].any()))
        return masks

    def step(self, states, rewards, applied, present, phases: tuple[Phase, Phase], rng: np.random.Generator,
             taught: np.ndarray | None = None):
        """The frame that moved from ``phases[0]`` to ``phases[1]``; returns the live (B,) actions. A ``taught``
        robot's transition is the teacher's this frame: stored among the demonstrations with its applied
        action, which it keeps."""
        masks, learns = self._masks(phases)
        if taught is not None:
            masks = (masks[0] | taught, masks[1] & ~taught, masks[2] | taught)
        rng.random(out=self._uniforms)
        self.frames += 1
        if learns and self.started and self.frames % self.config.train_every_steps == 0:
            self._update(with_robots=len(self.robots) > 0)
        if not self.started:
            masks = (masks[0], self._nobody, masks[2])
        network_frame((states, rewards, applied, present), masks, self._memory, self._replays, self.net.layers,
                      self._uniforms, self._rule)
        return self.actions

    def _update(self, with_robots: bool) -> None:
        """One Adam step on ``batch_size`` demonstrations (and as many robot transitions when the TD term
        is on and there are any)."""
        if len(self.demos) == 0:
            return
        k = self.config.batch_size
        batch = self._batches[bool(with_robots and self.config.td_weight)]
        td = self.config.td_weight != 0.0
        self.demos.sample_into(self.rng, batch[:4], 0, k, next_states=td)
        if len(batch.demo) > k:
            self.robots.sample_into(self.rng, batch[:4], k, k)
        self.net.train(batch, self.target, self.weights, self.config.learning_rate)
        if self.net.updates % self.config.target_update_updates == 0:
            self.target.copy_params_from(self.net)

    def state(self) -> dict[str, np.ndarray]:
        """Every array of this learner, for a checkpoint."""
        out = {"actions": self.actions, "prev_action": self.prev_action, "prev_state": self.prev_state,
               "has_prev": self._has_prev, "net_started_frames": np.array([int(self.started), self.frames]),
               "demo_rows": self.demo_rows, "demo_streak": self.demo_streak}
        out.update(self.net.state())
        out.update({f"target_{k}": v for k, v in self.target.state().items()})
        out.update(self.demos.state("demos"))
        out.update(self.robots.state("robots"))
        return out

    def restore(self, arrays: dict[str, np.ndarray], rng_state: dict) -> None:
        self.actions[:] = arrays["actions"]
        self.prev_action[:] = arrays["prev_action"]
        self.prev_state[:] = arrays["prev_state"]
        self._has_prev[:] = arrays["has_prev"]
        self.demo_rows[:] = arrays["demo_rows"]
        self.demo_streak[:] = arrays["demo_streak"]
        self.started, self.frames = bool(arrays["net_started_frames"][0]), int(arrays["net_started_frames"][1])
        self.net.restore(arrays)
        self.target.restore({k[len("target_"):]: v for k, v in arrays.items() if k.startswith("target_")})
        self.demos.restore(arrays, "demos")
        self.robots.restore(arrays, "robots")
        self.rng.bit_generator.state = rng_state


def _batch_buffers(batch_size: int, state_size: int, with_robots: bool) -> Batch:
    """A reusable batch: ``batch_size`` demonstrations, then as many robot transitions ``with_robots``."""
    n = 2 * batch_size if with_robots else batch_size
    return Batch(np.zeros((n, state_size)), np.zeros(n, dtype=np.int64), np.zeros(n), np.zeros((n, state_size)),
                 np.arange(n) < batch_size)


@numba.njit(cache=True)
def network_frame(inputs, masks, memory, replays, layers, uniforms, rule):
    """One frame for every boat, in place. ``inputs`` is (states, rewards, applied, present), ``masks`` (keep,
    acting, is_teacher), ``memory`` (prev_state, prev_action, has_prev, actions, demo_rows, demo_streak,
    reaction_steps), ``replays`` the demonstrations' and the robots' ``Replay.buffers``, ``rule`` (epsilon, beta,
    greedy_only, reward_scale).

    A present boat in ``keep`` with a pending transition stores it (the teacher's, with its applied action,
    among the demonstrations; a robot's, with its choice, among the robots'); then the teacher keeps its
    applied action, a present robot in ``acting`` chooses by the mixture rule on Q and any other robot goes
    straight; present boats remember their state and action. With ``reaction_steps`` d > 0 a teacher's
    applied action also labels its demonstration of d stores before (``relabel``)."""
    states, rewards, applied, present = inputs
    keep, acting, is_teacher = masks
    prev_state, prev_action, has_prev, actions, demo_rows, demo_streak, reaction_steps = memory
    demos, robots = replays
    for b in range(states.shape[0]):
        if not present[b]:
            has_prev[b] = False
            demo_streak[b] = 0
            continue
        if keep[b] and has_prev[b]:
            if is_teacher[b]:
                row = demos[4][0] % demos[4][1]
                store(demos, prev_state[b], applied[b], rewards[b] * rule[3], states[b])
                relabel(demos[2], demo_rows[b], demo_streak, b, row, applied[b], reaction_steps)
            else:
                store(robots, prev_state[b], prev_action[b], rewards[b] * rule[3], states[b])
                demo_streak[b] = 0
        else:
            demo_streak[b] = 0
        if is_teacher[b]:
            actions[b] = applied[b]
        elif acting[b]:
            actions[b] = choose_action(states[b], layers, uniforms[b, 0], uniforms[b, 1], rule)
        else:
            actions[b] = STRAIGHT
        has_prev[b] = True
        prev_state[b] = states[b]
        prev_action[b] = actions[b]


@numba.njit(cache=True)
def relabel(demo_actions, rows, streak, b, row, action, reaction_steps):
    """A teacher acts on what it saw a reaction time ago: boat ``b``'s demonstration of ``reaction_steps`` stores
    before this one (``row``), when it stored all of them in a row, takes ``action`` as its label; ``rows`` keeps
    the boat's last rows (a ring), ``streak[b]`` how many it stored in a row."""
    if reaction_steps <= 0:
        return
    k = streak[b]
    if k >= reaction_steps:
        demo_actions[rows[k % reaction_steps]] = action
    rows[k % reaction_steps] = row
    streak[b] = k + 1
