"""The ``airsar`` command line: one module per command group (the world, running episodes,
results, the solver, training, people, benchmarks) and one of the options they share."""

from __future__ import annotations

import click

import airsar_marl
from evaluation.cli.benchmarks import bench
from evaluation.cli.learning import train_cmd
from evaluation.cli.people import fit_cmd, play_cmd
from evaluation.cli.results import replay_cmd, report_cmd
from evaluation.cli.running import reproduce_cmd, run_cmd, sweep_cmd
from evaluation.cli.solving import solve_cmd
from evaluation.cli.world import env_group, maps


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(airsar_marl.__version__, prog_name="airsar")
def main() -> None:
    """airsar-marl: human-robot search and rescue under uncertainty."""


for _command in (maps, env_group, run_cmd, sweep_cmd, reproduce_cmd, report_cmd, replay_cmd,
                 solve_cmd, train_cmd, play_cmd, fit_cmd, bench):
    main.add_command(_command)

__all__ = ["main"]
