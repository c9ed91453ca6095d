"""``airsar maps`` and ``airsar env``: the world on its own, before any drone plans in it."""

from __future__ import annotations

import json
import time

import click
import networkx as nx
import numpy as np

from airsar_marl import DRONE, MapError, Sensor, load_map, make_scenario, parallel_env
from evaluation.cli.options import (
    connectivity_option,
    json_option,
    responders_count_option,
    scenario_option,
    seed_option,
    sensor_options,
)


@click.group()
def maps() -> None:
    """Inspect map files (MovingAI .map or ASCII)."""


@maps.command("show")
@click.argument("path", type=click.Path(dir_okay=False))
@connectivity_option()
@click.option("--full/--summary", default=None,
              help="Print the whole map (default: only when it is at most 120 columns wide).")
def maps_show(path: str, connectivity: str, full: bool | None) -> None:
    """Load and validate PATH, then print its size, its components, the rooms it labels (map
    files label none: scenarios on them spread their candidates over the map), and the
    map."""
    start = time.perf_counter()
    try:
        graph = load_map(path, connectivity=int(connectivity))
    except MapError as exc:
        raise click.ClickException(str(exc)) from None
    elapsed = time.perf_counter() - start
    rows, cols = graph.graph["shape"]
    components = sorted((len(c) for c in nx.connected_components(graph)), reverse=True)
    rooms: dict[object, int] = {}
    for _, room in graph.nodes(data="room"):
        if room is not None:
            rooms[room] = rooms.get(room, 0) + 1
    click.echo(f"{path}: {rows} rows x {cols} columns, {graph.number_of_nodes()} passable cells, "
               f"{graph.number_of_edges()} edges ({connectivity}-connected), "
               f"loaded in {elapsed * 1000:.1f} ms")
    click.echo(f"components: {len(components)} (largest {components[0]} cells)")
    click.echo(f"rooms: {len(rooms)} (" + ", ".join(f"{r}: {n} cells" for r, n in
                                                  sorted(rooms.items(), key=str)) + ")"
               if rooms else "rooms: none labelled")
    markers = graph.graph.get("markers") or {}
    for role, nodes in markers.items():
        if nodes:
            click.echo(f"{role} markers: {nodes}")
    if full or (full is None and cols <= 120):
        grid = np.full((rows, cols), "#", dtype="<U1")
        for r, c in graph.nodes:
            grid[r, c] = "."
        click.echo("\n".join("".join(row) for row in grid))


@click.group("env")
def env_group() -> None:
    """Run the PettingZoo environment."""


@env_group.command("demo")
@scenario_option()
@responders_count_option()
@click.option("--episodes", default=1, show_default=True, type=click.IntRange(min=1))
@seed_option("Master seed of the episodes and the random moves.")
@sensor_options
@connectivity_option()
@click.option("--show/--no-show", default=None,
              help="Print every frame (default: only for a single episode).")
@json_option("Print the summary as one JSON object.")
def env_demo(scenario: str, n_responders: int, episodes: int, seed: int, sensor_range: int,
             detection_prob: float, sensor: dict, connectivity: str, show: bool | None,
             as_json: bool) -> None:
    """Play episodes with every agent taking uniformly random legal moves.

    The random drone is a floor for every planner: its success rate and steps are what a policy
    that ignores all information achieves.
    """
    try:
        sc = make_scenario(scenario, connectivity=int(connectivity))
        env = parallel_env(scenario=sc, n_responders=n_responders,
                           sensor=Sensor(range=sensor_range, detection_prob=detection_prob,
                                         **sensor), render_mode="ansi")
    except (ValueError, MapError) as exc:
        raise click.ClickException(str(exc)) from None
    show = episodes == 1 and not as_json if show is None else show
    seeds = np.random.SeedSequence(seed).spawn(episodes)
    found, steps, sightings = [], [], 0
    start = time.perf_counter()
    for episode_seed in seeds:
        action_rng = np.random.default_rng(episode_seed.spawn(1)[0])
        observations, _ = env.reset(seed=int(episode_seed.generate_state(1)[0]))
        if show:
            click.echo(env.render())
        success = False
        while env.agents:
            actions = {a: int(action_rng.choice(np.flatnonzero(observations[a]["action_mask"])))
                       for a in env.agents}
            observations, _, terms, _, infos = env.step(actions)
            success = terms[DRONE]
            sightings += not success and any(
                v is not None for k, v in infos[DRONE]["sightings"].items() if k != "target")
            if show:
                click.echo(env.render())
        found.append(success)
        steps.append(env.steps)
    elapsed = time.perf_counter() - start
    summary = {"scenario": sc.name, "episodes": episodes, "policy": "random",
               "success_rate": float(np.mean(found)), "mean_steps": float(np.mean(steps)),
               "robs_total": int(sightings), "seconds": round(elapsed, 3)}
    if as_json:
        click.echo(json.dumps(summary))
    else:
        click.echo(f"{sc.name}: {episodes} episode(s) of a random drone with {n_responders} "
                   f"random responder(s): success {summary['success_rate']:.2f}, mean steps "
                   f"{summary['mean_steps']:.2f} (limit {env.max_cycles}), responder sightings "
                   f"{sightings}, {elapsed:.2f} s")
