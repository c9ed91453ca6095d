"""The standard POMCP particle belief (Silver & Veness 2010), the baseline for ``cF``/``aF``.

Particles are full states (target, and each responder's state code). An update moves every
particle with the assumed models, weights it by the drone's observation and resamples
(systematic). When no particle explains the observation, the set is reinvigorated by local
repair instead of being lost: targets the observation rules out are redrawn among those still
possible, responders seen where no particle put them are placed there, and the others keep
their predicted moves.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from planners.beliefs import kernels
from planners.beliefs.base import Belief, BeliefState, FilterModel, entropy


class ParticleBelief(Belief):
    """``particles``. Parameters: ``n_particles`` (1000) and ``seed`` (or ``rng``, a
    ``numpy.random.Generator``) for the filter's own draws."""

    name = "particles"

    def __init__(self, fm: FilterModel, n_particles: int = 1000, seed: int = 0,
                 rng: np.random.Generator | None = None) -> None:
        if isinstance(n_particles, bool) or not isinstance(n_particles, int) or n_particles < 1:
            raise ValueError(f"n_particles must be a positive integer, got {n_particles!r}")
        super().__init__(fm)
        self.rng = rng if rng is not None else np.random.default_rng(seed)
        self.n_particles = n_particles
        self.likelihood = np.ones(fm.n_targets)
        self.targets = self.rng.choice(fm.n_targets, size=n_particles, p=fm.prior)
        self.codes = np.zeros((n_particles, fm.n_responders), dtype=np.int64)
        for r in range(fm.n_responders):
            segments = fm.initial_segments(r)
            for k in range(fm.n_targets):
                chosen = np.flatnonzero(self.targets == k)
                if chosen.size:
                    keys = np.array(sorted(segments[k]))
                    p = np.array([segments[k][c] for c in keys])
                    self.codes[chosen, r] = self.rng.choice(keys, size=chosen.size, p=p / p.sum())
        self.reinvigorations = 0

    def observe_start(self, observation: Any) -> ParticleBelief:
        obs = self._parse_start(observation)
        fm = self.fm
        target_lik = fm.target_likelihood(obs.drone, obs.target, obs.fleet)
        weights = target_lik[self.targets]
        for r in range(fm.n_responders):
            likelihood = self._start_likelihoods(obs, self.codes[:, r] % fm.n_nodes, r)
            if likelihood is not None:
                weights = weights * likelihood
        total = weights.sum()
        self.observation_probability = float(total / len(weights))
        if np.all(weights == 1.0):
            return self  # nothing in range: nothing learnt (and no draw spent)
        self.likelihood = self.likelihood * target_lik
        if total > 0:
            picks = self._systematic(weights / total)
            self.targets, self.codes = self.targets[picks], self.codes[picks]
        else:
            self._reinvigorate(self.codes, np.array(obs.responders, dtype=np.int64),
                               target_lik)
        return self

    def update(self, action: int, observation: Any) -> ParticleBelief:
        obs = self._parse(action, observation)
        fm = self.fm
        detect = fm.detection_at(obs.drone, obs.fleet)
        seen = np.array(obs.responders, dtype=np.int64)
        uniforms = self.rng.random(self.codes.shape)
        codes, weights = kernels.sample_particles(self.codes, uniforms, fm.model.steps, seen,
                                                  detect)
        target_lik = fm.target_likelihood(obs.drone, obs.target, obs.fleet)
        self.likelihood = self.likelihood * target_lik
        weights = weights * target_lik[self.targets]
        self.drone = obs.drone
        self.steps += 1
        total = weights.sum()
        self.observation_probability = float(total / len(weights))
        if total > 0:
            picks = self._systematic(weights / total)
            self.targets, self.codes = self.targets[picks], codes[picks]
        else:
            self._reinvigorate(codes, seen, target_lik)
        return self

    def _systematic(self, p: np.ndarray) -> np.ndarray:
        n = self.n_particles
        positions = (self.rng.random() + np.arange(n)) / n
        return np.minimum(np.searchsorted(np.cumsum(p), positions, side="right"), n - 1)

    def _reinvigorate(self, codes: np.ndarray, seen: np.ndarray, target_lik: np.ndarray) -> None:
        fm = self.fm
        self.reinvigorations += 1
        possible = self.likelihood > 0
        if not possible.any():
            possible = target_lik > 0
        prior = np.where(possible, fm.prior, 0.0)
        prior = prior / prior.sum() if prior.sum() > 0 else np.full(fm.n_targets, 1 / fm.n_targets)
        targets = self.targets.copy()
        ruled_out = ~possible[targets]
        targets[ruled_out] = self.rng.choice(fm.n_targets, size=int(ruled_out.sum()), p=prior)
        codes = codes.copy()
        for r, node in enumerate(seen):
            if node < 0:
                continue
            for p in range(self.n_particles):
                b, _, _ = fm.decode(r, codes[p, r])
                b = int(targets[p]) if fm.true_belief else b
                modes = fm.models[r].modes_found_at(fm.scenario, fm.tables.nodes[node],
                                                    fm.scenario.targets[b])
                mode = max(modes, key=modes.get)
                codes[p, r] = fm.code(r, b, mode, int(node))
        if fm.true_belief:  # responders believe in the particle's target
            for r in range(fm.n_responders):
                for p in np.flatnonzero(ruled_out):
                    b, m, i = fm.decode(r, codes[p, r])
                    m = min(m, fm.compiled[r].n_modes - 1)
                    codes[p, r] = fm.code(r, int(targets[p]), m, i)
        self.targets, self.codes = targets, codes

    # -- questions ---------------------------------------------------------------------------
    def target_weights(self) -> np.ndarray:
        return np.bincount(self.targets, minlength=self.fm.n_targets) / self.n_particles

    def responder_weights(self, r: int) -> np.ndarray:
        return np.bincount(self.codes[:, r] % self.fm.n_nodes,
                           minlength=self.fm.n_nodes) / self.n_particles

    def mode_weights(self, r: int) -> np.ndarray:
        n_modes = self.fm.compiled[r].n_modes
        return np.bincount((self.codes[:, r] // self.fm.n_nodes) % n_modes,
                           minlength=n_modes) / self.n_particles

    def entropy(self, kind: str = "gH") -> float:
        self._check_kind(kind)
        if kind == "gH":
            return entropy(self.target_weights())
        states = np.column_stack([self.targets, self.codes])
        _, counts = np.unique(states, axis=0, return_counts=True)
        return entropy(counts / self.n_particles)

    def sample(self, rng: np.random.Generator) -> BeliefState:
        p = int(rng.integers(self.n_particles))
        decoded = [self.fm.decode(r, c) for r, c in enumerate(self.codes[p])]
        return BeliefState(int(self.targets[p]), tuple(d[2] for d in decoded),
                           tuple(d[1] for d in decoded), tuple(d[0] for d in decoded))

    def sample_batch(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        picks = rng.integers(self.n_particles, size=n)
        return self.targets[picks].astype(np.int64), self.codes[picks].copy()

    def copy(self) -> ParticleBelief:
        clone = object.__new__(type(self))
        clone.__dict__.update(self.__dict__)
        return clone
