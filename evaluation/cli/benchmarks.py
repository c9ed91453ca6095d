"""``airsar bench``: benchmarks that print medians. Speed is measured here, never in tests;
each command's help says what it times."""

from __future__ import annotations

from collections.abc import Callable

import click

from airsar_marl import PRESETS, MapError
from evaluation.cli.options import emit, json_option

_JSON = "Print one JSON list of objects."


def _print_rows(compute: Callable[[], list[dict]], as_json: bool, columns: list[str],
                note: str) -> None:
    """The rows ``compute`` gives, as a table with ``note`` under it or as JSON; bad input
    (a map, a scenario) is the command's error."""
    try:
        rows = compute()
    except (ValueError, MapError) as exc:
        raise click.ClickException(str(exc)) from None
    emit(rows, as_json, columns)
    if not as_json:
        click.echo(note)


@click.group()
def bench() -> None:
    """Benchmarks that print medians (speed is measured here, never in tests)."""


@bench.command("maps")
@click.argument("specs", nargs=-1)
@click.option("--repeats", default=5, show_default=True, type=click.IntRange(min=1))
@json_option(_JSON)
def bench_maps(specs: tuple[str, ...], repeats: int, as_json: bool) -> None:
    """Map loading, scenario and graph-table building for SPECS (presets or map files;
    default: every preset)."""
    from evaluation.bench.timings import bench_map

    _print_rows(lambda: [bench_map(spec, repeats) for spec in specs or tuple(PRESETS)],
                as_json, ["case", "nodes", "targets", "load_ms", "scenario_ms", "tables_ms",
                          "tables_mib", "peak_python_mib"],
                f"(medians of {repeats} runs; scenario includes loading the map)")


@bench.command("responders")
@click.option("--scenario", default="random64", show_default=True)
@click.option("--repeats", default=5, show_default=True, type=click.IntRange(min=1))
@json_option(_JSON)
def bench_responders_cmd(scenario: str, repeats: int, as_json: bool) -> None:
    """Compile time and table size of every responder model on SCENARIO."""
    from evaluation.bench.timings import bench_responders

    _print_rows(lambda: bench_responders(scenario, repeats), as_json,
                ["case", "modes", "slots", "compile_ms", "tables_mib"],
                f"(medians of {repeats} runs)")


@bench.command("replanning")
@click.option("--side", default=100, show_default=True, type=click.IntRange(min=4),
              help="The open grid's side (side x side cells).")
@click.option("--marks", default=8, show_default=True, type=click.IntRange(min=1))
@json_option(_JSON)
def bench_replanning_cmd(side: int, marks: int, as_json: bool) -> None:
    """What a new hazard mark costs: the responders' view that avoids the marks, their
    model's tables on it, and the drone's filter model (medians)."""
    from evaluation.bench.timings import bench_replanning

    _print_rows(lambda: bench_replanning(side, marks), as_json, ["case", "median_ms"],
                f"(medians over {marks} marks added one by one)")


@bench.command("visibility")
@click.option("--side", default=100, show_default=True, type=click.IntRange(min=2),
              help="The open grid's side (side x side cells).")
@click.option("--radius", default=10.0, show_default=True, type=click.FloatRange(min=0))
@click.option("--repeats", default=3, show_default=True, type=click.IntRange(min=1))
@click.option("--map", "maps", multiple=True, type=click.Path(exists=True, dir_okay=False),
              help="A map file to time as well (MovingAI or ASCII); repeatable.")
@json_option(_JSON)
def bench_visibility_cmd(side: int, radius: float, repeats: int, maps: tuple[str, ...],
                         as_json: bool) -> None:
    """Line of sight precomputed for every cell of an open grid (and of each --map) within
    --radius cells (medians)."""
    from evaluation.bench.timings import bench_visibility

    _print_rows(lambda: bench_visibility(side, radius, repeats, maps), as_json,
                ["case", "median_s", "cells_in_view"], f"(medians of {repeats} runs)")


@bench.command("beliefs")
@click.option("--episodes", default=3, show_default=True, type=click.IntRange(min=1))
@click.option("--steps", default=100, show_default=True, type=click.IntRange(min=1))
@json_option(_JSON)
def bench_beliefs_cmd(episodes: int, steps: int, as_json: bool) -> None:
    """One belief update (cF, aF, particles) on random64 with 6 targets, and the recogniser."""
    from evaluation.bench.timings import bench_beliefs

    emit(bench_beliefs(episodes, steps), as_json,
         ["case", "median_ms", "p90_ms", "updates", "mean_support"])
    if not as_json:
        click.echo("(random64, one candidate per room; random drone, goal-seeker responders)")


@bench.command("planner")
@click.option("--episodes", default=30, show_default=True, type=click.IntRange(min=1),
              help="Episodes per case: a decision's cost follows the belief's size, which "
                   "varies with the episode, so fewer episodes give noisier medians.")
@click.option("--decisions", default=30, show_default=True, type=click.IntRange(min=1),
              help="At most this many decisions per episode are timed.")
@click.option("--no-compile", is_flag=True, help="Skip the cold/warm compile measurement.")
@click.option("--drone-steps", default=100, show_default=True, type=click.IntRange(min=1),
              help="Steps timed per episode of the drone policies (three episodes each): on "
                   "big maps the belief grows for a while.")
@json_option(_JSON)
def bench_planner_cmd(episodes: int, decisions: int, no_compile: bool, drone_steps: int,
                      as_json: bool) -> None:
    """POMCP's time per step (medians): the drone's belief update with the last observation
    and its decision, as run and sweeps store it; simulations/s end to end; and, on lines
    of their own, the first decision of a fresh process (compiling the kernels). Then the
    default drone's and the watch planner's time per step, on the presets and on two
    benchmark maps of 5,000-10,000 cells (skipped where the maps are not found), and the
    coordinated fleet's, whole and per drone, on the presets."""
    from evaluation.bench.timings import (
        bench_drones,
        bench_fleets,
        bench_planner,
        compile_times,
    )

    rows = bench_planner(episodes, decisions)
    if not no_compile:
        times = compile_times()
        for cache in ("cold", "warm"):
            rows.append({"case": f"first decision, {cache} numba cache",
                         "ms_per_decision": times[cache] * 1000, "decisions": 1})
    drones, skipped = bench_drones(min(episodes, 3), drone_steps)
    fleets = bench_fleets(min(episodes, 3), drone_steps)
    for line in skipped:
        click.echo(f"skipped: {line}", err=True)
    if as_json:
        emit(rows + drones + fleets, True, [])
        return
    emit(rows, False, ["case", "ms_per_decision", "sims_per_s", "ns_per_step",
                       "steps_per_sim", "decisions", "tree_mib"])
    click.echo("(medians over every timed step, the kernels compiled beforehand; a step "
               "is the belief update and the decision; ns_per_step: that time per "
               "simulated step, tree and rollout)\n")
    emit(drones, False, ["case", "nodes", "median_ms", "p90_ms", "steps"])
    click.echo("(drone policies: ms per step, belief update and decision, over up to "
               f"{drone_steps} steps of {min(episodes, 3)} episodes each)\n")
    emit(fleets, False, ["case", "nodes", "median_ms", "p90_ms", "per_drone_ms", "steps"])
    click.echo("(fleets: ms per step of the whole fleet, every drone's belief update and "
               "decision, and that over the drones)")


@bench.command("pomdp-py")
@click.option("--episodes", default=3, show_default=True, type=click.IntRange(min=1))
@json_option(_JSON)
def bench_pomdp_py_cmd(episodes: int, as_json: bool) -> None:
    """Our POMCP beside pomdp_py's on the same model (small, 1000 simulations, depth 14);
    needs pip install 'airsar-marl[compare]'."""
    from evaluation.bench.timings import bench_pomdp_py

    try:
        rows = bench_pomdp_py(episodes)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    emit(rows, as_json, ["case", "ms_per_decision", "sims_per_s", "decisions", "speedup"])


@bench.command("play")
@click.option("--episodes", default=5, show_default=True, type=click.IntRange(min=1),
              help="Episodes per case, played by a scripted person who stays.")
@json_option(_JSON)
def bench_play_cmd(episodes: int, as_json: bool) -> None:
    """What a person waits for in airsar play: a move sent to the next step shown (the
    drone's next decision and the stored row included), on a real local server."""
    from evaluation.bench.timings import bench_play

    try:
        rows = bench_play(episodes)
    except ImportError as exc:
        raise click.ClickException(str(exc)) from None
    emit(rows, as_json, ["case", "steps", "median_ms", "p90_ms", "max_ms"])


@bench.command("solver")
@click.option("--case", "cases", multiple=True,
              help="Only this case (repeatable); default: every case.")
@json_option(_JSON)
def bench_solver_cmd(cases: tuple[str, ...], as_json: bool) -> None:
    """Certified bounds as airsar solve gives them: small 4-connected with the goal
    seeker's p_still 0.5, 0 and 0.8 (5 minutes each at most), small 8-connected, building and
    large (10 minutes each at most): value, certified bounds, their gap, what gives the
    upper bound, nodes, the search's seconds and all seconds."""
    from evaluation.bench.timings import SOLVER_CASES, bench_solver

    known = [c[0] for c in SOLVER_CASES]
    unknown = [c for c in cases if c not in known]
    if unknown:
        raise click.BadParameter(f"unknown case {unknown[0]!r}; cases: {'; '.join(known)}",
                                 param_hint="--case")
    emit(bench_solver(list(cases) or None), as_json,
         ["case", "value", "lower", "upper", "gap", "relative_gap", "upper_from",
          "success_prob", "nodes", "search_seconds", "seconds", "budget_s"])


@bench.command("sweep")
@click.option("--episodes", default=200, show_default=True, type=click.IntRange(min=2))
@click.option("--sims", default=1000, show_default=True, type=click.IntRange(min=1))
@json_option(_JSON)
def bench_sweep_cmd(episodes: int, sims: int, as_json: bool) -> None:
    """Episodes/s of a fixed sweep with 1 and with 2 local workers, and the speed-up."""
    from evaluation.bench.timings import bench_sweep

    emit(bench_sweep(episodes, sims), as_json,
         ["case", "episodes", "seconds", "episodes_per_s", "speedup"])
