"""``airsar report`` and ``airsar replay``: what a results store holds, as tables, plots and
frames."""

from __future__ import annotations

import json
import os

import click

from evaluation.cli.options import json_option, writable_file, writable_folder
from evaluation.results.certified_bounds import GRADING_BUDGET_S


@click.command("report")
@click.argument("results", type=click.Path(exists=True, dir_okay=False))
@click.option("--experiment", default=None, help="Only this experiment of the store.")
@click.option("--out", "out_dir", default=None, type=click.Path(file_okay=False),
              callback=writable_folder,
              help="Where to write the tables (Markdown, CSV) and plots (PNG); default: "
                   "RESULTS without its suffix, plus '-report'.")
@click.option("--optimum", is_flag=True,
              help="Also bound the optimum of every world in the store (airsar solve) and "
                   "grade each configuration against it: steps above the certified lower "
                   "bound (the optimum, where it is solved).")
@click.option("--optimum-budget", "optimum_budget_s", default=GRADING_BUDGET_S,
              show_default=True, type=click.FloatRange(min=0, min_open=True),
              help="Seconds of the solver for each world.")
@json_option("Print the tables as one JSON object of record lists.")
def report_cmd(results: str, experiment: str | None, out_dir: str | None, optimum: bool,
               optimum_budget_s: float, as_json: bool) -> None:
    """Print and write the paper's Table 1 and Table 2 layouts, the robustness matrix and
    plots for the episodes in RESULTS."""
    from evaluation.results.reports import as_markdown, write_report
    from evaluation.results.store import ResultsStore

    try:
        with ResultsStore(results) as store:
            frame = store.frame(experiment)
    except ValueError as exc:
        raise click.ClickException(str(exc)) from None
    if frame.empty:
        raise click.ClickException(f"{results}: no finished episodes"
                                   + (f" for experiment {experiment!r}" if experiment else ""))
    target = out_dir or os.path.splitext(results)[0] + "-report"
    tables = write_report(frame, target, optimum=optimum, optimum_budget_s=optimum_budget_s)
    if as_json:
        click.echo(json.dumps({name: json.loads(table.reset_index().to_json(orient="records"))
                               for name, table in tables.items()}))
    else:
        click.echo(as_markdown(tables))
    click.echo(f"(tables and plots written to {target}/)", err=True)


@click.command("replay")
@click.argument("results", type=click.Path(exists=True, dir_okay=False))
@click.option("--episode", "key", required=True,
              help="CONFIG_HASH:TRIAL or EXPERIMENT:CONFIG_HASH:TRIAL (columns of the store).")
@click.option("--out", default="episode.gif", show_default=True,
              type=click.Path(dir_okay=False), callback=writable_file, help="The GIF to write.")
def replay_cmd(results: str, key: str, out: str) -> None:
    """Render a stored episode frame by frame (GIF), the drone's belief as a heatmap."""
    from evaluation.running.replay import replay

    try:
        info = replay(results, key, out)
    except (ValueError, RuntimeError) as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(f"{info['episode']}: {info['frames']} frames written to {info['out']}")
