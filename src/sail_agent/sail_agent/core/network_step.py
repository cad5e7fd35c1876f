"""The ``dqfd`` learner's half of a frame: transitions into replay, DQfD updates, the robots' choices.

Same roles and timing as the tabular ``LearnerStep`` (see the package README): at frame t+1 every
present boat with a pending transition (s_t, a_t) adds (s_t, a_t, r_t, s_{t+1}) to a replay
memory (the teacher's, with its applied action, to the demonstrations, which are kept for the
whole run; the robots' to a ring of ``replay_capacity``); then the robots that act choose a_{t+1}
by the paper's mixture rule on the network's Q(s_{t+1}, .). The teacher's transitions are kept
from the first frame on, also while the schedule records. When recording ends (``start``), the
network standardises its inputs by the recorded teacher states and is pre-trained on the
demonstrations alone for ``pretrain_updates`` updates, as DQfD does; from then on, in frames where
some boat learns, every ``train_every_steps`` frames one Adam update on a batch of
``batch_size`` demonstrations plus ``batch_size`` robot transitions (once there are any). The
target network follows every ``target_update_updates`` updates. Rewards enter scaled by
``reward_scale`` (Q in units of 1/reward_scale rewards), so the mixture rule's beta is
``beta / reward_scale`` on these Q-values. Minibatches are drawn from a Generator of the learner's
own, so the agent's draw budget per frame stays the paper's.
"""

from __future__ import annotations

import numpy as np

from sail_agent.core.actions import N_ACTIONS, STRAIGHT
from sail_agent.core.config import AgentConfig, Phase
from sail_agent.core.learner_step import roles_by_phase
from sail_agent.core.network import Batch, LossWeights, QNetwork, choose_actions, dqfd_gradients
from sail_agent.core.replay import Replay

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
        self._rule = np.array([config.epsilon, config.beta / config.reward_scale, float(config.evaluate)])
        self._phase_masks: dict[tuple[Phase, Phase], tuple[np.ndarray, np.ndarray, bool]] = {}

    @property
    def has_prev(self) -> np.ndarray:
        return self._has_prev.copy()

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

    def _masks(self, phases: tuple[Phase, Phase]) -> tuple[np.ndarray, np.ndarray, bool]:
        """(which boats' transitions are kept, which robots act, whether anybody learns) of a phase pair."""
        masks = self._phase_masks.get(phases)
        if masks is None:
            old, new = self._roles[phases[0]], self._roles[phases[1]]
            keep = (old[0] & ~self.is_teacher) if self.config.td_weight else np.zeros_like(old[0])
            keep = keep | (self.is_teacher & ~old[2])  # the teacher's transitions whenever it sails
            masks = self._phase_masks[phases] = (keep, new[1] & ~self.is_teacher, bool(old[0].any()))
        return masks

    def step(self, states, rewards, applied, present, phases: tuple[Phase, Phase], rng: np.random.Generator):
        """The frame that moved from ``phases[0]`` to ``phases[1]``; returns the live (B,) actions."""
        keep, acting, learns = self._masks(phases)
        rng.random(out=self._uniforms)
        self._remember(states, rewards, applied, keep & present & self._has_prev)
        self.frames += 1
        if learns and self.started and self.frames % self.config.train_every_steps == 0:
            self._update(with_robots=len(self.robots) > 0)
        self._act(states, applied, present, acting & present)
        self._has_prev[:] = present
        if present.all():
            self.prev_state[:] = states
            self.prev_action[:] = self.actions
        else:
            self.prev_state[present] = states[present]
            self.prev_action[present] = self.actions[present]
        return self.actions

    def _remember(self, states, rewards, applied, keep) -> None:
        """Store the finished transition of every boat in ``keep``: the teacher's with its applied action
        among the demonstrations, a robot's with its own choice among the robots' (only the TD loss uses them)."""
        scale = self.config.reward_scale
        for b in np.flatnonzero(keep):
            if self.is_teacher[b]:
                self.demos.add_one(self.prev_state[b], applied[b], rewards[b] * scale, states[b])
            else:
                self.robots.add_one(self.prev_state[b], self.prev_action[b], rewards[b] * scale, states[b])

    def _act(self, states, applied, present, acting) -> None:
        """Teachers keep their applied action; acting robots choose on Q; other robots go straight."""
        np.copyto(self.actions, applied, where=present & self.is_teacher)
        if not self.started:
            acting = np.zeros_like(acting)
        np.copyto(self.actions, STRAIGHT, where=present & ~self.is_teacher & ~acting)
        if acting.any():
            choose_actions(states, acting, self.net.layers, self._uniforms, self._rule, self.actions)

    def _update(self, with_robots: bool) -> None:
        if len(self.demos) == 0:
            return
        parts = [self.demos.sample(self.rng, self.config.batch_size, demo=True)]
        if with_robots and self.config.td_weight:
            parts.append(self.robots.sample(self.rng, self.config.batch_size, demo=False))
        batch = Batch(*(np.concatenate(field) for field in zip(*parts, strict=True)))
        self.net.apply_gradients(dqfd_gradients(self.net, self.target, batch, self.weights),
                                 self.config.learning_rate)
        if self.net.updates % self.config.target_update_updates == 0:
            self.target.copy_params_from(self.net)

    def state(self) -> dict[str, np.ndarray]:
        """Every array of this learner, for a checkpoint."""
        out = {"actions": self.actions, "prev_action": self.prev_action, "prev_state": self.prev_state,
               "has_prev": self._has_prev, "net_started_frames": np.array([int(self.started), self.frames])}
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
        self.started, self.frames = bool(arrays["net_started_frames"][0]), int(arrays["net_started_frames"][1])
        self.net.restore(arrays)
        self.target.restore({k[len("target_"):]: v for k, v in arrays.items() if k.startswith("target_")})
        self.demos.restore(arrays, "demos")
        self.robots.restore(arrays, "robots")
        self.rng.bit_generator.state = rng_state
