"""A small Q-network and its DQfD loss, in numpy: the function approximator of the ``dqfd`` learner.

``QNetwork``: inputs standardised by a fixed mean and scale (the recorded teacher states'), one
hidden layer of ReLU units, one output per action; He-initialised from a seeded Generator and
trained with Adam. ``dqfd_gradients`` is the loss of Hester et al. (2018), "Deep Q-learning from
Demonstrations", with one-step returns:

    J = td_weight * 1/2 (Q(s, a) - y)^2            every sampled transition, y = r + gamma max_a' Q'(s', a')
      + margin_weight * (max_a [Q(s, a) + l(a_E, a)] - Q(s, a_E))   demonstrations only

with Q' the target network, l(a_E, a) = ``margin`` for a != a_E and 0 for the teacher's own
action a_E: the large-margin term makes the teacher's action the greedy one by at least the margin
wherever the teacher was, the TD term fits Q to the rewards everywhere. With ``cross_entropy`` the
demonstrations' term is instead -log softmax(Q(s, .))[a_E] (behaviour cloning on Q as logits). Losses are means over the
batch. Parameters, Adam moments and step count are plain arrays (``state()`` / ``restore()``),
so a checkpoint resumes training bit for bit.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from sail_agent.core.qlearning import select_action

PARAMS = ("w1", "b1", "w2", "b2")
ADAM_BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


class Batch(NamedTuple):
    """Transitions (s, a, r, s') and which of them are the teacher's (``demo``)."""

    states: np.ndarray       # (N, D)
    actions: np.ndarray      # (N,) int
    rewards: np.ndarray      # (N,) already scaled
    next_states: np.ndarray  # (N, D)
    demo: np.ndarray         # (N,) bool


class LossWeights(NamedTuple):
    td_weight: float
    margin_weight: float
    margin: float
    gamma: float
    cross_entropy: bool  # the demonstrations' term is softmax cross-entropy on Q instead of the margin


class QNetwork:
    """Q(s, .) = relu(((s - mean) / scale) W1 + b1) W2 + b2."""

    def __init__(self, state_size: int, hidden_units: int, n_actions: int, rng: np.random.Generator):
        self.params = {
            "w1": rng.normal(0.0, np.sqrt(2.0 / state_size), (state_size, hidden_units)),
            "b1": np.zeros(hidden_units),
            "w2": rng.normal(0.0, np.sqrt(2.0 / hidden_units), (hidden_units, n_actions)),
            "b2": np.zeros(n_actions),
        }
        self.mean = np.zeros(state_size)
        self.inv_scale = np.ones(state_size)
        self.moments = {name: (np.zeros_like(p), np.zeros_like(p)) for name, p in self.params.items()}
        self.updates = 0

    def set_standardisation(self, states: np.ndarray) -> None:
        """Standardise inputs by the mean and spread of ``states`` (N, D) from now on."""
        self.mean = states.mean(axis=0)
        self.inv_scale = 1.0 / (states.std(axis=0) + 1e-6)

    def hidden(self, states: np.ndarray) -> np.ndarray:
        z = (states - self.mean) * self.inv_scale
        return np.maximum(z @ self.params["w1"] + self.params["b1"], 0.0), z

    def q(self, states: np.ndarray) -> np.ndarray:
        """(N, A) Q-values of (N, D) states."""
        h, _ = self.hidden(states)
        return h @ self.params["w2"] + self.params["b2"]

    @property
    def layers(self) -> tuple[np.ndarray, ...]:
        """(mean, inv_scale, w1, b1, w2, b2): what ``choose_actions`` reads."""
        p = self.params
        return self.mean, self.inv_scale, p["w1"], p["b1"], p["w2"], p["b2"]

    def apply_gradients(self, grads: dict[str, np.ndarray], learning_rate: float) -> None:
        """One Adam step."""
        self.updates += 1
        b1, b2 = ADAM_BETAS
        for name, g in grads.items():
            m, v = self.moments[name]
            m *= b1
            m += (1.0 - b1) * g
            v *= b2
            v += (1.0 - b2) * g * g
            m_hat = m / (1.0 - b1 ** self.updates)
            v_hat = v / (1.0 - b2 ** self.updates)
            self.params[name] -= learning_rate * m_hat / (np.sqrt(v_hat) + ADAM_EPS)

    def copy_params_from(self, other: QNetwork) -> None:
        for name in PARAMS:
            self.params[name][...] = other.params[name]
        self.mean, self.inv_scale = other.mean.copy(), other.inv_scale.copy()

    def state(self) -> dict[str, np.ndarray]:
        out = {f"net_{k}": v for k, v in self.params.items()}
        out.update({f"net_m_{k}": m for k, (m, _) in self.moments.items()})
        out.update({f"net_v_{k}": v for k, (_, v) in self.moments.items()})
        out.update(net_mean=self.mean, net_inv_scale=self.inv_scale, net_updates=np.array([self.updates]))
        return out

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        for name in PARAMS:
            self.params[name] = np.array(arrays[f"net_{name}"], dtype=np.float64)
            self.moments[name] = (np.array(arrays[f"net_m_{name}"], dtype=np.float64),
                                  np.array(arrays[f"net_v_{name}"], dtype=np.float64))
        self.mean = np.array(arrays["net_mean"], dtype=np.float64)
        self.inv_scale = np.array(arrays["net_inv_scale"], dtype=np.float64)
        self.updates = int(arrays["net_updates"][0])


def output_gradient(q: np.ndarray, next_q_target: np.ndarray, batch: Batch, w: LossWeights) -> np.ndarray:
    """dJ/dQ (N, A) of the DQfD loss for the batch's Q-values ``q`` and the target network's Q(s', .)."""
    n = len(batch.actions)
    rows = np.arange(n)
    grad = np.zeros_like(q)
    if w.td_weight:
        y = batch.rewards + w.gamma * next_q_target.max(axis=1)
        grad[rows, batch.actions] += w.td_weight * (q[rows, batch.actions] - y) / n
    if w.margin_weight and batch.demo.any() and w.cross_entropy:
        d = np.flatnonzero(batch.demo)
        z = q[d] - q[d].max(axis=1, keepdims=True)
        p = np.exp(z)
        p /= p.sum(axis=1, keepdims=True)
        p[np.arange(len(d)), batch.actions[d]] -= 1.0
        grad[d] += w.margin_weight * p / n
    elif w.margin_weight and batch.demo.any():
        d = np.flatnonzero(batch.demo)
        a_e = batch.actions[d]
        margins = q[d] + w.margin
        margins[np.arange(len(d)), a_e] -= w.margin
        best = margins.argmax(axis=1)
        np.add.at(grad, (d, best), w.margin_weight / n)
        np.add.at(grad, (d, a_e), -w.margin_weight / n)
    return grad


def dqfd_gradients(net: QNetwork, target: QNetwork, batch: Batch, w: LossWeights) -> dict[str, np.ndarray]:
    """Gradients of the DQfD loss with respect to ``net``'s parameters."""
    h, z = net.hidden(batch.states)
    q = h @ net.params["w2"] + net.params["b2"]
    next_q = target.q(batch.next_states) if w.td_weight else np.zeros_like(q)
    g = output_gradient(q, next_q, batch, w)
    gh = (g @ net.params["w2"].T) * (h > 0.0)
    return {"w1": z.T @ gh, "b1": gh.sum(axis=0), "w2": h.T @ g, "b2": g.sum(axis=0)}


@numba.njit(cache=True)
def choose_actions(states, acting, layers, uniforms, rule, actions):
    """For every boat b with ``acting[b]``: the mixture rule's action on the network's Q(states[b], .) into
    ``actions[b]``; ``rule`` is (epsilon, beta, greedy_only as 0/1)."""
    mean, inv_scale, w1, b1, w2, b2 = layers
    for b in range(states.shape[0]):
        if acting[b]:
            z = (states[b] - mean) * inv_scale
            h = np.maximum(np.dot(z, w1) + b1, 0.0)
            q = np.dot(h, w2) + b2
            actions[b] = select_action(q, uniforms[b, 0], uniforms[b, 1], rule[0], rule[1], rule[2] != 0.0)
