"""``cF``, the complete discrete Bayes filter, and ``aF``, its truncation to the N_s most
probable states (the paper's "State estimation and reconstruction").

Given the target, responders move independently and the drone's observation says which
responder it sees, so the exact belief factors into a weight per target and, per target, one
distribution per responder: exact, and linear in the number of responders. Each factor is a
sparse list of responder states, so beliefs cached in a search tree stay small.

When the assumed model calls an observation impossible, the belief is rebuilt instead of
lost: responders seen where no state put them are placed there and the targets reweighted by
goal recognition (case II), responders not seen are re-simulated from their last sighting
toward every target still possible (case I). ``cF`` weights by the cost-based recogniser,
``aF`` by the paper's efficiency ratio.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from typing import Any

import numpy as np

from planners.beliefs import kernels
from planners.beliefs.base import Belief, BeliefState, DroneObservation, FilterModel, entropy
from planners.beliefs.goal_recognition import CostGoalRecognizer, efficiency_ratio, mixture_weight

Score = Callable[[int, int, int], float]


class Segments:
    """One responder's factor: for each target ``k``, states ``codes[offsets[k]:offsets[k+1]]``
    with conditional probabilities ``probs`` (summing to 1 where the target is possible)."""

    __slots__ = ("codes", "offsets", "probs")

    def __init__(self, offsets: np.ndarray, codes: np.ndarray, probs: np.ndarray) -> None:
        self.offsets, self.codes, self.probs = offsets, codes, probs

    @classmethod
    def from_dicts(cls, segments: list[dict[int, float]]) -> Segments:
        offsets = np.zeros(len(segments) + 1, dtype=np.int64)
        codes_parts, probs_parts = [], []
        for k, seg in enumerate(segments):
            keys = np.array(sorted(seg), dtype=np.int64)
            vals = np.array([seg[c] for c in keys], dtype=np.float64)
            total = vals.sum()
            if total > 0:
                keep = vals > 0
                keys, vals = keys[keep], vals[keep] / total
            else:
                keys, vals = keys[:0], vals[:0]
            codes_parts.append(keys)
            probs_parts.append(vals)
            offsets[k + 1] = offsets[k] + len(keys)
        return cls(offsets, np.concatenate(codes_parts), np.concatenate(probs_parts))

    def weighted(self, likelihood: np.ndarray) -> tuple[Segments, np.ndarray]:
        """The factor conditioned on an observation of ``likelihood`` per state, and each
        target's probability of that observation (a target it rules out keeps no state)."""
        counts = np.diff(self.offsets)
        owner = np.repeat(np.arange(len(counts)), counts)
        mass = self.probs * likelihood
        z = np.bincount(owner, weights=mass, minlength=len(counts))
        keep = mass > 0
        offsets = np.zeros_like(self.offsets)
        offsets[1:] = np.cumsum(np.bincount(owner[keep], minlength=len(counts)))
        return Segments(offsets, self.codes[keep], mass[keep] / z[owner[keep]]), z

    def segment(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self.offsets[k], self.offsets[k + 1]
        return self.codes[lo:hi], self.probs[lo:hi]

    def as_dicts(self) -> list[dict[int, float]]:
        return [dict(zip(*(a.tolist() for a in self.segment(k)), strict=True))
                for k in range(len(self.offsets) - 1)]

    def nbytes(self) -> int:
        return self.offsets.nbytes + self.codes.nbytes + self.probs.nbytes


class CompleteFilter(Belief):
    """``cF``: the exact belief. Parameters: ``recognizer_beta`` (rationality of the cost-based
    recogniser that reweights targets when the model calls an observation impossible; 1)."""

    name = "cF"

    def __init__(self, fm: FilterModel, recognizer_beta: float = 1.0) -> None:
        super().__init__(fm)
        self.recognizer = CostGoalRecognizer(fm.scenario, recognizer_beta)
        self.w = fm.prior.copy()
        self.likelihood = np.ones(fm.n_targets)  # cumulative P(target observations | k)
        self.factors = [Segments.from_dicts(fm.initial_segments(r))
                        for r in range(fm.n_responders)]
        #: each step's nodes of the drones whose sightings this belief reads (its own first)
        self.drone_path: tuple[tuple[int, ...], ...] = ((self.drone,),)
        self.sightings: list[tuple[tuple[int, int], ...]] = [() for _ in range(fm.n_responders)]
        self.snapshots: list[tuple[np.ndarray, np.ndarray] | None] = \
            [None] * fm.n_responders  # (w, likelihood) at each responder's last sighting
        self.rebuilds = 0
        self._entropy: dict[str, float] = {}

    # -- updating ----------------------------------------------------------------------------
    def update(self, action: int, observation: Any) -> CompleteFilter:
        obs = self._parse(action, observation)
        detect = self.fm.detection_at(obs.drone, obs.fleet)
        factors = [self._predict_observe(r, seen, detect)
                   for r, seen in enumerate(obs.responders)]
        return self._absorb(obs, [f for f, _ in factors], [z for _, z in factors])

    def observe_start(self, observation: Any) -> CompleteFilter:
        obs = self._parse_start(observation)
        factors, z = [], []
        for r, factor in enumerate(self.factors):
            likelihood = self._start_likelihoods(obs, factor.codes % self.fm.n_nodes, r)
            if likelihood is None:
                factors.append(factor)
                z.append(np.ones(self.fm.n_targets))
            else:
                observed, z_r = factor.weighted(likelihood)
                factors.append(observed)
                z.append(z_r)
        if all(f is g for f, g in zip(factors, self.factors, strict=True)) and \
                np.all(self.fm.target_likelihood(obs.drone, obs.target, obs.fleet) == 1.0):
            self.observation_probability = 1.0  # nothing in range: nothing learnt
            return self
        return self._absorb(obs, factors, z, moved=False)

    def outcomes(self, action: int) -> list[tuple[DroneObservation, float, Belief]]:
        # The factors are independent given the target: each responder's factor is updated
        # once per thing the drone may see of it, and the team's outcomes combine those.
        fm = self.fm
        drone, views, targets = self.views(action)
        detect = fm.detection_at(drone)
        per_responder = [{seen: self._predict_observe(r, seen, detect) for seen in views}
                         for r in range(fm.n_responders)]
        out = []
        for target in targets:
            target_lik = fm.target_likelihood(drone, target)
            for seen in itertools.product(views, repeat=fm.n_responders):
                z = [per_responder[r][s][1] for r, s in enumerate(seen)]
                total = (self.w * target_lik * np.prod(z, axis=0)).sum()
                if not (total > 0 and np.isfinite(total)):
                    continue  # impossible: no outcome (an update would rebuild)
                obs = DroneObservation(drone, tuple(seen), target)
                after = self.copy()._absorb(obs, [per_responder[r][s][0]
                                                  for r, s in enumerate(seen)], z)
                out.append((obs, after.observation_probability, after))
        return out

    def outcome_weights(self, action: int, max_outcomes: int
                        ) -> tuple[int, list[tuple[int, float, np.ndarray]], float]:
        """What :meth:`outcomes` gives, for what needs only the beliefs' target weights (a
        lookahead's last move): where ``action`` takes the drone, and per outcome what it saw
        of the target (-1: nothing), its probability and the target weights after it. Each
        responder's factor is predicted once and its likelihood of every view read off the
        prediction, so a camera's hundreds of views cost one pass each.

        While the outcomes number at most ``max_outcomes`` they are every combination of
        what the drone sees of each responder; beyond, those of one responder seen alone
        are, and those of two or more seen at once are one outcome of their summed weights:
        a tour of their mixture costs at least the mixture of their tours, so a leaf valued
        by its best tour is valued from above. The last value returned is that outcome's
        probability (0: none merged)."""
        fm = self.fm
        drone, views, targets = self.views(action)
        detect = fm.detection_at(drone)
        position = np.zeros(fm.n_nodes, dtype=np.int64)  # view v + 1 of a node (0: out)
        position[np.array(views[1:], dtype=np.int64)] = np.arange(1, len(views))
        zs = []  # per responder: z[v, k], P(view v | target k), view 0 unseen
        for r, factor in enumerate(self.factors):
            off, codes, probs, _ = kernels.predict_observe(
                factor.offsets, factor.codes, factor.probs, self.w > 0, fm.model.steps, r, -1,
                np.zeros(fm.n_nodes), fm.scratch[r])
            nodes = codes % fm.n_nodes
            owner = np.repeat(np.arange(fm.n_targets), np.diff(off))
            z = np.zeros((len(views), fm.n_targets))
            z[0] = np.bincount(owner, probs * (1.0 - detect[nodes]), minlength=fm.n_targets)
            seen = position[nodes] > 0
            np.add.at(z, (position[nodes[seen]], owner[seen]), probs[seen] * detect[nodes[seen]])
            zs.append(z)
        n_views, n_resp = len(views), fm.n_responders
        if n_views ** n_resp <= max_outcomes:
            combos = [np.prod([zs[r][v] for r, v in enumerate(seen)], axis=0)
                      for seen in itertools.product(range(n_views), repeat=n_resp)]
            merged = None
        else:
            nobody = np.prod([z[0] for z in zs], axis=0)
            combos = [nobody]
            alone = np.zeros(fm.n_targets)
            for r, z in enumerate(zs):
                others = np.prod([q[0] for i, q in enumerate(zs) if i != r], axis=0)
                combos += [z[v] * others for v in range(1, n_views)]
                alone += z[1:].sum(axis=0) * others
            everything = np.prod([z.sum(axis=0) for z in zs], axis=0)
            merged = np.maximum(0.0, everything - nobody - alone)
        out, merged_prob = [], 0.0
        for target in targets:
            target_lik = fm.target_likelihood(drone, target)
            for i, likelihood in enumerate([*combos, *([] if merged is None else [merged])]):
                weights = self.w * target_lik * likelihood
                total = weights.sum()
                if not (total > 0 and np.isfinite(total)):
                    continue
                out.append((target, float(total), weights / total))
                if i == len(combos):
                    merged_prob += float(total)
        return drone, out, merged_prob

    def _predict_observe(self, r: int, seen: int, detect: np.ndarray
                         ) -> tuple[Segments, np.ndarray]:
        """Responder ``r``'s factor one step on, weighted by being seen at ``seen`` (-1:
        not seen), and each target's likelihood of that."""
        fm = self.fm
        factor = self.factors[r]
        off, codes, probs, z = kernels.predict_observe(
            factor.offsets, factor.codes, factor.probs, self.w > 0, fm.model.steps, r, seen,
            detect, fm.scratch[r])
        return Segments(off, codes, probs), z

    def _absorb(self, obs: DroneObservation, predicted: list[Segments],
                z: list[np.ndarray], moved: bool = True) -> CompleteFilter:
        """The update's second half: the responders' predicted factors and likelihoods, and
        the target's, make the new belief (rebuilt when the observation is impossible).
        ``moved`` False: the start observation, before any move."""
        target_lik = self.fm.target_likelihood(obs.drone, obs.target, obs.fleet)
        self.likelihood = self.likelihood * target_lik
        new_w = self.w * target_lik * np.prod(z, axis=0)
        if moved:
            self.drone = obs.drone
            self.drone_path = (*self.drone_path, (obs.drone, *obs.fleet))
            self.steps += 1
        total = new_w.sum()
        if total > 0 and np.isfinite(total):
            self.observation_probability = float(total)
            self.w = new_w / total
            self.factors = predicted
        else:
            self.observation_probability = 0.0
            self._rebuild(obs.responders, predicted, z)
        for r, seen in enumerate(obs.responders):
            if seen >= 0:
                self.sightings[r] = (*self.sightings[r], (self.steps, seen))
                self.snapshots[r] = (self.w.copy(), self.likelihood.copy())
        self._entropy = {}
        self._after_update()
        return self

    def _after_update(self) -> None:
        """Hook for ``aF``: truncation after each update."""

    def _score(self) -> Score:
        """Case II weight of a goal for a responder last at ``previous``, seen at ``seen``."""
        tb = self.fm.tables

        def score(previous: int, seen: int, goal: int) -> float:
            path = [previous, seen]
            return float(self.recognizer.likelihoods(path)[tb.candidate_of(goal)])
        return score

    def _rebuild(self, seen: tuple[int, ...], predicted: list[Segments],
                 z: list[np.ndarray]) -> None:
        """The observation has zero probability under the assumed model: rebuild."""
        fm = self.fm
        self.rebuilds += 1
        possible = self.likelihood > 0
        if not possible.any():
            possible = np.ones(fm.n_targets, dtype=bool)
        # base weights p_g(t_o): at the most recent sighting of any responder, or the prior
        latest = max((r for r in range(fm.n_responders) if self.snapshots[r] is not None),
                     key=lambda r: self.sightings[r][-1][0], default=None)
        if latest is None:
            base = fm.prior * self.likelihood
        else:
            w_then, lik_then = self.snapshots[latest]
            with np.errstate(divide="ignore", invalid="ignore"):
                base = w_then * np.where(lik_then > 0, self.likelihood / lik_then, 0.0)
        base = np.where(possible, base, 0.0)
        if base.sum() <= 0:
            base = possible.astype(float)
        weights = base.copy()
        score = self._score()
        factors = []
        for r in range(fm.n_responders):
            previous = self._previous_positions(r)
            if np.all(z[r][possible] > 0):  # this responder's evidence is not the problem
                factors.append(predicted[r])
            elif seen[r] >= 0:  # case II: seen where no state put it
                goal_factor = np.array([mixture_weight(score, previous, seen[r], int(g))
                                        if possible[k] else 0.0
                                        for k, g in enumerate(fm.tables.target_index)])
                weights = weights * goal_factor
                factors.append(Segments.from_dicts(fm.initial_segments(r, {seen[r]: 1.0})))
            else:  # case I: not seen, and no state left to explain it
                factors.append(self._resimulate(r, previous, possible))
        if weights.sum() <= 0:
            weights = base
        self.w = weights / weights.sum()
        self.factors = factors

    def _previous_positions(self, r: int) -> dict[int, float]:
        """Where responder ``r`` was last seen (or its start distribution)."""
        if self.sightings[r]:
            return {self.sightings[r][-1][1]: 1.0}
        sc, tb = self.fm.scenario, self.fm.tables
        return {tb.index[s]: p for s, p in zip(sc.responder_starts, sc.responder_start_prior,
                                               strict=True)}

    def _resimulate(self, r: int, previous: dict[int, float], possible: np.ndarray) -> Segments:
        """Case I: the model run from the last sighting (not seen since) toward every target
        still possible; without the not-seen evidence if even that is impossible."""
        fm = self.fm
        since = self.sightings[r][-1][0] if self.sightings[r] else 0
        start = Segments.from_dicts(fm.initial_segments(r, previous))
        for use_evidence in (True, False):
            factor = start
            z = np.ones(fm.n_targets)
            for drone, *fleet in self.drone_path[since + 1:]:
                detect = fm.detection_at(drone, fleet) if use_evidence else np.zeros(fm.n_nodes)
                off, codes, probs, z = kernels.predict_observe(
                    factor.offsets, factor.codes, factor.probs, possible, fm.model.steps, r, -1,
                    detect, fm.scratch[r])
                factor = Segments(off, codes, probs)
            if np.all(z[possible] > 0):
                return factor
        return factor

    def given(self, targets: np.ndarray) -> CompleteFilter:
        """The belief given the target among ``targets`` (a mask over the candidates): a
        copy, its target weights zero elsewhere and renormalised (some must have weight)."""
        w = np.where(targets, self.w, 0.0)
        total = w.sum()
        if not total > 0:
            raise ValueError("the belief gives the candidates it is conditioned on no weight")
        clone = self.copy()
        clone.w = w / total
        clone._entropy = {}
        return clone

    # -- questions ---------------------------------------------------------------------------
    def target_weights(self) -> np.ndarray:
        return self.w.copy()

    def fingerprint(self, decimals: int = 13) -> tuple:
        """A key equal for equal beliefs: the drone's node, the target weights and every
        factor, probabilities rounded to ``decimals`` (the same belief reached by different
        histories sums in another order). Exact search memoises on it."""
        parts: list[object] = [self.drone, np.round(self.w, decimals).tobytes()]
        for factor in self.factors:
            parts += [factor.offsets.tobytes(), factor.codes.tobytes(),
                      np.round(factor.probs, decimals).tobytes()]
        return tuple(parts)

    def responder_weights(self, r: int) -> np.ndarray:
        factor = self.factors[r]
        counts = np.diff(factor.offsets)
        weights = np.repeat(self.w, counts) * factor.probs
        return np.bincount(factor.codes % self.fm.n_nodes, weights=weights,
                           minlength=self.fm.n_nodes)

    def mode_weights(self, r: int) -> np.ndarray:
        factor = self.factors[r]
        n_modes = self.fm.compiled[r].n_modes
        weights = np.repeat(self.w, np.diff(factor.offsets)) * factor.probs
        return np.bincount((factor.codes // self.fm.n_nodes) % n_modes, weights=weights,
                           minlength=n_modes)

    def entropy(self, kind: str = "gH") -> float:
        self._check_kind(kind)
        if kind not in self._entropy:
            self._entropy.update(self._entropies())
        return self._entropy[kind]

    def _entropies(self) -> dict[str, float]:
        g = entropy(self.w)
        conditional = 0.0
        for factor in self.factors:
            for k in np.flatnonzero(self.w > 0):
                conditional += self.w[k] * entropy(factor.segment(int(k))[1])
        return {"gH": g, "bH": g + conditional}

    def sample(self, rng: np.random.Generator) -> BeliefState:
        k = int(rng.choice(self.fm.n_targets, p=self.w))
        nodes, modes, believed = [], [], []
        for r, factor in enumerate(self.factors):
            codes, probs = factor.segment(k)
            code = int(codes[min(int(np.searchsorted(np.cumsum(probs), rng.random(),
                                                      side="right")), len(codes) - 1)])
            b, m, i = self.fm.decode(r, code)
            nodes.append(i)
            modes.append(m)
            believed.append(b)
        return BeliefState(k, tuple(nodes), tuple(modes), tuple(believed))

    def sample_batch(self, rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
        # the targets as rng.choice(p=w) draws them (same stream), then each responder's state
        uniforms = rng.random(n * (1 + self.fm.n_responders))
        cdf = np.cumsum(self.w)
        cdf /= cdf[-1]
        targets = np.searchsorted(cdf, uniforms[:n], side="right").astype(np.int64)
        codes = np.empty((self.fm.n_responders, n), dtype=np.int64)
        for r, factor in enumerate(self.factors):
            kernels.sample_segments(targets, factor.offsets, factor.codes, factor.probs,
                                    uniforms[(r + 1) * n:(r + 2) * n], codes[r])
        return targets, np.ascontiguousarray(codes.T)

    def copy(self) -> CompleteFilter:
        clone = object.__new__(type(self))
        clone.__dict__.update(self.__dict__)
        clone.factors = list(self.factors)
        clone.sightings = list(self.sightings)
        clone.snapshots = list(self.snapshots)
        clone._entropy = dict(self._entropy)
        return clone

    def nbytes(self) -> int:
        return int(self.w.nbytes + self.likelihood.nbytes + sum(f.nbytes() for f in self.factors))


#: the paper's N_s: the states of each responder's factor that ``aF`` keeps
DEFAULT_N_STATES = 20


class TruncatedFilter(CompleteFilter):
    """``aF``: after each update keep only the ``n_states`` (N_s, default 20) most probable
    (target, responder state) pairs of each responder's factor; entropy is taken before the
    truncation. With one responder this is the paper's filter exactly."""

    name = "aF"

    def __init__(self, fm: FilterModel, n_states: int = DEFAULT_N_STATES,
                 recognizer_beta: float = 1.0
                 ) -> None:
        if isinstance(n_states, bool) or not isinstance(n_states, int) or n_states < 1:
            raise ValueError(f"n_states must be a positive integer, got {n_states!r}")
        super().__init__(fm, recognizer_beta)
        self.n_states = n_states
        self._truncate()

    def _score(self) -> Score:
        scenario = self.fm.scenario
        return lambda previous, seen, goal: efficiency_ratio(scenario, previous, seen, goal)

    def _after_update(self) -> None:
        self._entropy = self._entropies()  # before truncation, as the paper says
        self._truncate()

    def _truncate(self) -> None:
        kept_fraction = np.ones(self.fm.n_targets)
        factors = []
        for factor in self.factors:
            counts = np.diff(factor.offsets)
            owner = np.repeat(np.arange(self.fm.n_targets), counts)
            joint = self.w[owner] * factor.probs
            if len(joint) <= self.n_states:
                factors.append(factor)
                continue
            keep = np.sort(np.argsort(-joint, kind="stable")[:self.n_states])
            kept_owner = owner[keep]
            offsets = np.zeros(self.fm.n_targets + 1, dtype=np.int64)
            offsets[1:] = np.cumsum(np.bincount(kept_owner, minlength=self.fm.n_targets))
            mass = np.bincount(kept_owner, weights=factor.probs[keep],
                               minlength=self.fm.n_targets)
            kept_fraction *= mass
            probs = factor.probs[keep] / mass[kept_owner]
            factors.append(Segments(offsets, factor.codes[keep], probs))
        weights = self.w * kept_fraction
        self.w = weights / weights.sum()
        self.factors = factors
