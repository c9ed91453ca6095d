"""``airsar solve``: the certified optimum of a scenario, or certified bounds on it."""

from __future__ import annotations

import dataclasses
import json
import sys

import click

from airsar_marl import Sensor
from evaluation import INTERRUPTED_STATUS
from evaluation.cli.options import (
    connectivity_option,
    default_of,
    json_option,
    model_spec,
    policy_spec,
    responder_option,
    responders_count_option,
    sensor_options,
)
from evaluation.results.certified_bounds import BoundsConfig, certified_bounds
from evaluation.results.policy_labels import entry_label
from planners.exact.search.compiled_solver import DEFAULT_MEMORY_GIB, INTERRUPTED


@click.command("solve")
@click.argument("scenario")
@connectivity_option()
@responder_option("The responders' model (the drone assumes it): a name, a JSON config or a "
                  ".json file.")
@responders_count_option()
@sensor_options
@click.option("--time-budget", "time_budget", default=None,
              type=click.FloatRange(min=0, min_open=True),
              help="Seconds in all (the search, and the bound policies beside it, or after "
                   "it on one core; their compiling comes first, uncounted): certified bounds "
                   "then (any scenario); without it, only scenarios small enough are taken, "
                   "and solved exactly.")
@click.option("--memory", "memory_gib", default=DEFAULT_MEMORY_GIB, show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="GiB the belief graph may hold, growing included; the search stops with its "
                   "bounds there.")
@click.option("--bound-policy", "bound_policies", multiple=True,
              help="A drone policy whose exact value bounds the optimum from above, valued "
                   "beside the search (a name or a JSON policy entry, '{\"name\": "
                   "\"lookahead\", \"depth\": 2}'; repeat for more; default: "
                   + ", ".join(entry_label(e) for e in BoundsConfig().policies) + ").")
@click.option("--policy-share", default=default_of(BoundsConfig, "policy_share"),
              show_default=True, type=click.FloatRange(0, 1, max_open=True),
              help="With --time-budget on one core: the share of it kept for the "
                   "--bound-policy policies after the search (with more cores they are "
                   "valued beside it, for the whole budget).")
@click.option("--moves", default=2, show_default=True, type=click.IntRange(0, 6),
              help="How many of the optimal policy's first moves to print.")
@json_option("Print value (null unless solved), lower, upper, upper_from, success_prob, "
             "seconds, nodes and each bound policy's bound as JSON.")
def solve_cmd(scenario: str, connectivity: str, responder: str, n_responders: int,
              sensor_range: int, detection_prob: float, sensor: dict,
              time_budget: float | None,
              memory_gib: float, bound_policies: tuple[str, ...], policy_share: float,
              moves: int, as_json: bool) -> None:
    """The optimal expected steps of SCENARIO (a preset or a map file), certified: a search
    over the drone's exact beliefs (its responder model as the drone assumes it, its sensor,
    the scenario's step limit) that keeps a lower bound (the target revealed at the search's
    frontier) and an upper bound (the best policy found) and runs until they meet or the
    budget is spent; stopped short, the exact values of the bound policies (the drone's
    best planners) may lower the upper bound. Prints the value, the success probability,
    the bounds (equal when solved), the work and the first optimal moves."""
    from airsar_marl import make_scenario
    from planners.exact import SolverBudgetError, check_solvable

    try:
        config = BoundsConfig(policy_share=policy_share)
        if bound_policies:
            config = dataclasses.replace(config, policies=tuple(policy_spec(text)
                                                                for text in bound_policies))
        sc = make_scenario(scenario, connectivity=int(connectivity))
        if time_budget is None:
            try:
                check_solvable(sc)
            except ValueError as exc:
                raise ValueError(f"{exc}; give --time-budget for certified bounds") from None
        bounds = certified_bounds(sc, [model_spec(responder)] * n_responders,
                                  sensor=Sensor(range=sensor_range,
                                                detection_prob=detection_prob, **sensor),
                                  time_budget_s=time_budget, memory_gib=memory_gib,
                                  config=config)
    except SolverBudgetError as exc:
        hint = "" if time_budget is not None else \
            " (a sensor that sees far, as a camera does, grows it fast): give --time-budget " \
            "for certified bounds"
        raise click.ClickException(f"{exc}{hint}") from None
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    result = bounds.result
    summary = {"scenario": sc.name, "value": result.value, "lower": result.lower,
               "upper": result.upper, "upper_from": bounds.upper_from, "exact": result.exact,
               "success_prob": result.success_prob, "seconds": round(result.seconds, 3),
               "nodes": result.nodes, "depth": result.depth, "stopped": result.stopped,
               "policies": [dataclasses.asdict(b) for b in bounds.policies],
               "refused": list(bounds.refused)}
    if as_json:
        click.echo(json.dumps(summary))
        if result.stopped == INTERRUPTED:
            sys.exit(INTERRUPTED_STATUS)
        return
    work = f"{result.nodes:,} belief nodes, {result.seconds:.1f} s"
    if result.exact:
        click.echo(f"{sc.name}: E[steps] {result.value:.6f} (exact), P(success) "
                   f"{result.success_prob:.4f}, {work}")
    else:  # the midpoint is no policy's value: say the interval and the policy behind its top
        gap = (result.upper - result.lower) / result.upper
        digits = 0 if gap >= 0.01 else 2  # (a gap under 1% is not "0% apart")
        by = "the search's" if bounds.upper_from == "search" else bounds.upper_from
        click.echo(f"{sc.name}: optimal E[steps] in [{result.lower:.6f}, {result.upper:.6f}] "
                   f"({gap:.{digits}%} apart; certified, the search {result.depth} moves deep "
                   f"at most); the best policy found ({by}): E[steps] {result.upper:.6f}, "
                   f"P(success) {result.success_prob:.4f}; {work}")
        for b in bounds.policies:
            click.echo(f"  {b.label}: E[steps] {b.upper:.6f} at most, played exactly on "
                       f"{b.histories:,} histories (the tour on the rest: probability "
                       f"{b.open_prob:.2g}), {b.seconds:.1f} s"
                       + (f"; stopped: {b.stopped}" if b.stopped else ""))
        for why in bounds.refused:
            click.echo(f"  no bound from {why}")
    if result.stopped:  # a budget the graph outgrew, or an interrupt, before the budget's end
        left = f", after {bounds.search_seconds:.1f} s of the {time_budget:g} s budget" \
            if time_budget is not None else f", after {bounds.search_seconds:.1f} s"
        click.echo(f"stopped early{left}: {result.stopped}")
    if result.stopped == INTERRUPTED:
        sys.exit(INTERRUPTED_STATUS)
    if moves and result.exact:
        click.echo("optimal first moves:")
        starts = bounds.solver.policy_tree(moves=moves)
        if len(starts) == 1:  # nothing to see before the first move
            lines = _policy_lines(starts[0][2], sc.tables, 1)
        else:
            click.echo("  before the first move:")
            lines = _branch_lines(starts, sc.tables, 2, found="target seen")
        for line in lines:
            click.echo(line)


def _policy_lines(tree: list, tables, indent: int) -> list[str]:
    """A policy tree as indented lines: the move, then per observation its subtree."""
    lines = []
    for action, branches in tree:
        lines.append("  " * indent + f"move {tables.action_names[action]}")
        lines += _branch_lines(branches, tables, indent + 1)
    return lines


def _branch_lines(branches: list, tables, indent: int, found: str = "target found"
                  ) -> list[str]:
    """Per observation (with its probability), what it shows, then the subtree below it."""
    lines = []
    for obs, p, below in branches:
        seen = ", ".join("responder at " + str(tables.nodes[n]) if n >= 0 else
                         "responder unseen" for n in obs.responders)
        what = found if obs.target >= 0 else seen
        lines.append("  " * indent + f"{p:.3f}: {what}")
        lines += _policy_lines(below, tables, indent + 1)
    return lines
