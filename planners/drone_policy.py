"""The drone-policy interface: what the evaluation tells a policy and how it calls it.

A policy is reset for one episode with everything it may assume (scenario, team size, its
assumed responder models, the sensor, a seed) and then called once per step with the drone's
observation. Policies that keep a belief update it themselves with their previous action and
the new observation, and expose it (``policy.belief``) for rendering.
"""

from __future__ import annotations

import copy
from abc import ABC, abstractmethod
from collections.abc import Hashable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, ClassVar

from airsar_marl import DEFAULT_SENSOR, Scenario, Sensor
from airsar_marl.hazards import Hazards
from planners.beliefs.base import Belief, DroneObservation, with_responders_at
from planners.beliefs.hazard_map import HazardMap, harm_reports_of, marks_of
from planners.beliefs.registry import make_belief
from planners.policy_config import PolicyConfig
from responders import DEFAULT_MODEL, ResponderModel

Node = Hashable


@dataclass(frozen=True)
class EpisodeSetup:
    """What a drone policy is told at the start of an episode.

    Attributes:
        scenario: the world (known to the drone).
        assumed_models: the drone's model of each responder (one per responder).
        sensor: the drone's sensor, as the environment's.
        seed: for the policy's own random draws.
        true_target: only for the oracle baseline; None otherwise.
        max_steps: the episode's step limit (None: the scenario's); a policy that plans for
            the deadline reads :attr:`limit`.
        hazards: the episode's hazard layer (its prior is known to the drone); None: no
            hazards.
        n_drones: the fleet the drone flies in (1: alone); its observation holds a slot for
            each other drone.
        share: what the fleet shares (``airsar_marl.SHARE_MODES``): under ``all`` the drone's
            observation, and so its belief, is the fleet's.
    """

    scenario: Scenario
    assumed_models: tuple[ResponderModel | str | dict, ...]
    sensor: Sensor = DEFAULT_SENSOR
    seed: int = 0
    true_target: Node | None = None
    max_steps: int | None = None
    hazards: Hazards | None = None
    n_drones: int = 1
    share: str = "all"

    @property
    def limit(self) -> int:
        """The step limit in force: ``max_steps``, or the scenario's."""
        return int(self.max_steps if self.max_steps is not None else self.scenario.max_steps)

    def make_belief(self, name: str = "cF", **params: object) -> Belief:
        """The belief ``name`` of this episode: its scenario, the assumed models, the sensor
        and the fleet's sharing."""
        return make_belief(name, self.scenario, list(self.assumed_models), sensor=self.sensor,
                           n_drones=self.n_drones, share=self.share, **params)

    def parse(self, observation: Any) -> DroneObservation:
        """The drone's observation vector (or the environment's dict) of this episode."""
        return DroneObservation.parse(observation, len(self.assumed_models),
                                      self.scenario.tables.n_nodes, self.n_drones,
                                      self.share == "all")


class DronePolicy(ABC):
    """Base class: ``reset(setup)``, then ``act(observation) -> action`` every step.

    The protocol, for a policy of your own (subclass it and implement :meth:`_choose`):

    1. ``reset`` stores the :class:`EpisodeSetup` (``self.setup``), sets ``self.step`` to 0,
       builds the belief (``self.belief``, from :meth:`_make_belief`: the exact filter ``cF``
       under the assumed models unless overridden; ``None`` for a policy without one) and
       calls the hook :meth:`_start`.
    2. Each ``act(observation)`` first brings the belief up to date with the previous action
       and this observation (the first, with what the drone sees before its first move:
       ``Belief.observe_start``; once: :meth:`observe` may have done it already), then asks
       :meth:`_choose` for the action, given the parsed :class:`DroneObservation` (the
       drone's node index, each responder's node index or -1 when not seen, the target's or
       -1). After it, ``self.step`` counts the decisions taken and :attr:`steps_left` the
       steps the episode has left.
    3. In :meth:`_choose`, read the belief (``target_weights()``, ``responder_weights(r)``,
       ``outcomes(action)`` for what a move can show and the beliefs after it) and move with
       :meth:`step_toward`. Never update ``self.belief`` there: copy it (``copy()``) to try
       things. ``self.info`` is yours to fill (the evaluation shows it in replays).
    """

    name: ClassVar[str] = ""
    #: Whether the policy is told the true target (only the oracle baseline is).
    needs_true_target: ClassVar[bool] = False
    #: Whether the policy is told every responder's cell each step, through :meth:`tell`
    #: (only the informed control is; no other policy can read it).
    needs_responder_cells: ClassVar[bool] = False
    #: Whether it is told something a real drone is not (the oracle: the target): a yardstick,
    #: never ranked against the optimum.
    privileged: ClassVar[bool] = False
    #: Whether it reads the responders through its assumed models (the sweep does not): what
    #: a wrong assumption costs is measured only for those that do.
    uses_assumed_models: ClassVar[bool] = True
    #: the policy's parameters (:class:`PolicyConfig`, whose fields the constructor takes)
    Config: ClassVar[type[PolicyConfig]] = PolicyConfig

    def __init__(self, *args: Any, **params: Any) -> None:
        """``Policy(config)``, ``Policy(config, depth=1)`` or ``Policy(depth=1)``: the
        policy's :attr:`Config`, built and checked once, as ``self.config``."""
        self.config = type(self).Config.build(self.name or type(self).__name__, args, params)
        self.setup: EpisodeSetup | None = None
        self.belief: Belief | None = None
        self._last_action: int | None = None
        self._pending_update = False
        self.info: dict[str, Any] = {}
        #: decisions taken this episode: the step the next ``act`` decides
        self.step = 0
        self.hazard_map: HazardMap | None = None

    def reset(self, setup: EpisodeSetup | Scenario, seed: int = 0, **options: Any) -> None:
        """Start an episode: ``reset(EpisodeSetup(...))``, or ``reset(scenario, seed,
        assumed_models=..., n_responders=1, sensor=Sensor())`` (the assumed models default
        to the paper's goal seeker for every responder)."""
        self.setup = self._adjust(self.episode_setup(setup, seed, **options))
        self._last_action = None
        self._pending_update = True  # the start observation, before the first move
        self.step = 0
        self.belief = self._make_belief(self.setup)
        #: P(hazard) per cell (with hazards; None without)
        self.hazard_map = None if self.setup.hazards is None else \
            HazardMap(self.setup.hazards, self.setup.scenario, self.setup.sensor)
        self._start(self.setup)

    @staticmethod
    def episode_setup(setup: EpisodeSetup | Scenario, seed: int = 0,
                      **options: Any) -> EpisodeSetup:
        """The :class:`EpisodeSetup` ``reset`` receives, from either of its forms."""
        if isinstance(setup, Scenario):
            n = int(options.pop("n_responders", 1))
            models = tuple(options.pop("assumed_models", (DEFAULT_MODEL,) * n))
            return EpisodeSetup(setup, models, seed=seed, **options)
        if options:
            raise ValueError(f"options {sorted(options)} go with a Scenario, not an "
                             "EpisodeSetup")
        return setup

    def _start(self, setup: EpisodeSetup) -> None:  # noqa: B027 (an optional hook)
        """Hook: per-episode preparation of a policy (its belief is already made)."""

    def _adjust(self, setup: EpisodeSetup) -> EpisodeSetup:
        """Hook: a policy may replace parts of the setup (POMCP: its own assumed models)."""
        return setup

    def _make_belief(self, setup: EpisodeSetup) -> Belief | None:
        """The belief the policy keeps (default: the exact filter ``cF``)."""
        return setup.make_belief("cF")

    def observe(self, observation: Any) -> None:
        """Bring the belief up to date with ``observation`` now, before the next ``act``
        (which then does not update again): replays draw the belief after every step, and
        the evaluation times this with the next decision."""
        self._update_belief(observation)
        self._pending_update = False

    def _update_belief(self, observation: Any) -> None:
        """Absorb ``observation`` into the belief, once per step: the start observation
        (what the drone sees before its first move), then each move's."""
        if not self._pending_update:
            return
        reports = harm_reports_of(observation)
        if reports is not None and any(c >= 0 for c in reports):
            # a harmed responder reports where it is: the belief learns it as a sighting
            observation = with_responders_at(observation, reports, self.setup.n_drones)
        marks = marks_of(observation)
        if self.hazard_map is not None and marks is not None:
            obs = self.setup.parse(observation)
            self.hazard_map.observe((obs.drone, *obs.fleet), marks, obs.responders)
        if self.belief is None:
            return
        if self._last_action is None:
            self.belief.observe_start(observation)
        else:
            self.belief.update(self._last_action, observation)
        if marks is not None:  # the responders' next steps heed what is marked now
            self.belief.adopt_marks(marks)

    def act(self, observation: Any) -> int:
        if self.setup is None:
            raise RuntimeError("call reset() before act()")
        tb = self.setup.scenario.tables
        obs = self.setup.parse(observation)
        self.observe(observation)  # a no-op when observe() already ran for this step
        action = int(self._choose(obs))
        self._pending_update = True
        if not 0 <= action < tb.n_actions:
            raise AssertionError(f"{self.name} chose action {action} outside the action space")
        self._last_action = action
        self.step += 1
        return action

    @property
    def steps_left(self) -> int:
        """Steps the episode has left, this one included (the step limit minus the steps
        taken)."""
        if self.setup is None:
            raise RuntimeError("call reset() before asking for the steps left")
        return self.setup.limit - self.step

    @abstractmethod
    def _choose(self, obs: DroneObservation) -> int:
        """The action for this step (the belief, if any, is already up to date)."""

    @property
    def played(self) -> dict[str, Any] | None:
        """The policy entry (``{"name": ..., parameters}``) that decided this episode's moves
        when another policy did (see :class:`DelegatingPolicy`); None when this one did. The
        evaluation stores it with the episode."""
        return None

    def replay_record(self) -> dict[str, Any] | None:
        """What a replay of this episode needs beyond its seed: whatever the clock decided
        (POMCP with a time budget: each decision's simulation count); None when the seed alone
        replays it. The evaluation stores it with the episode."""
        return None

    def replay_with(self, record: dict[str, Any] | None) -> None:
        """Decide the next episode as the one ``record`` (a :meth:`replay_record`) came from;
        call before ``reset``."""
        if record:
            raise ValueError(f"policy {self.name!r} keeps no replay record, got {record!r}")

    def tell(self, responder_cells: tuple[int, ...]) -> None:
        """The privileged channel: every responder's node index now (after the last step),
        given before the belief update with this step's observation, only to a policy whose
        :attr:`needs_responder_cells` is set."""
        raise RuntimeError(f"policy {self.name!r} is not told the responders' cells")

    def fork(self) -> DronePolicy:
        """A copy that plays on from here independently of this one, as the same policy
        would after the same history (an exact evaluation follows a policy down every
        history an episode can take, forking it where they part). What the episode changes
        is copied, the belief by its own ``copy`` (which shares the arrays an update
        replaces); what the policy only reads is shared: the setup with its scenario, and
        whatever :meth:`_shared` names."""
        if self.setup is None:
            raise RuntimeError("call reset() before fork()")
        memo = {id(obj): obj for obj in (self.setup, self.setup.scenario, *self._shared())}
        if self.belief is not None:
            memo[id(self.belief)] = self.belief.copy()
        return copy.deepcopy(self, memo)

    @contextmanager
    def planning_on(self, belief: Belief) -> Iterator[None]:
        """Decide on ``belief`` in place of the policy's own while the block runs: a fleet's
        drone plans on the fleet's belief given the survivor in its part. The policy's own
        belief is back, and updated as before, afterwards."""
        kept, self.belief = self.belief, belief
        try:
            yield
        finally:
            self.belief = kept

    def _shared(self) -> tuple[Any, ...]:
        """What :meth:`fork` shares rather than copies, beyond the setup: large objects the
        policy reads and never changes during an episode."""
        return ()

    def step_toward(self, here: int, node: int) -> int:
        """The first action of a shortest path from node index ``here`` to node index
        ``node`` (the first such action in action order; 0, stay, once there)."""
        return self.setup.scenario.tables.first_step(here, node)


class DelegatingPolicy(DronePolicy):
    """A policy that, at every reset, chooses another policy for the episode and lets it play:
    the chosen one keeps the belief (``self.belief`` is its), updates it and decides; this one
    counts the steps and reports the choice (:attr:`played`, and ``info["policy"]``).

    Subclasses implement :meth:`_delegate`, which returns the policy entry and the policy for
    an episode's setup (they may keep a policy between episodes: POMCP keeps its trees).
    """

    def __init__(self, *args: Any, **params: Any) -> None:
        super().__init__(*args, **params)
        self.chosen: DronePolicy | None = None
        self._chosen_entry: dict[str, Any] | None = None
        self._replay: dict[str, Any] | None = None

    @abstractmethod
    def _delegate(self, setup: EpisodeSetup) -> tuple[dict[str, Any], DronePolicy]:
        """The entry (``{"name": ..., parameters}``) and the policy to play ``setup``."""

    def _make_belief(self, setup: EpisodeSetup) -> Belief | None:
        self._chosen_entry, self.chosen = self._delegate(setup)
        self.chosen.replay_with(self._replay)
        self._replay = None
        self.chosen.reset(setup)
        return self.chosen.belief

    def _update_belief(self, observation: Any) -> None:
        self.chosen.observe(observation)  # the chosen policy updates its belief once

    @contextmanager
    def planning_on(self, belief: Belief) -> Iterator[None]:
        with self.chosen.planning_on(belief), super().planning_on(belief):
            yield

    def _choose(self, obs: DroneObservation) -> int:
        action = self.chosen.act(obs.vector())
        self.info = {"policy": self._chosen_entry["name"], **self.chosen.info}
        return action

    @property
    def played(self) -> dict[str, Any] | None:
        return None if self._chosen_entry is None else dict(self._chosen_entry)

    def replay_record(self) -> dict[str, Any] | None:
        return None if self.chosen is None else self.chosen.replay_record()

    def replay_with(self, record: dict[str, Any] | None) -> None:
        self._replay = record  # handed to the policy the next reset chooses
