"""One drone-vs-responders episode, run serially, with the metrics the paper reports."""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from airsar_marl import (
    DEFAULT_SENSOR,
    DRONE,
    Scenario,
    SearchRescueEnv,
    Sensor,
    WorldState,
    drone_name,
    responder_name,
)
from airsar_marl.hazards import Hazards
from evaluation.specification.seeds import episode_seed
from planners.drone_policy import DronePolicy, EpisodeSetup
from planners.fleet import FleetPolicy
from responders import ResponderModel, from_config
from responders.team_episode import TeamEpisode


@dataclass(frozen=True)
class EpisodeResult:
    """Metrics of one episode.

    Attributes:
        success: the drone reached the target within the step limit.
        steps: steps taken (the step limit when it failed).
        robs: steps on which the drone saw a responder before finding the target (RObs).
        total_reward: the drone's summed reward.
        trajectory: the environment state (node indices) after reset and after every step.
        step_ms: wall-clock time the drone spent on every step: its belief update with the
            previous step's observation and its decision.
        played: the policy entry that decided the moves when the policy delegated them
            (``recommended``: the configuration it chose); None otherwise.
        replay: what a replay needs beyond the seed (POMCP with a time budget: each
            decision's simulation count; a fleet's, each such drone's by name); None when
            the seed replays the episode.
        harms: how often a responder stepped into a hazard (each responder counted once per
            hazard; 0 without hazards).
        harm_steps: the step of each harm, in order.
    """

    seed: int
    success: bool
    steps: int
    robs: int
    total_reward: float
    trajectory: tuple[tuple[int, ...], ...]
    step_ms: tuple[float, ...]
    played: dict | None = None
    replay: dict | None = None
    harms: int = 0
    harm_steps: tuple[int, ...] = ()

    @property
    def plan_ms_per_step(self) -> float:
        """Mean wall-clock time the drone spent per step (belief update and decision)."""
        return sum(self.step_ms) / max(len(self.step_ms), 1)


#: A responder slot played by a person (``airsar play``): its moves come from outside.
HUMAN: dict[str, str] = {"model": "human"}
#: The policy entry of a drone played by a person.
HUMAN_POLICY: dict[str, str] = {"name": "human"}


def is_human(spec: object) -> bool:
    """Whether a responder spec marks a slot a person plays."""
    return isinstance(spec, dict) and spec.get("model") == HUMAN["model"] and len(spec) == 1


def human_agents(responder_models: Sequence[object], policy: object | None,
                 person_drone: bool = False) -> list[str]:
    """The agents people play: responder slots marked :data:`HUMAN`, and the lead drone when
    it has no policy or a person flies it beside a fleet (``person_drone``)."""
    return [responder_name(r) for r, m in enumerate(responder_models) if is_human(m)] + \
        ([DRONE] if policy is None or person_drone else [])


class Episode:
    """One episode, stepped from outside: :func:`run_episode` steps it to the end, and a
    person's session (``airsar play``) steps it as the person moves.

    Responders act by ``responder_models``; a slot given as :data:`HUMAN` is a person's, and
    ``policy=None`` makes the drone a person's (``person_drone``: drone_0 a person's, beside
    the fleet policy's drones). A person's action is passed to :meth:`step`;
    everyone else's is drawn here, in the same order and from the same streams whoever plays,
    so a stored episode plays again from its seed and the person's recorded moves. A fleet
    of ``n_drones`` drones (sharing ``share``) is flown by a fleet policy
    (:class:`planners.fleet.FleetPolicy`); a fleet of one plays the lone drone's episode.
    """

    def __init__(self, scenario: Scenario, policy: DronePolicy | FleetPolicy | None,
                 responder_models: Sequence[ResponderModel | str | dict], *, seed: int,
                 assumed_models: Sequence[ResponderModel | str | dict] | None = None,
                 sensor: Sensor = DEFAULT_SENSOR, max_steps: int | None = None,
                 hazards: Hazards | None = None, n_drones: int = 1, share: str = "all",
                 person_drone: bool = False) -> None:
        self.fleet = policy if isinstance(policy, FleetPolicy) else None
        if n_drones > 1 and self.fleet is None:
            raise ValueError(f"{n_drones} drones need a fleet policy (planners.fleet, e.g. "
                             "fleet_from_entry), not a drone policy")
        if person_drone and (self.fleet is None or n_drones < 2):
            raise ValueError("person_drone: a person flies drone_0 beside a fleet policy's "
                             "drones (n_drones >= 2); alone, give policy=None")
        self.humans = human_agents(responder_models, policy, person_drone)
        models = [None if is_human(m) else from_config(m) for m in responder_models]
        if policy is not None:
            assumed = tuple(models if assumed_models is None else
                            [from_config(m) for m in assumed_models])
            if len(assumed) != len(models):
                raise ValueError(f"{len(assumed)} assumed models for {len(models)} responders")
            if any(m is None for m in assumed):
                raise ValueError("the drone needs an assumed model for a responder a person "
                                 "plays")
        self.scenario, self.policy, self.seed = scenario, policy, seed
        self.drones = [drone_name(k) for k in range(n_drones)]
        self.core = TeamEpisode(scenario, models, sensor=sensor, max_cycles=max_steps,
                                hazards=hazards, n_drones=n_drones, share=share)
        self.env = self.core.env
        self.core.reset(seed)
        true_target = self.env.tables.nodes[self.state().target]
        if policy is not None:  # (a fleet passes the target on to the drones told it)
            told = self.fleet is not None or policy.needs_true_target
            setup = EpisodeSetup(scenario, assumed, sensor, self.core.drone_seed,
                                 true_target if told else None, max_steps=self.env.max_cycles,
                                 hazards=self.env.hazards, n_drones=n_drones, share=share)
            if self.fleet is not None:
                self.fleet.reset(setup, flown=self.drones[1:] if person_drone else None)
            else:
                policy.reset(setup)
        self.trajectory = [tuple(int(x) for x in self.env.state())]
        self._tell_cells()
        self.robs, self.reward, self.success = 0, 0.0, False
        self.step_ms: list[float] = []
        self._update_ms = 0.0  # the belief update after the last step, timed with the next
        self._drone_actions: dict[str, int] | None = None

    def state(self) -> WorldState:
        """Where everybody is now."""
        return WorldState.decode(self.env.state(), len(self.drones))

    @property
    def done(self) -> bool:
        return self.core.done

    @property
    def obs(self) -> dict:
        return self.core.obs

    @property
    def infos(self) -> dict:
        return self.core.infos

    def drone_actions(self) -> dict[str, int]:
        """Every drone's action for this step, by drone name (decided once; empty when a
        person flies the drone). They depend only on what the drones have seen, so they may
        be decided before the people move."""
        if self.policy is None or self.done:
            return {}
        if self._drone_actions is None:
            start = time.perf_counter()
            if self.fleet is not None:
                self._drone_actions = self.fleet.act({d: self.obs[d] for d in self.drones})
            else:
                self._drone_actions = {DRONE: self.policy.act(self.obs[DRONE])}
            self.step_ms.append(self._update_ms + (time.perf_counter() - start) * 1000)
            self._update_ms = 0.0
        return self._drone_actions

    def drone_action(self) -> int | None:
        """The lead drone's action for this step (None when a person flies the drone)."""
        return self.drone_actions().get(DRONE)

    def step(self, human_actions: Mapping[str, int] | None = None) -> None:
        """One step: the people's actions (by agent name) and everyone else's."""
        human_actions = dict(human_actions or {})
        if sorted(human_actions) != sorted(self.humans):
            raise ValueError(f"step needs the actions of {self.humans}, got "
                             f"{sorted(human_actions)}")
        actions = {**human_actions, **self.drone_actions()}
        rewards, terms, _, _ = self.core.step(actions)
        self._drone_actions = None
        self.reward += rewards[DRONE]
        self.success = bool(terms[DRONE])
        self.trajectory.append(tuple(int(x) for x in self.env.state()))
        if self.policy is not None and not self.done:
            self._tell_cells()
            start = time.perf_counter()  # the belief after this step, for pictures
            if self.fleet is not None:
                self.fleet.observe({d: self.obs[d] for d in self.drones})
            else:
                self.policy.observe(self.obs[DRONE])
            self._update_ms = (time.perf_counter() - start) * 1000
        if not self.success and any(v is not None for d in self.drones
                                    for k, v in self.infos[d]["sightings"].items()
                                    if k != "target" and not k.startswith("drone_")):
            self.robs += 1

    def _tell_cells(self) -> None:
        """The informed control's privileged channel: the responders' true cells, to the one
        kind of policy that is told them."""
        if self.policy is not None and self.policy.needs_responder_cells:
            self.policy.tell(self.state().responders)

    def result(self) -> EpisodeResult:
        lone = self.fleet is None and self.policy is not None
        return EpisodeResult(self.seed, self.success, self.env.steps, self.robs, self.reward,
                             tuple(self.trajectory), tuple(self.step_ms),
                             self.policy.played if lone else None,
                             None if self.policy is None else self.policy.replay_record(),
                             len(self.env.harms), tuple(s for s, _, _ in self.env.harms))


def run_episode(scenario: Scenario, policy: DronePolicy | FleetPolicy | None,
                responder_models: Sequence[ResponderModel | str | dict], *, seed: int,
                assumed_models: Sequence[ResponderModel | str | dict] | None = None,
                sensor: Sensor = DEFAULT_SENSOR, max_steps: int | None = None,
                hazards: Hazards | None = None,
                on_step: Callable[[SearchRescueEnv, DronePolicy | None], None] | None = None,
                human_actions: Sequence[Mapping[str, int]] | None = None, n_drones: int = 1,
                share: str = "all", person_drone: bool = False) -> EpisodeResult:
    """Play one episode: responders act by ``responder_models``; the drone by ``policy``,
    which assumes ``assumed_models`` (default: the true ones). ``on_step(env, policy)`` is
    called after the reset and after every step (replays render frames there). Where people
    played (see :class:`Episode`), ``human_actions`` gives their actions step by step, and
    the episode stops where they run out. ``hazards``: the episode's hazard layer (None:
    none). ``n_drones`` drones sharing ``share`` are flown by a fleet policy (all but
    drone_0 with ``person_drone``)."""
    episode = Episode(scenario, policy, responder_models, seed=seed,
                      assumed_models=assumed_models, sensor=sensor, max_steps=max_steps,
                      hazards=hazards, n_drones=n_drones, share=share,
                      person_drone=person_drone)
    if episode.humans and human_actions is None:
        raise ValueError(f"{', '.join(episode.humans)} played by a person: give their "
                         "recorded actions (human_actions)")
    if on_step is not None:
        on_step(episode.env, policy)
    while not episode.done:
        if human_actions is not None and episode.env.steps >= len(human_actions):
            break
        episode.step(None if human_actions is None else human_actions[episode.env.steps])
        if on_step is not None:
            on_step(episode.env, policy)
    return episode.result()


def recorded_actions(scenario: Scenario, trajectory: Sequence[Sequence[int]],
                     agents: Sequence[str], n_drones: int = 1) -> list[dict[str, int]]:
    """The actions of ``agents`` step by step, read off a stored trajectory of states
    (``env.state()`` of a world with ``n_drones`` drones): the action that takes each agent
    from its node to its next (stay where it did not move)."""
    tb = scenario.tables
    states = [WorldState.decode(s, n_drones) for s in trajectory]
    out = []
    for t, (before, after) in enumerate(itertools.pairwise(states)):
        actions = {}
        for agent in agents:
            i, j = before.position(agent), after.position(agent)
            moves = [0] if i == j else [a for a in range(1, tb.n_actions)
                                       if tb.action_mask[i, a] and tb.action_next[i, a] == j]
            if not moves:
                raise ValueError(f"stored step {t + 1}: {agent} moved from node {i} to node "
                                 f"{j}, which is not a neighbour")
            actions[agent] = moves[0]
        out.append(actions)
    return out


def run_episodes(scenario: Scenario, policy: DronePolicy,
                 responder_models: Sequence[ResponderModel | str | dict], episodes: int, *,
                 seed: int = 0, **options: object) -> list[EpisodeResult]:
    """Episodes ``0..episodes-1`` under master seed ``seed``: the episodes ``airsar run
    --seed SEED --episodes N`` (and a sweep's trials) give every policy on the same world.
    ``options`` are :func:`run_episode`'s."""
    return [run_episode(scenario, policy, responder_models, seed=episode_seed(seed, e),
                        **options) for e in range(episodes)]
