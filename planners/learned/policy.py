"""``learned``: a drone policy trained by reinforcement learning (``airsar train``), playing
from the features of its own belief as it saw them in training."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from planners.beliefs.base import Belief, DroneObservation
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.learned.features import BeliefFeatures
from planners.learned.model import ModelFolder, episode_signature, mismatch
from planners.policy_config import PolicyConfig, command_option


@dataclass(frozen=True)
class LearnedConfig(PolicyConfig):
    """The learned drone's parameters.

    Attributes:
        path: the trained drone's folder (``airsar train --out``); None: the drone shipped
            for the episode's preset.
        deterministic: play the network's most probable move (else draw one with the
            episode's seed).
        trained: marks the drone an experiment trained for the configuration it plays (its
            folder is then ``path``).
    """

    path: str | None = field(default=None, metadata=command_option(
        "For --policy learned: the trained drone's folder (airsar train --out; default: the "
        "model shipped for the preset).", flag="--model", folder=True))
    deterministic: bool = True
    trained: bool = False

    trainable: ClassVar[bool] = True

    @property
    def shares_label(self) -> bool:
        return self.trained

    def label(self, name: str, given: Mapping[str, Any], varying: Sequence[str] = ()) -> str:
        """A drone an experiment trained is labelled without its folder: ``learned
        (trained)``."""
        if not self.trained:
            return super().label(name, given, varying)
        rest = {k: v for k, v in given.items() if k not in ("path", "trained")}
        return super().label(f"{name} (trained)", rest, varying)

    def __post_init__(self) -> None:
        if self.path is not None and not isinstance(self.path, str):
            raise ValueError(f"learned path={self.path!r}: must be a folder path (a string)")
        if not isinstance(self.trained, bool) or (self.trained and self.path is None):
            raise ValueError(f"learned trained={self.trained!r}: true only with the path of "
                             "the drone an experiment trained")
        if not isinstance(self.deterministic, bool):
            raise ValueError(f"learned deterministic={self.deterministic!r}: must be true or "
                             "false")


class LearnedDrone(DronePolicy):
    """``LearnedDrone(path=None, deterministic=True)`` (:class:`LearnedConfig`): the trained drone
    in folder ``path`` (``airsar train --out``), or the one shipped for the episode's
    preset when ``path`` is None. It keeps the filter it was trained with (the responder
    models it assumed then, whatever the episode says) and plays its network's most
    probable move, or, with ``deterministic=False``, a move drawn from the network's
    distribution with the episode's seed. A model trained for another scenario, team,
    sensor or feature set is refused. ``trained`` marks the drone an experiment trained for
    the configuration it plays (``{name: learned, trained: true}`` in an experiment file;
    ``path`` is then its folder): reports give every such drone one label, so a drone
    trained on one model is compared with the one trained on another."""

    name = "learned"
    Config = LearnedConfig

    def __init__(self, *args: Any, **params: Any) -> None:
        super().__init__(*args, **params)
        path = self.config.path
        self.folder: ModelFolder | None = ModelFolder.open(path) if path is not None else None
        self._networks: dict[str, Any] = {}
        self._folder_now: ModelFolder | None = None
        self._rng = np.random.default_rng(0)

    def _adjust(self, setup: EpisodeSetup) -> EpisodeSetup:
        folder = self.folder or ModelFolder.shipped(setup.scenario.name)
        config = folder.config
        wanted = episode_signature(setup.scenario, len(setup.assumed_models), setup.sensor,
                                   config["features"])
        why = mismatch(config["trained_for"], wanted)
        if why is not None:
            raise ValueError(f"learned drone {folder.path}: {why}")
        self._folder_now = folder
        return dataclasses.replace(setup, assumed_models=tuple(config["assumed"]))

    def _make_belief(self, setup: EpisodeSetup) -> Belief:
        return setup.make_belief(self._folder_now.config.get("belief", "cF"))

    def _start(self, setup: EpisodeSetup) -> None:
        folder = self._folder_now
        key = str(folder.path)
        if key not in self._networks:
            network = folder.load()
            self._networks[key] = (network, MoveNetwork.of(network))
        self._network, self._moves = self._networks[key]
        self._features = BeliefFeatures(setup.scenario, len(setup.assumed_models),
                                        folder.config["features"], setup.limit,
                                        folder.config.get("failure_penalty"))
        self._rng = np.random.default_rng(setup.seed)

    def _shared(self) -> tuple:
        return (self.folder, self._folder_now, self._networks, self._network, self._moves,
                self._features)

    def _choose(self, obs: DroneObservation) -> int:
        features = self._features(self.belief, self.step, obs.responders)
        mask = self.setup.scenario.tables.action_mask[obs.drone].astype(bool)
        probs = self._moves.probabilities(features, mask) if self._moves is not None \
            else action_probabilities(self._network, features, mask)
        if self.config.deterministic:
            action = int(np.argmax(probs))
        else:
            action = int(self._rng.choice(len(probs), p=probs))
        self.info = {"p_action": round(float(probs[action]), 3)}
        return action


class MoveNetwork:
    """The policy network's move layers as numpy arrays: a decision's forward pass without
    torch's per-call overhead (0.44 ms a call on ``building``, against microseconds here).
    Built only for the multilayer perceptron ``airsar train`` writes (linear layers with tanh
    or ReLU between them); any other network plays through torch."""

    _ACTIVATIONS: ClassVar[dict[str, Any]] = {"Tanh": np.tanh,
                                              "ReLU": lambda x: np.maximum(x, 0.0)}

    def __init__(self, layers: list[tuple[np.ndarray, np.ndarray, Any]]) -> None:
        self.layers = layers

    @classmethod
    def of(cls, network: Any) -> MoveNetwork | None:
        """The numpy copy of ``network``'s policy, or None where it is not such a network."""
        policy = network.policy
        if type(policy.features_extractor).__name__ != "FlattenExtractor":
            return None
        modules = [*policy.mlp_extractor.policy_net, policy.action_net]
        layers: list[tuple[np.ndarray, np.ndarray, Any]] = []
        for module in modules:
            kind = type(module).__name__
            if kind == "Linear":
                layers.append((module.weight.detach().numpy().astype(np.float64).T,
                               module.bias.detach().numpy().astype(np.float64), None))
            elif kind in cls._ACTIVATIONS and layers and layers[-1][2] is None:
                weight, bias, _ = layers[-1]
                layers[-1] = (weight, bias, cls._ACTIVATIONS[kind])
            else:
                return None
        return cls(layers)

    def probabilities(self, features: np.ndarray, mask: np.ndarray) -> np.ndarray:
        """The masked move distribution for one feature vector."""
        x = features.astype(np.float64)
        for weight, bias, activation in self.layers:
            x = x @ weight + bias
            if activation is not None:
                x = activation(x)
        logits = np.where(mask, x, -np.inf)
        probs = np.exp(logits - logits[mask].max())
        return probs / probs.sum()


def action_probabilities(network: Any, features: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The masked policy network's move probabilities for one feature vector."""
    import torch

    policy = network.policy
    with torch.no_grad():
        tensor = torch.as_tensor(features[None, :], dtype=torch.float32)
        distribution = policy.get_distribution(tensor, action_masks=mask[None, :])
        probs = distribution.distribution.probs[0].numpy().astype(np.float64)
    probs[~mask] = 0.0
    return probs / probs.sum()
