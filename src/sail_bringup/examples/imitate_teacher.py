"""Imitation of the scripted teacher on SailBoat-v0: behaviour cloning, then DAgger, with a k-nearest-neighbour policy.

The environment gives the teacher's action for every observation (``teacher_actions=True``). The script
records ``--steps`` frames of the teacher sailing (behaviour cloning), then ``--dagger-rounds`` rounds
of ``--dagger-steps`` frames sailed by the clone itself, each labelled with the teacher's action
(DAgger), and after each stage sails ``--episodes`` evaluation episodes from seeded jittered starts.
The policy is the majority action of the k nearest recorded states (standardised). It prints, per
policy (the teacher, a uniformly random one, the clone after each stage): mean reward per episode,
rounds completed, boundary contacts (each ends an episode) and mean episode length.

    .venv/bin/python src/sail_bringup/examples/imitate_teacher.py --steps 4000
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import sail_bringup.envs as sail_envs

EVAL_SEED = 10_000  # evaluation episodes use seeds from here, the recordings seeds below


class NearestNeighbours:
    """The majority action of the k recorded states nearest to an observation (each value standardised)."""

    def __init__(self, states: np.ndarray, actions: np.ndarray, k: int):
        self.mean, self.scale = states.mean(axis=0), states.std(axis=0) + 1e-6
        self.points = ((states - self.mean) / self.scale).astype(np.float32)  # float32: a much faster matvec
        self.sq_norms = (self.points**2).sum(axis=1)
        self.actions, self.k = actions, min(k, len(actions))

    def __call__(self, observation: np.ndarray) -> int:
        q = ((observation - self.mean) / self.scale).astype(np.float32)
        distances = self.sq_norms - 2.0 * self.points @ q  # |p - q|^2 - |q|^2: the same order
        nearest = np.argpartition(distances, self.k - 1)[: self.k]
        return int(np.bincount(self.actions[nearest], minlength=3).argmax())


def record(env, policy, n_steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``n_steps`` frames sailed by ``policy`` (None: the teacher), each state with the teacher's action."""
    states, actions = [], []
    obs, info = env.reset(seed=seed)
    for _ in range(n_steps):
        states.append(obs)
        actions.append(info["teacher_action"])
        obs, _, terminated, truncated, info = env.step(info["teacher_action"] if policy is None else policy(obs))
        if terminated or truncated:
            obs, info = env.reset()
    return np.array(states, dtype=np.float64), np.array(actions, dtype=np.int64)


def evaluate(env, policy, n_episodes: int, rng: np.random.Generator) -> dict:
    """Mean reward, rounds, contacts and length over ``n_episodes`` episodes from seeds EVAL_SEED, ..."""
    rewards, rounds, contacts, lengths = [], 0, 0, []
    for episode in range(n_episodes):
        obs, info = env.reset(seed=EVAL_SEED + episode)
        total, n, done = 0.0, 0, False
        while not done:
            if policy == "teacher":
                action = info["teacher_action"]
            else:
                action = int(rng.integers(3)) if policy == "random" else policy(obs)
            obs, reward, terminated, truncated, info = env.step(action)
            total, n, done = total + reward, n + 1, terminated or truncated
        rewards.append(total)
        rounds += info["rounds_completed"]
        contacts += "boundary_contact" in info["events"]
        lengths.append(n)
    return {"mean_reward": float(np.mean(rewards)), "rounds": rounds, "contacts": contacts,
            "mean_length": float(np.mean(lengths)), "episodes": n_episodes}


def report(name: str, figures: dict) -> None:
    print(f"{name:<22} mean reward {figures['mean_reward']:>9.1f}   rounds {figures['rounds']}/{figures['episodes']}"
          f"   contacts {figures['contacts']}   mean length {figures['mean_length']:.0f} frames")


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4000, help="frames of the teacher recorded (behaviour cloning)")
    parser.add_argument("--dagger-rounds", type=int, default=2, help="rounds of DAgger after behaviour cloning")
    parser.add_argument("--dagger-steps", type=int, default=2000, help="frames the clone sails per DAgger round")
    parser.add_argument("--episodes", type=int, default=5, help="evaluation episodes per policy")
    parser.add_argument("--max-episode-steps", type=int, default=sail_envs.MAX_EPISODE_STEPS)
    parser.add_argument("--k", type=int, default=5, help="neighbours that vote")
    args = parser.parse_args(argv)
    env = gym.make(sail_envs.ENV_ID, start_jitter=sail_envs.StartJitter(), teacher_actions=True,
                   max_episode_steps=args.max_episode_steps)
    rng = np.random.default_rng(0)
    results = {name: evaluate(env, name, args.episodes, rng) for name in ("teacher", "random")}
    states, actions = record(env, None, args.steps, seed=0)
    print(f"recorded {len(actions)} teacher frames (left/straight/right {np.bincount(actions, minlength=3)})")
    clone = NearestNeighbours(states, actions, args.k)
    results["clone (BC)"] = evaluate(env, clone, args.episodes, rng)
    for r in range(args.dagger_rounds):
        more_states, more_actions = record(env, clone, args.dagger_steps, seed=1 + r)
        states, actions = np.vstack([states, more_states]), np.concatenate([actions, more_actions])
        clone = NearestNeighbours(states, actions, args.k)
        results[f"clone (DAgger {r + 1})"] = evaluate(env, clone, args.episodes, rng)
    for name, figures in results.items():
        report(name, figures)
    env.close()
    return results


if __name__ == "__main__":
    main()
