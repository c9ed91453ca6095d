"""One seeding: a policy evaluated in Python meets exactly the episodes the CLI gives every
other policy; and the observe/act protocol a policy of one's own relies on."""

from __future__ import annotations

import numpy as np
import pytest
from click.testing import CliRunner

from airsar_marl import make_scenario
from evaluation.cli import main
from evaluation.results.store import ResultsStore
from evaluation.running.episode import run_episodes
from evaluation.specification.seeds import episode_seed
from planners import POLICIES, DronePolicy, make_policy, register_policy


class ProtocolProbe(DronePolicy):
    """Heads for the most probable candidate and records what the protocol promises."""

    name = "protocol_probe"

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[tuple[int, int, float]] = []

    def _start(self, setup) -> None:
        self.seen = []

    def _choose(self, obs) -> int:
        # the belief already holds this observation: the drone is where it says
        assert self.belief.drone == obs.drone
        assert self.steps_left == self.setup.limit - self.step
        self.seen.append((self.step, obs.drone, float(self.belief.observation_probability)))
        tb = self.setup.scenario.tables
        for action in range(tb.n_actions):  # trying moves leaves the belief as it is
            if tb.action_mask[obs.drone, action]:
                before = self.belief.target_weights().copy()
                total = sum(p for _, p, _ in self.belief.outcomes(action))
                assert abs(total - 1.0) < 1e-9
                assert np.array_equal(before, self.belief.target_weights())
        if obs.target >= 0:
            return self.step_toward(obs.drone, obs.target)
        k = int(np.argmax(self.belief.target_weights()))
        return self.step_toward(obs.drone, int(tb.target_index[k]))


@pytest.fixture
def probe_registered():
    with POLICIES.scoped():  # other tests list the built-in policies
        register_policy("protocol_probe", ProtocolProbe)
        yield


def test_python_and_the_cli_play_the_same_episodes(tmp_path, probe_registered):
    sc = make_scenario("small")
    mine = run_episodes(sc, ProtocolProbe(), ["goal_seeker"], 12, seed=7)
    greedy = run_episodes(sc, make_policy("greedy"), ["goal_seeker"], 12, seed=7)
    store_path = tmp_path / "s.sqlite"
    for policy in ("protocol_probe", "greedy"):
        result = CliRunner().invoke(main, ["run", "--policy", policy, "--seed", "7",
                                           "--episodes", "12", "--out", str(store_path),
                                           "--name", policy, "--json"],
                                    catch_exceptions=False)
        assert result.exit_code == 0, result.output
    with ResultsStore(str(store_path)) as store:
        for policy, played in (("protocol_probe", mine), ("greedy", greedy)):
            frame = store.frame(policy).sort_values("trial")
            assert list(frame["seed"]) == [episode_seed(7, t) for t in range(12)]
            assert list(frame["steps"]) == [r.steps for r in played]
            assert list(frame["success"].astype(bool)) == [r.success for r in played]
    # the same world, so the same random draws: the target of each episode agrees
    assert [r.trajectory[0] for r in mine] == [r.trajectory[0] for r in greedy]


def test_the_protocol_updates_once_per_step_before_choosing():
    sc = make_scenario("small")
    probe = ProtocolProbe()
    result = run_episodes(sc, probe, ["goal_seeker"], 1, seed=3)[0]
    steps = [s for s, _, _ in probe.seen]
    assert steps == list(range(result.steps))
    assert [d for _, d, _ in probe.seen] == [state[0] for state in result.trajectory[:-1]]
    assert probe.seen[0][2] == 1.0  # the start observation: nothing in range to see
    assert all(0 < p <= 1 for _, _, p in probe.seen[1:])

