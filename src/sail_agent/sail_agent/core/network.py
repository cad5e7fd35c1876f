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

    def array(self) -> np.ndarray:
        """The weights as the kernels read them: (td_weight, margin_weight, margin, gamma, cross_entropy as 0/1)."""
        return np.array([self.td_weight, self.margin_weight, self.margin, self.gamma, float(self.cross_entropy)])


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
        # The arrays are only ever changed in place, so the kernels' views of them are made once.
        p = self.params
        self.layers = (self.mean, self.inv_scale, p["w1"], p["b1"], p["w2"], p["b2"])  # what the kernels read
        self._moment_arrays = (tuple(self.moments[name][0] for name in PARAMS),
                               tuple(self.moments[name][1] for name in PARAMS))

    def set_standardisation(self, states: np.ndarray) -> None:
        """Standardise inputs by the mean and spread of ``states`` (N, D) from now on."""
        self.mean[:] = states.mean(axis=0)
        self.inv_scale[:] = 1.0 / (states.std(axis=0) + 1e-6)

    def hidden(self, states: np.ndarray) -> np.ndarray:
        z = (states - self.mean) * self.inv_scale
        return np.maximum(z @ self.params["w1"] + self.params["b1"], 0.0), z

    def q(self, states: np.ndarray) -> np.ndarray:
        """(N, A) Q-values of (N, D) states."""
        h, _ = self.hidden(states)
        return h @ self.params["w2"] + self.params["b2"]

    def train(self, batch: Batch, target: QNetwork, weights: LossWeights, learning_rate: float) -> None:
        """One Adam step on the DQfD loss of ``batch`` (``target`` gives Q'(s', .))."""
        self.updates += 1
        train_kernel(tuple(batch), self.layers, target.layers, self._moment_arrays, weights.array(), learning_rate,
                     self.updates)

    def copy_params_from(self, other: QNetwork) -> None:
        for name in PARAMS:
            self.params[name][...] = other.params[name]
        self.mean[:] = other.mean
        self.inv_scale[:] = other.inv_scale

    def state(self) -> dict[str, np.ndarray]:
        out = {f"net_{k}": v for k, v in self.params.items()}
        out.update({f"net_m_{k}": m for k, (m, _) in self.moments.items()})
        out.update({f"net_v_{k}": v for k, (_, v) in self.moments.items()})
        out.update(net_mean=self.mean, net_inv_scale=self.inv_scale, net_updates=np.array([self.updates]))
        return out

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        """Take a checkpoint's arrays (``state()``'s), in place."""
        for name in PARAMS:
            first, second = self.moments[name]
            self.params[name][...] = arrays[f"net_{name}"]
            first[...] = arrays[f"net_m_{name}"]
            second[...] = arrays[f"net_v_{name}"]
        self.mean[:] = arrays["net_mean"]
        self.inv_scale[:] = arrays["net_inv_scale"]
        self.updates = int(arrays["net_updates"][0])


def output_gradient(q: np.ndarray, next_q_target: np.ndarray, batch: Batch, w: LossWeights) -> np.ndarray:
    """dJ/dQ (N, A) of the DQfD loss for the batch's Q-values ``q`` and the target network's Q(s', .)."""
    grad = np.zeros_like(q)
    output_gradient_kernel(q, next_q_target, tuple(batch), w.array(), grad)
    return grad


def dqfd_gradients(net: QNetwork, target: QNetwork, batch: Batch, w: LossWeights) -> dict[str, np.ndarray]:
    """Gradients of the DQfD loss with respect to ``net``'s parameters."""
    grads = gradients_kernel(tuple(batch), net.layers, target.layers, w.array())
    return dict(zip(PARAMS, grads, strict=True))


@numba.njit(cache=True)
def output_gradient_kernel(q, next_q, batch, hyper, grad):
    """``output_gradient`` into ``grad`` (zeros); ``batch`` is a ``Batch`` as a tuple, ``hyper``
    ``LossWeights.array()``."""
    _, actions, rewards, _, demo = batch
    td_weight, margin_weight, margin, gamma, cross_entropy = hyper
    n, n_actions = q.shape
    for i in range(n):
        a = actions[i]
        if td_weight != 0.0:
            grad[i, a] += td_weight * (q[i, a] - (rewards[i] + gamma * next_q[i].max())) / n
        if margin_weight == 0.0 or not demo[i]:
            continue
        if cross_entropy != 0.0:
            top = q[i].max()
            p = np.exp(q[i] - top)
            p /= p.sum()
            p[a] -= 1.0
            for k in range(n_actions):
                grad[i, k] += margin_weight * p[k] / n
        else:
            best, best_value = 0, -np.inf
            for k in range(n_actions):
                value = q[i, k] + (0.0 if k == a else margin)
                if value > best_value:
                    best, best_value = k, value
            grad[i, best] += margin_weight / n
            grad[i, a] -= margin_weight / n


@numba.njit(cache=True)
def forward(states, layers):
    """(z, h, q) of the network ``layers`` (see ``QNetwork.layers``) on (N, D) states."""
    mean, inv_scale, w1, b1, w2, b2 = layers
    z = (states - mean) * inv_scale
    h = np.maximum(np.dot(z, w1) + b1, 0.0)
    return z, h, np.dot(h, w2) + b2


@numba.njit(cache=True)
def gradients_kernel(batch, layers, target_layers, hyper):
    """(dJ/dw1, dJ/db1, dJ/dw2, dJ/db2) of the DQfD loss on one batch (a ``Batch`` as a tuple), by
    backpropagation."""
    z, h, q = forward(batch[0], layers)
    if hyper[0] != 0.0:
        next_q = forward(batch[3], target_layers)[2]
    else:
        next_q = np.zeros_like(q)
    g = np.zeros_like(q)
    output_gradient_kernel(q, next_q, batch, hyper, g)
    gh = np.dot(g, layers[4].T) * (h > 0.0)
    return np.dot(z.T, gh), gh.sum(axis=0), np.dot(h.T, g), g.sum(axis=0)


@numba.njit(cache=True)
def adam(p, g, m, v, learning_rate, t):
    """Adam's step number ``t`` on flat parameters ``p`` with gradient ``g`` and moments ``m``, ``v``, in place."""
    b1, b2 = ADAM_BETAS
    step, inv_c2 = learning_rate / (1.0 - b1 ** t), 1.0 / (1.0 - b2 ** t)
    for i in range(p.shape[0]):
        mi = b1 * m[i] + (1.0 - b1) * g[i]
        vi = b2 * v[i] + (1.0 - b2) * g[i] * g[i]
        m[i] = mi
        v[i] = vi
        p[i] -= step * mi / (np.sqrt(vi * inv_c2) + ADAM_EPS)


@numba.njit(cache=True)
def train_kernel(batch, layers, target_layers, moments, hyper, learning_rate, t):
    """One Adam step of ``layers``' (w1, b1, w2, b2) on the DQfD loss; ``moments`` are their
    (first, second) moment arrays in that order."""
    first, second = moments
    grads = gradients_kernel(batch, layers, target_layers, hyper)
    gw1, gb1, gw2, gb2 = grads
    adam(layers[2].reshape(-1), gw1.reshape(-1), first[0].reshape(-1), second[0].reshape(-1), learning_rate, t)
    adam(layers[3], gb1, first[1], second[1], learning_rate, t)
    adam(layers[4].reshape(-1), gw2.reshape(-1), first[2].reshape(-1), second[2].reshape(-1), learning_rate, t)
    adam(layers[5], gb2, first[3], second[3], learning_rate, t)


@numba.njit(cache=True)
def choose_action(state, layers, u_mode, u_pick, rule):
    """The mixture rule's action on the network's Q(state, .); ``rule`` is (epsilon, beta, greedy_only as 0/1).
    One state: plain loops (contiguous inner loops over the hidden units) instead of BLAS calls."""
    mean, inv_scale, w1, b1, w2, b2 = layers
    h = b1.copy()
    for i in range(state.shape[0]):
        z = (state[i] - mean[i]) * inv_scale[i]
        for j in range(h.shape[0]):
            h[j] += z * w1[i, j]
    q = b2.copy()
    for j in range(h.shape[0]):
        if h[j] > 0.0:
            for a in range(q.shape[0]):
                q[a] += h[j] * w2[j, a]
    return select_action(q, u_mode, u_pick, rule[0], rule[1], rule[2] != 0.0)
