"""``airsar train``: a learned drone trained on the environment (the ``learn`` extra)."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import click

from evaluation import INTERRUPTED_STATUS
from evaluation.cli.options import (
    default_of,
    model_spec,
    responders_count_option,
    scenario_option,
    seed_option,
    sensor_options,
    writable_folder,
)
from evaluation.specification.experiment import MAX_DRONES
from evaluation.specification.training_config import TrainConfig
from planners.beliefs.registry import EXACT_BELIEFS
from planners.learned import FEATURE_SETS


def _default(name: str):
    return default_of(TrainConfig, name)


def _policy_entry(ctx: click.Context, param: click.Parameter, value: str | None
                  ) -> str | dict[str, Any] | None:
    """A policy name, or a policy entry given as a JSON object."""
    if value is None or not value.lstrip().startswith("{"):
        return value
    try:
        entry = json.loads(value)
    except json.JSONDecodeError as exc:
        raise click.BadParameter(f"{value!r} is not a JSON object: {exc}") from None
    if not isinstance(entry, dict) or "name" not in entry:
        raise click.BadParameter(f"{value!r}: a policy entry needs a \"name\"")
    return entry


@click.command("train")
@scenario_option()
@click.option("--responder", "responders", multiple=True,
              help="The responders' true model in training: a name, a mixture "
                   "(goal_seeker|lazy|noisy_rational: a type drawn per episode), a JSON config "
                   "or a .json file; repeat for one per responder (default: "
                   f"{_default('responders')[0]}).")
@click.option("--assumed", multiple=True,
              help="The model(s) the drone's filter assumes (default: the true ones).")
@responders_count_option()
@seed_option("The first seed: --seeds N trains seeds SEED..SEED+N-1 (same seed, same model).")
@click.option("--seeds", default=_default("seeds"), show_default=True,
              type=click.IntRange(min=1), help="How many seeds to train (curves with spread).")
@click.option("--out", required=True, type=click.Path(file_okay=False),
              callback=writable_folder,
              help="The model folder to write: new or empty, unless --resume or --force.")
@click.option("--resume", is_flag=True,
              help="Go on with the interrupted training in --out (the same options): the "
                   "seeds it finished are kept, the others trained again from their start.")
@click.option("--force", is_flag=True,
              help="Replace the training in --out (a folder holding anything else is "
                   "refused).")
@click.option("--timesteps", default=_default("timesteps"), show_default=True,
              type=click.IntRange(min=1), help="Environment steps per seed.")
@click.option("--features", default=_default("features"), show_default=True,
              type=click.Choice(list(FEATURE_SETS)), help="What the drone sees of its belief.")
@click.option("--belief", default=_default("belief"), show_default=True,
              type=click.Choice(list(EXACT_BELIEFS)),
              help="The drone's filter (aF on big maps).")
@click.option("--envs", "n_envs", default=_default("n_envs"), show_default=True,
              type=click.IntRange(min=1),
              help="Environments stepped side by side, each in its own process.")
@click.option("--shaping", default=_default("shaping"), show_default=True,
              type=click.FloatRange(min=0),
              help="Weight of the reward's shaping term (the belief's tour, potential-based).")
@click.option("--eval-every", default=_default("eval_every"), show_default=True,
              type=click.IntRange(min=1),
              help="Timesteps between evaluations (a checkpoint and a point of the curves).")
@click.option("--eval-episodes", default=_default("eval_episodes"), show_default=True,
              type=click.IntRange(min=1), help="Episodes per evaluation.")
@click.option("--optimum-budget", "optimum_budget_s", default=_default("optimum_budget_s"),
              show_default=True, type=click.FloatRange(min=0),
              help="Seconds for the certified optimum on the plot, where the scenario is small "
                   "enough to solve (0: none).")
@click.option("--imitate", default=None, metavar="POLICY", callback=_policy_entry,
              help="A planner whose moves the network copies first (behaviour cloning), "
                   "before PPO goes on from there: a name (recommended) or a policy entry "
                   "with its parameters as JSON ('{\"name\": \"lookahead\", \"depth\": "
                   "1}'); default: none, PPO from a random network.")
@click.option("--imitation-episodes", default=_default("imitation_episodes"),
              show_default=True, type=click.IntRange(min=1),
              help="The planner's episodes to copy.")
@click.option("--learning-rate", default=_default("learning_rate"), show_default=True,
              type=click.FloatRange(min=0, min_open=True, max=1), help="PPO's step size.")
@click.option("--progress/--no-progress", default=True, show_default=True,
              help="A progress bar.")
@click.option("--drones", default=_default("drones"), show_default=True,
              type=click.IntRange(min=1, max=MAX_DRONES),
              help="Train a fleet: one network flies every drone, each on its part of the "
                   "fleet's belief (play it with airsar run --policy learned --model OUT "
                   "--drones N).")
@sensor_options
def train_cmd(scenario: str, responders: tuple[str, ...], assumed: tuple[str, ...],
              n_responders: int, seed: int, seeds: int, out: str, timesteps: int,
              features: str, belief: str, n_envs: int, shaping: float, eval_every: int,
              eval_episodes: int, optimum_budget_s: float,
              imitate: str | dict[str, Any] | None,
              imitation_episodes: int, learning_rate: float, progress: bool,
              sensor_range: int, detection_prob: float, sensor: dict, resume: bool,
              force: bool, drones: int) -> None:
    """Train a learned drone (MaskablePPO on the features of its belief) and write into
    --out the model, its full configuration, checkpoints and learning curves (curves.csv,
    TensorBoard logs, curves.png against the sweep and the recommended drone on the same
    evaluation episodes). Play it with airsar run --policy learned --model OUT. With
    --drones, a fleet's network (every drone's step counts in --timesteps)."""
    from evaluation.learning.training import train

    if resume and force:
        raise click.UsageError("--resume and --force: give one (go on with the training in "
                               "--out, or replace it)")
    try:
        config = TrainConfig(
            scenario=scenario,
            responders=tuple(model_spec(r) for r in responders) or _default("responders"),
            n_responders=n_responders,
            assumed=tuple(model_spec(a) for a in assumed) or None, features=features,
            belief=belief, sensor_range=sensor_range, detection_prob=detection_prob,
            sensor=sensor,
            timesteps=timesteps, seed=seed, seeds=seeds, n_envs=n_envs, shaping=shaping,
            eval_every=eval_every, eval_episodes=eval_episodes,
            optimum_budget_s=optimum_budget_s, imitate=imitate,
            imitation_episodes=imitation_episodes, learning_rate=learning_rate,
            drones=drones)
        curves = train(config, out, progress=progress, say=click.echo,
                       existing="resume" if resume else "replace" if force else "refuse")
    except (ValueError, ImportError) as exc:
        raise click.ClickException(str(exc)) from None
    except KeyboardInterrupt:
        _say_interrupted(Path(out))
        sys.exit(INTERRUPTED_STATUS)
    last = curves.groupby("seed").tail(1)
    click.echo(f"wrote {out}: final success {last['success'].mean():.2f}, "
               f"{last['steps'].mean():.2f} steps (mean over {len(last)} seed(s))")


def _say_interrupted(out: Path) -> None:
    """What an interrupted training left in ``out``, and how to go on."""
    from evaluation.learning.training import STATUS_FILE, read_status

    kept = read_status(out)
    if kept is None:  # (stopped before the folder was made)
        click.echo("\ninterrupted before training began: nothing was written", err=True)
        return
    done = kept["seeds_done"]
    last = kept["last_checkpoint"]
    click.echo(f"\ninterrupted: {out} says so in {STATUS_FILE}; seeds finished: "
               f"{', '.join(map(str, done)) or 'none'}"
               + (f"; the last checkpoint is {last} (play it: airsar run --policy learned "
                  f"--model {last})" if last else "; no checkpoint yet")
               + "; the same command with --resume goes on", err=True)
