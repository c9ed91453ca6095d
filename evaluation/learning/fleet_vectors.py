"""The fleet's training environments as one Stable-Baselines3 vector environment: SuperSuit
turns each :class:`~planners.fleet.fleet_env.FleetFeatureEnv` (a PettingZoo parallel
environment of the drones) into a vector of its drones and stacks ``n_envs`` of them, so one
network learns from every drone (parameter sharing). What SuperSuit's adapter leaves out,
this one adds: the seed Stable-Baselines3 sets, and the action masks ``MaskablePPO`` asks
for, read from each drone's info."""

from __future__ import annotations

from typing import Any

import numpy as np

from evaluation.specification.training_config import TrainConfig


def fleet_vec_env(config: TrainConfig) -> Any:
    """``config.n_envs`` fleet environments, every drone of each one slot of the vector."""
    from supersuit.vector import ConcatVecEnv, MarkovVectorEnv
    from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

    class FleetVecEnv(SB3VecEnvWrapper):
        def __init__(self, venv: Any) -> None:
            super().__init__(venv)
            self._seed: int | None = None
            self._masks: list[np.ndarray] = []

        def seed(self, seed: int | None = None) -> list[int | None]:
            self._seed = seed  # (the next reset's; ConcatVecEnv seeds its envs seed + i)
            return [seed] * self.num_envs

        def reset(self, seed: int | None = None, options: dict | None = None) -> np.ndarray:
            if seed is not None:
                self._seed = seed
            observations, self.reset_infos = self.venv.reset(seed=self._seed, options=options)
            self._seed = None
            self._masks = [info["action_mask"] for info in self.reset_infos]
            return observations

        def step_wait(self) -> tuple:
            observations, rewards, dones, infos = super().step_wait()
            self._masks = [info["action_mask"] for info in infos]
            return observations, rewards, dones, infos

        def env_method(self, method_name: str, *args: Any, indices: Any = None,
                       **kwargs: Any) -> list[Any]:
            if method_name != "action_masks":
                raise AttributeError(f"the fleet's vector environment has no {method_name}")
            return [mask.astype(bool) for mask in self._masks]

        def has_attr(self, attr_name: str) -> bool:
            return attr_name == "action_masks"

    return FleetVecEnv(ConcatVecEnv([lambda: MarkovVectorEnv(config.make_fleet_env())
                                     for _ in range(config.n_envs)]))
