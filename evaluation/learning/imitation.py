"""A warm start for a learned drone: behaviour cloning of a planner before reinforcement
learning. On a floor plan the size of ``building``, PPO from a random network rarely finds the
survivor within the step limit, so its reward says little for a long time (measured: success
0.17-0.27 after 60,000 steps, where the sweep gets 0.45). Copying a planner's moves first puts
the network where the reward speaks, and PPO goes on from there on the environment's own
reward.

The teacher plays episodes of the training environment (seeds apart from the training and
evaluation ones); the network's policy learns its moves (cross-entropy over the masked moves)
and its value head the discounted returns of those episodes, so that the first PPO updates
start from a critic that agrees with the actor.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from evaluation.specification.training_config import teacher
from planners.drone_policy import EpisodeSetup
from planners.learned import BeliefFeatureEnv

#: the teacher's episodes take seeds TEACHER_SEED + the run's seed + k
TEACHER_SEED = 2_000_000


@dataclass(frozen=True)
class Demonstrations:
    """A teacher's moves on the training environment: per step, the features the drone saw,
    its move mask, the teacher's move and the discounted return from there."""

    features: np.ndarray
    masks: np.ndarray
    actions: np.ndarray
    returns: np.ndarray


def demonstrations(env: BeliefFeatureEnv, spec: str | Mapping[str, Any], episodes: int,
                   seed: int, gamma: float) -> Demonstrations:
    """``episodes`` episodes of ``env`` played by the teacher ``spec`` names (see
    :func:`teacher`), which assumes the environment's assumed models."""
    policy = teacher(spec)
    drone_env = env.env
    features, masks, actions, returns = [], [], [], []
    for k in range(episodes):
        observed, _ = env.reset(seed=TEACHER_SEED + seed + k)
        policy.reset(EpisodeSetup(env.scenario, tuple(env.assumed), drone_env.env.sensor,
                                  seed=drone_env.drone_seed, max_steps=env.limit))
        rewards = []
        done = False
        while not done:
            action = policy.act(env.last_observation)
            features.append(observed)
            masks.append(env.action_masks())
            actions.append(action)
            observed, reward, terminated, truncated, _ = env.step(action)
            rewards.append(reward)
            done = terminated or truncated
        to_go = 0.0
        episode_returns = []
        for reward in reversed(rewards):
            to_go = reward + gamma * to_go
            episode_returns.append(to_go)
        returns += reversed(episode_returns)
    return Demonstrations(np.asarray(features, dtype=np.float32), np.asarray(masks, bool),
                          np.asarray(actions, np.int64), np.asarray(returns, np.float32))


def clone(model: Any, data: Demonstrations, epochs: int, seed: int,
          batch_size: int = 256, learning_rate: float = 1e-3) -> dict[str, float]:
    """Fit a ``MaskablePPO`` model's policy to ``data``'s moves and its value head to the
    returns (Adam, minibatches in an order drawn from ``seed``); returns the final loss and
    how often the network's most probable move is the teacher's."""
    import torch

    policy = model.policy
    optimiser = torch.optim.Adam(policy.parameters(), lr=learning_rate)
    features = torch.as_tensor(data.features)
    masks = torch.as_tensor(data.masks)
    actions = torch.as_tensor(data.actions)
    returns = torch.as_tensor(data.returns)
    rng = np.random.default_rng(seed)
    n = len(actions)
    loss = torch.tensor(0.0)
    for _ in range(epochs):
        order = torch.as_tensor(rng.permutation(n))
        for start in range(0, n, batch_size):
            batch = order[start:start + batch_size]
            values, log_prob, _ = policy.evaluate_actions(features[batch], actions[batch],
                                                          action_masks=masks[batch])
            loss = -log_prob.mean() + 0.5 * torch.mean((values.flatten() - returns[batch]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    with torch.no_grad():
        distribution = policy.get_distribution(features, action_masks=masks)
        agree = (distribution.distribution.probs.argmax(dim=1) == actions).float().mean()
    return {"loss": float(loss.detach()), "agreement": float(agree), "steps": int(n)}
