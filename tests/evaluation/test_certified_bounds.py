"""Certified bounds within a time budget: the search's lower bound, its upper bound lowered
by the bound policies' exact values where they play better, no policy where the search ends,
and a clear word where a policy cannot be valued."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from airsar_marl import Scenario, Sensor, make_scenario, square_grid
from evaluation.cli import main
from evaluation.results.certified_bounds import (
    BoundsConfig,
    _PolicyValues,
    beside_search_possible,
    certified_bounds,
)


def test_a_bound_policy_lowers_the_search_s_upper_bound_on_building():
    """The search stops where its memory is full (about 500 nodes: a size, not a time), so the
    policies get most of the budget on a slow machine too. The policies' compiling (seconds
    with a fresh cache) is done before the clock starts, so the budget holds."""
    sc = make_scenario("building")
    bounds = certified_bounds(sc, ["goal_seeker"], time_budget_s=8.0, memory_gib=0.005)
    assert bounds.result.stopped
    searched = bounds.solver.bounds_of(bounds.solver.root_node)
    result = bounds.result
    assert result.lower == searched[0] < result.upper < searched[1]
    best = min(bounds.policies, key=lambda b: b.upper)
    assert bounds.upper_from == best.label
    assert result.upper == best.upper and result.success_prob == best.success_prob
    assert [b.label for b in bounds.policies] == ["lookahead depth=2 failure_penalty=0.0",
                                                  "watch"]
    assert all(b.histories > 0 and 0 < b.open_prob < 1 for b in bounds.policies)
    assert bounds.search_seconds < result.seconds <= 8.0 + 1.0


@pytest.mark.parametrize("beside", [True, False], ids=["beside", "after"])
def test_where_the_search_ends_no_policy_is_valued(beside):
    """Beside the search, the policies' process is stopped where it ends: no waiting for the
    budget."""
    sc = Scenario(square_grid(3, 3), (1, 1), ((1, 0),), ((0, 0), (0, 2), (2, 2)), 5,
                  name="grid3")
    bounds = certified_bounds(sc, ["goal_seeker"], time_budget_s=60.0,
                              config=BoundsConfig(beside_search=beside))
    assert bounds.result.exact and bounds.policies == () and bounds.upper_from == "search"
    assert bounds.result.seconds < 30.0


@pytest.mark.parametrize("beside", [
    pytest.param(True, marks=pytest.mark.skipif(not beside_search_possible(),
                                                reason="one core, or no fork")),
    False], ids=["beside", "after"])
def test_the_search_gets_the_whole_budget_beside_the_policies_and_its_share_before_them(
        beside):
    """With ``policy_share`` 0.5 of 6 s: beside the policies the search runs the 6 s, and the
    policies, in turn, 3 s each; after it, it runs 3 s."""
    sc = make_scenario("building")
    bounds = certified_bounds(sc, ["goal_seeker"], time_budget_s=6.0,
                              config=BoundsConfig(policy_share=0.5, beside_search=beside))
    assert not bounds.result.exact and not bounds.result.stopped and bounds.refused == ()
    assert (bounds.search_seconds > 4.5) == beside
    assert all(b.histories > 0 and b.seconds > 0 for b in bounds.policies)
    assert len(bounds.policies) == 2


def test_the_policies_are_warmed_up_on_a_tiny_scenario_but_those_that_cannot_play_there():
    """Those are left to the valuing itself, which names why they give no bound: the
    learned drone, which has no network shipped for the tiny scenario (it has one for
    ``building``)."""
    entries = ({"name": "watch"}, {"name": "learned"}, {"name": "lookahead", "depth": 1})
    valued = _PolicyValues(entries, make_scenario("building"), ["goal_seeker"], Sensor(), 60)
    assert valued.warm_up() == ("watch", "lookahead depth=1")
    assert valued.bounds == [] and valued.refused == []


@pytest.mark.parametrize(("entry", "message"), [
    ({"name": "no-such-drone"}, "bound policy: unknown drone policy 'no-such-drone'"),
    ({"name": "watch", "wait": -1}, "bound policy: watch wait=-1: must be an integer"),
    ({"name": "watch", "bogus": 1}, "drone policy 'watch' has no parameter 'bogus'"),
])
def test_an_entry_no_scenario_could_value_is_refused_before_any_work(entry, message,
                                                                    monkeypatch):
    def no_search(*args: object, **kwargs: object) -> None:
        raise AssertionError("the search began")

    monkeypatch.setattr("evaluation.results.certified_bounds.CompiledSolver", no_search)
    out = CliRunner().invoke(main, ["solve", "building", "--time-budget", "600",
                                    "--bound-policy", json.dumps(entry)])
    assert out.exit_code == 1 and message in out.output, (out.output, out.exception)


def test_a_policy_that_cannot_be_valued_is_named_with_why():
    """The optimal drone refuses ``building`` (too large to solve exactly): named with why,
    while the sweep is valued, from starts where a range-1 sensor sees the responders."""
    out = CliRunner().invoke(main, ["solve", "building", "--sensor-range", "1",
                                    "--time-budget", "3", "--policy-share", "0.8", "--memory",
                                    "0.05", "--bound-policy", "optimal", "--bound-policy",
                                    "sweep", "--json"])
    summary = json.loads(out.stdout)
    assert [p["label"] for p in summary["policies"]] == ["sweep"]
    assert summary["policies"][0]["histories"] > 0
    assert len(summary["refused"]) == 1
    assert summary["refused"][0].startswith(
        "optimal: policy optimal: scenario 'building' is too large to solve exactly")


def test_the_command_line_takes_the_bound_policies_and_their_share():
    out = CliRunner().invoke(main, ["solve", "building", "--time-budget", "3", "--memory",
                                    "0.05", "--bound-policy", "sweep", "--bound-policy",
                                    '{"name": "lookahead", "depth": 1}', "--policy-share",
                                    "0.5", "--json"])
    summary = json.loads(out.stdout)
    assert [p["label"] for p in summary["policies"]] == ["sweep", "lookahead depth=1"]
    bad = CliRunner().invoke(main, ["solve", "building", "--time-budget", "3",
                                    "--bound-policy", '{"depth": 1}'])
    assert bad.exit_code != 0 and 'must be a JSON object with a "name"' in bad.output


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"policy_share": 1.0}, r"policy_share=1.0: must be a number in \[0, 1\)"),
    ({"policies": ({"depth": 2},)}, r"bound policy \{'depth': 2\}: must be a policy entry"),
])
def test_a_bad_config_is_refused_naming_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        BoundsConfig(**kwargs)


def _interrupt_after(monkeypatch, calls: int) -> None:
    """The search's trials raise KeyboardInterrupt (as Ctrl-C does between two of them) from
    their ``calls``-th batch on."""
    from planners.exact.search import compiled_solver

    real = compiled_solver.gk.run_trials
    made = []

    def run_trials(*args):
        made.append(1)
        if len(made) >= calls:
            raise KeyboardInterrupt
        return real(*args)

    monkeypatch.setattr(compiled_solver.gk, "run_trials", run_trials)


@pytest.mark.parametrize("beside", [True, False], ids=["beside", "after"])
def test_an_interrupted_search_keeps_its_bounds_and_skips_the_budget_left(monkeypatch, beside):
    """Interrupted, the search's bounds still hold the optimum (small, 4-connected: 9.671573),
    no policy is valued for the time left, and the result says it was interrupted."""
    from planners.exact.search.compiled_solver import INTERRUPTED

    _interrupt_after(monkeypatch, 3)
    bounds = certified_bounds(make_scenario("small"), ["goal_seeker"], time_budget_s=120.0,
                              config=BoundsConfig(beside_search=beside))
    result = bounds.result
    assert result.stopped == INTERRUPTED and not result.exact
    assert result.lower <= 9.671573 <= result.upper
    assert result.seconds < 60.0  # (not the 120 s budget: the policies stopped too)


def test_an_interrupted_solve_prints_its_bounds_and_exits_with_the_interrupt_s_status(
        monkeypatch):
    _interrupt_after(monkeypatch, 3)
    out = CliRunner().invoke(main, ["solve", "small", "--time-budget", "120"])
    assert out.exit_code == 130, out.output
    assert "small: optimal E[steps] in [" in out.output
    assert "stopped early, after" in out.output and out.output.rstrip().endswith("interrupted")
    unbudgeted = CliRunner().invoke(main, ["solve", "small", "--json"])  # no budget, the same
    assert unbudgeted.exit_code == 130
    assert json.loads(unbudgeted.stdout)["stopped"] == "interrupted"
