"""The ``airsar`` command line: one module per command group (the world, running episodes,
results, the solver, training, people, benchmarks) and one of the options they share."""

from __future__ import annotations

import signal
import sys

import click

import airsar_marl
from evaluation import INTERRUPTED_STATUS
from evaluation.cli.benchmarks import bench
from evaluation.cli.learning import train_cmd
from evaluation.cli.people import fit_cmd, play_cmd
from evaluation.cli.results import replay_cmd, report_cmd
from evaluation.cli.running import reproduce_cmd, run_cmd, sweep_cmd
from evaluation.cli.solving import solve_cmd
from evaluation.cli.world import env_group, maps


class _Commands(click.Group):
    """The command group: a command that an interrupt stops, and that does not say what it
    kept itself, ends with one line and the interrupt's exit status (not click's
    "Aborted!" and status 1). An interrupt that lands inside numba's compiler comes out of
    it as another error: that too is the interrupt's."""

    def invoke(self, ctx: click.Context) -> object:
        try:
            return super().invoke(ctx)
        except (KeyboardInterrupt, Exception):
            if not _interrupts:
                raise
            click.echo("\ninterrupted", err=True)
            sys.exit(INTERRUPTED_STATUS)


#: the interrupts (SIGINT, SIGTERM) this command has taken
_interrupts: list[int] = []


def _interrupt(signum: int, frame: object) -> None:
    _interrupts.append(signum)
    raise KeyboardInterrupt


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(airsar_marl.__version__, prog_name="airsar")
def main() -> None:
    """airsar-marl: human-robot search and rescue under uncertainty."""
    for signum in (signal.SIGINT, signal.SIGTERM):  # SIGTERM stops a command as Ctrl-C does
        signal.signal(signum, _interrupt)


for _command in (maps, env_group, run_cmd, sweep_cmd, reproduce_cmd, report_cmd, replay_cmd,
                 solve_cmd, train_cmd, play_cmd, fit_cmd, bench):
    main.add_command(_command)

__all__ = ["main"]
