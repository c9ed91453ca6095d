"""``airsar solve``: the certified optimum of a scenario, or certified bounds on it."""

from __future__ import annotations

import json

import click

from evaluation.cli.options import (
    connectivity_option,
    json_option,
    model_spec,
    responder_option,
    responders_count_option,
    sensor_options,
)
from planners.exact.compiled_solver import DEFAULT_MEMORY_GIB


@click.command("solve")
@click.argument("scenario")
@connectivity_option()
@responder_option("The responders' model (the drone assumes it): a name, a JSON config or a "
                  ".json file.")
@responders_count_option()
@sensor_options
@click.option("--time-budget", "time_budget", default=None,
              type=click.FloatRange(min=0, min_open=True),
              help="Seconds: the search stops then with certified bounds (any scenario); "
                   "without it, only scenarios small enough are taken, and solved exactly.")
@click.option("--memory", "memory_gib", default=DEFAULT_MEMORY_GIB, show_default=True,
              type=click.FloatRange(min=0, min_open=True),
              help="GiB the belief graph may hold, growing included; the search stops with its "
                   "bounds there.")
@click.option("--moves", default=2, show_default=True, type=click.IntRange(0, 6),
              help="How many of the optimal policy's first moves to print.")
@json_option("Print value (null unless solved), lower, upper, success_prob, seconds, nodes as "
             "JSON.")
def solve_cmd(scenario: str, connectivity: str, responder: str, n_responders: int,
              sensor_range: int, detection_prob: float, time_budget: float | None,
              memory_gib: float, moves: int, as_json: bool) -> None:
    """The optimal expected steps of SCENARIO (a preset or a map file), certified: a search
    over the drone's exact beliefs (its responder model as the drone assumes it, its sensor,
    the scenario's step limit) that keeps a lower bound (the target revealed at
    the search's frontier) and an upper bound (the best policy found) and runs until they
    meet or the budget is spent. Prints the value, the success probability, the bounds
    (equal when solved), the work and the first optimal moves."""
    from airsar_marl import make_scenario
    from planners.exact import CompiledSolver, SolverBudgetError, check_solvable

    try:
        sc = make_scenario(scenario, connectivity=int(connectivity))
        if time_budget is None:
            try:
                check_solvable(sc)
            except ValueError as exc:
                raise ValueError(f"{exc}; give --time-budget for certified bounds") from None
        solver = CompiledSolver(sc, [model_spec(responder)] * n_responders,
                                sensor_range=sensor_range, detection_prob=detection_prob,
                                memory_gib=memory_gib)
        result = solver.solve(time_budget_s=time_budget)
    except (SolverBudgetError, ValueError) as exc:
        raise click.ClickException(str(exc)) from None
    summary = {"scenario": sc.name, "value": result.value, "lower": result.lower,
               "upper": result.upper, "exact": result.exact,
               "success_prob": result.success_prob, "seconds": round(result.seconds, 3),
               "nodes": result.nodes, "depth": result.depth, "stopped": result.stopped}
    if as_json:
        click.echo(json.dumps(summary))
        return
    work = f"{result.nodes:,} belief nodes, {result.seconds:.1f} s"
    if result.exact:
        click.echo(f"{sc.name}: E[steps] {result.value:.6f} (exact), P(success) "
                   f"{result.success_prob:.4f}, {work}")
    else:  # the midpoint is no policy's value: say the interval and the policy behind its top
        gap = (result.upper - result.lower) / result.upper
        digits = 0 if gap >= 0.01 else 2  # (a gap under 1% is not "0% apart")
        click.echo(f"{sc.name}: optimal E[steps] in [{result.lower:.6f}, {result.upper:.6f}] "
                   f"({gap:.{digits}%} apart; certified, the search {result.depth} moves deep "
                   f"at most); the best policy found: E[steps] {result.upper:.6f}, P(success) "
                   f"{result.success_prob:.4f}; {work}")
    if result.stopped:  # a budget the graph outgrew, before the time budget was spent
        left = f", after {result.seconds:.1f} s of the {time_budget:g} s budget" \
            if time_budget is not None else ""
        click.echo(f"stopped early{left}: {result.stopped}")
    if moves and result.exact:
        click.echo("optimal first moves:")
        for line in _policy_lines(solver.policy_tree(moves=moves), sc.tables, 1):
            click.echo(line)


def _policy_lines(tree: list, tables, indent: int) -> list[str]:
    """A policy tree as indented lines: the move, then per observation its subtree."""
    lines = []
    for action, branches in tree:
        lines.append("  " * indent + f"move {tables.action_names[action]}")
        for obs, p, below in branches:
            seen = ", ".join("responder at " + str(tables.nodes[n]) if n >= 0 else
                             "responder unseen" for n in obs.responders)
            what = "target found" if obs.target >= 0 else seen
            lines.append("  " * (indent + 1) + f"{p:.3f}: {what}")
            lines += _policy_lines(below, tables, indent + 2)
    return lines
