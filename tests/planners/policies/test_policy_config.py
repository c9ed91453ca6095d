"""Every policy declares its parameters once, in its ``Config``: what ``make_policy``, the
experiment files and the commands read (names, defaults, checks, the simulations a decision
runs), never the policy's name."""

from __future__ import annotations

import dataclasses

import pytest

from airsar_marl import make_scenario
from evaluation.running.tasks import simulation_count
from planners import POLICIES, DronePolicy, make_policy
from planners.policies.registry import policy_config, policy_parameters
from planners.policy_config import PolicyConfig
from planners.pomcp import POMCPConfig, POMCPPlanner, paper_configuration
from planners.pomcp.config import PAPER_DEPTH


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_each_policy_s_parameters_are_its_config_s_fields(name):
    cls = POLICIES.get_class(name)
    assert dataclasses.is_dataclass(cls.Config) and cls.Config.__dataclass_params__.frozen
    fields = [f.name for f in dataclasses.fields(cls.Config)]
    assert policy_parameters(name) == fields
    config = policy_config({"name": name})
    assert config == cls.Config()  # the defaults, from the one place
    if fields:
        with pytest.raises(ValueError, match=f"has no parameter 'bogus'; its parameters: "
                                             f"{fields[0]}"):
            make_policy(name, bogus=1)


def test_a_policy_takes_its_config_its_fields_by_name_or_in_order():
    assert make_policy("lookahead", depth=1).config.depth == 1
    lookahead = POLICIES.get_class("lookahead")
    assert lookahead(3).config.depth == 3
    assert lookahead(lookahead.Config(depth=3), failure_penalty=5.0).config == \
        lookahead.Config(depth=3, failure_penalty=5.0)
    with pytest.raises(ValueError, match="'depth' given twice"):
        lookahead(2, depth=3)
    with pytest.raises(ValueError, match="takes 2 parameter"):
        lookahead(1, None, 7)
    with pytest.raises(ValueError, match="lookahead depth=4"):
        lookahead(depth=4)  # the config's own check
    with pytest.raises(ValueError, match="watch floor=True"):
        make_policy("watch", floor=True)


def test_the_simulations_a_decision_runs_come_from_the_config():
    assert simulation_count({"name": "pomcp"}) == POMCPConfig().simulations
    assert simulation_count({"name": "pomcp", "simulations": 300}) == 300
    assert simulation_count({"name": "pomcp", "time_budget_ms": 8.0}) is None
    assert simulation_count({"name": "lookahead", "depth": 1}) is None
    assert simulation_count({"name": "recommended"}) is None


def test_the_search_depth_follows_the_objective_unless_given():
    """The paper's depth under its discounted objective; under the deadline objective the
    search runs to the deadline (it cannot see the deadline's cost short of it)."""
    assert POMCPConfig().max_depth == PAPER_DEPTH
    assert POMCPConfig(objective="deadline").max_depth is None
    assert POMCPConfig(objective="deadline", max_depth=20).max_depth == 20
    assert POMCPConfig(max_depth=None).max_depth is None
    assert "max_depth" in paper_configuration("large")
    assert "max_depth" not in paper_configuration("large", objective="deadline")
    planner = POMCPPlanner(objective="deadline", simulations=20)
    planner.reset(make_scenario("small"), seed=0)
    assert planner._objective()[0] == planner.steps_left  # the deadline's whole horizon


def test_a_policy_of_one_s_own_may_declare_its_parameters_or_not():
    @dataclasses.dataclass(frozen=True)
    class PatienceConfig(PolicyConfig):
        patience: int = 3

    class Patient(DronePolicy):
        name = "patient"
        Config = PatienceConfig

        def _choose(self, obs):
            return 0

    class Plain(DronePolicy):
        name = "plain"

        def __init__(self, speed: int = 1) -> None:
            super().__init__()
            self.speed = speed

        def _choose(self, obs):
            return 0

    assert Patient(patience=5).config.patience == 5
    with pytest.raises(ValueError, match="patient has no parameter 'speed'"):
        Patient(speed=2)
    assert Plain(speed=2).config == PolicyConfig() and Plain(speed=2).speed == 2


def test_a_configuration_labels_itself():
    from evaluation.results.policy_labels import entry_label

    assert entry_label({"name": "lookahead", "depth": 1}) == "lookahead depth=1"
    assert entry_label({"name": "pomcp", "exploration": "chES", "simulations": 100}) == \
        "chES 100"
    assert entry_label({"name": "pomcp", "time_budget_ms": 8.0, "rollout": "dpRS"},
                       ["rollout", "max_depth"]) == "dfES 8ms dpRS max_depth=14"
    assert entry_label({"name": "learned", "trained": True, "path": "/x"}) == \
        "learned (trained)"
    assert entry_label({"name": "human"}) == "human"  # a person: no policy, no parameters
    assert POMCPConfig(exploration="chES").report_columns()["entropy"] == "gH"
    assert POMCPConfig().report_columns()["entropy"] == "-"
    assert PolicyConfig().report_columns() == {}
