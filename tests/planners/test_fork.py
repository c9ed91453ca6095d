"""``DronePolicy.fork``: a fork plays on exactly as the policy would after the same history,
and playing it leaves the policy it came from as it was."""

from __future__ import annotations

import pytest

from airsar_marl import WorldState, make_scenario
from evaluation.running.episode import run_episode
from planners.policies.registry import POLICIES, policy_from_entry

#: every built-in policy a real drone can fly (the privileged ones are told what a drone is
#: not, by the evaluation), POMCP with a small budget
ENTRIES = [{"name": name} for name in POLICIES if not POLICIES[name].privileged
           and name not in ("pomcp", "learned")] + \
    [{"name": "pomcp", "simulations": 50}, {"name": "learned"}]


def drone_observations(scenario, trajectory):
    """The drone's observation after each state of a range-0 episode: its node, a responder
    where it stands on the responder's node, the target once it stands on it."""
    out = []
    for vector in trajectory:
        state = WorldState.decode(vector)
        out.append([state.drone, *(r if r == state.drone else -1 for r in state.responders),
                    state.target if state.target == state.drone else -1])
    return out


def played(policy, observations):
    return [policy.act(obs) for obs in observations]


@pytest.mark.parametrize("entry", ENTRIES, ids=lambda e: e["name"])
def test_a_fork_plays_on_as_the_policy_does_and_leaves_it_as_it_was(entry):
    if entry["name"] == "learned":
        pytest.importorskip("torch")
    sc = make_scenario("small")
    first = policy_from_entry(entry)
    result = run_episode(sc, first, ["goal_seeker"], seed=5)
    setup = first.setup  # the episode's, its seed included
    observations = drone_observations(sc, result.trajectory)[:-1]
    assert len(observations) >= 4
    reference = policy_from_entry(entry)
    reference.reset(setup)
    expected = played(reference, observations)
    policy = policy_from_entry(entry)
    policy.reset(setup)
    split = 2
    assert played(policy, observations[:split]) == expected[:split]
    fork = policy.fork()
    assert fork is not policy and (fork.belief is None or fork.belief is not policy.belief)
    assert played(fork, observations[split:]) == expected[split:]  # the fork first ...
    assert played(policy, observations[split:]) == expected[split:]  # ... then the original
