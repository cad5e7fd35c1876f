"""Tabular Q-learning over m discrete states x 3 actions, the paper's update and selection rule.

Update (paper, section 3.1): Q(s, a) <- (1 - alpha) Q(s, a) + alpha (r + gamma max_a' Q(s', a')).
Selection (section 5): the greedy action with probability 1 - epsilon, otherwise a
softmax draw with P(a) proportional to exp(beta Q(s, a)). Greedy ties (Q starts
at 0 everywhere) are broken uniformly at random, so a fresh table does not always
turn left. Each selection consumes exactly two uniforms, u_mode and u_pick, so the
number of random draws per frame is fixed and a resumed run repeats them exactly.
Entropy (section 6, with the logarithm the printed formula lacks): H(s) = -sum P log2 P
of that softmax; its maximum is log2 3.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from sail_agent.core.actions import N_ACTIONS

MAX_ENTROPY_BITS = math.log2(N_ACTIONS)


@numba.njit(cache=True, inline="always")
def update_q(q, cell, action, reward, next_cell, alpha, gamma):
    """Q(cell, action) <- (1 - alpha) Q(cell, action) + alpha (reward + gamma max_a Q(next_cell, a)), in place."""
    row = q[next_cell]
    best_next = row[0]
    for a in range(1, row.shape[0]):
        if row[a] > best_next:
            best_next = row[a]
    q[cell, action] = (1.0 - alpha) * q[cell, action] + alpha * (reward + gamma * best_next)


@numba.njit(cache=True, inline="always")
def select_action(row, u_mode, u_pick, epsilon, beta, greedy_only):
    """The mixture rule's action for one Q row, from the two uniforms u_mode and u_pick."""
    n = row.shape[0]
    best = row[0]
    for a in range(1, n):
        if row[a] > best:
            best = row[a]
    if greedy_only or u_mode >= epsilon:
        n_ties = 0
        for a in range(n):
            if row[a] == best:
                n_ties += 1
        k = min(int(u_pick * n_ties), n_ties - 1)
        for a in range(n):
            if row[a] == best:
                if k == 0:
                    return a
                k -= 1
        return n - 1  # not reached
    total = 0.0
    for a in range(n):
        total += math.exp(beta * (row[a] - best))  # shifted by the max: no overflow
    threshold = u_pick * total
    cumulative = 0.0
    for a in range(n - 1):
        cumulative += math.exp(beta * (row[a] - best))
        if threshold < cumulative:
            return a
    return n - 1


def softmax(q_rows: np.ndarray, beta: float) -> np.ndarray:
    """P(a|s) proportional to exp(beta Q(s, a)), row-wise, stable (the max is subtracted)."""
    z = beta * np.asarray(q_rows, dtype=np.float64)
    z = z - z.max(axis=-1, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=-1, keepdims=True)


def entropy_bits(q_rows: np.ndarray, beta: float) -> np.ndarray:
    """Action-selection entropy H(s) = -sum P log2 P of the softmax, per row; in [0, log2 3]."""
    p = softmax(q_rows, beta)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0.0, p * np.log2(p), 0.0)
    return -terms.sum(axis=-1)


class QLearner:
    """One zero-initialised Q-table (m, 3) and the parameters of the paper's update and mixture selection."""

    def __init__(self, m: int, alpha: float, gamma: float, epsilon: float, beta: float,
                 q: np.ndarray | None = None):
        self.alpha = float(alpha)
        self.gamma = float(gamma)
        self.epsilon = float(epsilon)
        self.beta = float(beta)
        if q is None:
            self.q = np.zeros((m, N_ACTIONS), dtype=np.float64)
        else:
            q = np.array(q, dtype=np.float64, order="C", copy=True)
            if q.shape != (m, N_ACTIONS):
                raise ValueError(f"Q-table shape {q.shape} does not match ({m}, {N_ACTIONS})")
            self.q = q

    def entropy(self) -> np.ndarray:
        """H(s) in bits for every state."""
        return entropy_bits(self.q, self.beta)
