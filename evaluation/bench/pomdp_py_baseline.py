"""The same search on pomdp_py's POMCP, for a side-by-side speed figure (``airsar bench
pomdp-py``; needs ``pip install 'airsar-marl[compare]'``).

The POMDP is ours: states are (drone node, target index, responder states), the responders move
by the assumed model's compiled tables, the drone sees a responder or the target on its own
node, and finding the target pays 1 (the paper's reward, discounted). pomdp_py plans from
particles drawn from our exact filter at every decision, with a random rollout policy over the
legal moves: the configuration of ``small 1000 sims d14 dfES/rRS/cF`` in ``bench planner``.
"""

from __future__ import annotations

import random
from typing import Any

import numpy as np

from planners.beliefs.base import DroneObservation
from planners.drone_policy import DronePolicy, EpisodeSetup

try:  # an optional extra
    import pomdp_py
except ImportError:  # pragma: no cover - exercised where pomdp_py is absent
    pomdp_py = None


def _require() -> None:
    if pomdp_py is None:
        raise ValueError("the pomdp_py comparison needs pomdp_py: pip install "
                         "'airsar-marl[compare]'")


class PomdpPyPOMCP(DronePolicy):
    """pomdp_py's POMCP acting as a drone policy (``simulations``, ``max_depth``,
    ``discount``, ``ucb_c`` as in :class:`planners.pomcp.POMCPConfig`; ``particles`` drawn
    from the filter per decision)."""

    name = "pomdp_py"

    def __init__(self, simulations: int = 1000, max_depth: int = 14, discount: float = 0.95,
                 ucb_c: float = 1.0, particles: int = 1024) -> None:
        _require()
        super().__init__()
        self.simulations, self.max_depth, self.discount = simulations, max_depth, discount
        self.ucb_c, self.particles = ucb_c, particles

    def _start(self, setup: EpisodeSetup) -> None:
        self.rng = np.random.default_rng(setup.seed)
        self._python_rng = random.Random(int(self.rng.integers(2**31)))
        self._models = _Models(self.belief.fm, self._python_rng)

    def _choose(self, obs: DroneObservation) -> int:
        targets, codes = self.belief.sample_batch(self.rng, self.particles)
        self._models.policy.root_drone = obs.drone
        fm = self.belief.fm
        states = []
        for k, row in zip(targets, codes, strict=True):
            responders = tuple(fm.decode(r, int(c)) for r, c in enumerate(row))
            states.append(_State(obs.drone, int(k), responders, False))
        agent = pomdp_py.Agent(pomdp_py.Particles(states), self._models.policy,
                               self._models.transition, self._models.observation,
                               self._models.reward)
        planner = pomdp_py.POMCP(max_depth=self.max_depth, discount_factor=self.discount,
                                 num_sims=self.simulations, exploration_const=self.ucb_c,
                                 rollout_policy=self._models.policy, show_progress=False)
        return int(planner.plan(agent).index)


if pomdp_py is not None:
    # each class spells out its hashing: a shared mixin breaks the Cython bases' copying
    class _State(pomdp_py.State):
        def __init__(self, drone: int, target: int, responders: tuple, found: bool) -> None:
            self.drone, self.target, self.responders, self.found = \
                drone, target, responders, found
            self._key = (drone, target, responders, found)

        def __hash__(self) -> int:
            return hash(self._key)

        def __eq__(self, other: Any) -> bool:
            return isinstance(other, _State) and self._key == other._key

    class _Action(pomdp_py.Action):
        def __init__(self, index: int) -> None:
            self.index = index

        def __hash__(self) -> int:
            return self.index

        def __eq__(self, other: Any) -> bool:
            return isinstance(other, _Action) and self.index == other.index

    class _Observation(pomdp_py.Observation):
        def __init__(self, seen: tuple) -> None:
            self.seen = seen

        def __hash__(self) -> int:
            return hash(self.seen)

        def __eq__(self, other: Any) -> bool:
            return isinstance(other, _Observation) and self.seen == other.seen

    class _Transition(pomdp_py.TransitionModel):
        def __init__(self, fm, rng: random.Random) -> None:
            self.fm, self.rng = fm, rng
            self.action_next = fm.tables.action_next
            self.target_index = fm.tables.target_index

        def sample(self, state, action):
            if state.found:
                return state
            drone = int(self.action_next[state.drone, action.index])
            moved = []
            for r, (b, m, i) in enumerate(state.responders):
                _, j, mode = self.fm.compiled[r].sample(b, m, i, self.rng.random())
                moved.append((b, mode, j))
            return _State(drone, state.target, tuple(moved),
                          drone == int(self.target_index[state.target]))

    class _ObservationModel(pomdp_py.ObservationModel):
        def sample(self, next_state, action):
            seen = tuple(i if i == next_state.drone else -1
                         for _, _, i in next_state.responders)
            return _Observation((*seen, next_state.found))

    class _Reward(pomdp_py.RewardModel):
        def sample(self, state, action, next_state):
            return 1.0 if next_state.found and not state.found else 0.0

    class _Policy(pomdp_py.RolloutPolicy):
        def __init__(self, fm, rng: random.Random) -> None:
            mask = fm.tables.action_mask
            self.legal = [[_Action(a) for a in range(mask.shape[1]) if mask[i, a]]
                          for i in range(mask.shape[0])]
            self.rng = rng
            self.root_drone = 0  # the drone's node at the decision (every particle's)

        def rollout(self, state, history=None):
            return self.rng.choice(self.legal[state.drone])

        def get_all_actions(self, state=None, history=None):
            return self.legal[state.drone if state is not None else self.root_drone]


class _Models:
    def __init__(self, fm, rng: random.Random) -> None:
        self.transition = _Transition(fm, rng)
        self.observation = _ObservationModel()
        self.reward = _Reward()
        self.policy = _Policy(fm, rng)
