"""`navrl plot`: learning curves of run folders as one picture."""

from __future__ import annotations

import click

from navrl.cli.app import CONTEXT, cli, example
from navrl.cli.common import MAX_INDEX, not_empty


@cli.command(context_settings=CONTEXT, epilog=example(
    "navrl plot runs/tiny --out tiny.png",
    "navrl plot runs/a runs/a-shaped --out a.png",
    "navrl plot runs/a --reward-only --out fig5.png"))
@click.argument("runs", metavar="RUN...", nargs=-1, required=True, type=click.Path())
@click.option("--out", "out_path", required=True, type=click.Path(), callback=not_empty,
              help="Picture file: .png (or .svg, .pdf by its suffix); - for standard output "
              "(PNG).")
@click.option("--window", type=click.IntRange(1, MAX_INDEX), default=50, show_default=True,
              help="Episodes behind each point of the rolling success and collision rates.")
@click.option("--reward-only", is_flag=True,
              help="Only total reward per episode with its trend line (the paper's Fig. 5).")
def plot(runs: tuple[str, ...], out_path: str, window: int, reward_only: bool) -> None:
    """Draw the learning curves of run folders (navrl train's --out) as one picture: total
    reward per episode with its least-squares trend line, rolling success and collision rates,
    loss and exploration, and the greedy validation curve of runs that validated. Several runs
    are overlaid, the legend naming each one's seed and preset. Needs navrl[plot]."""
    from navrl.atomic import check_writable, is_stdout
    from navrl.run import plot as plots

    plots.matplotlib_figure()  # a missing extra says so before anything is read
    from navrl.run.rundir import tidy_folder

    for r in runs:
        tidy_folder(r)  # what a killed run left (a --force run's previous files put back)
    check_writable(out_path)
    read = [plots.read_run(r) for r in runs]
    plots.save(read, out_path, window, reward_only=reward_only)
    if not is_stdout(out_path):
        click.echo(f"wrote {out_path} ({len(read)} run{'s' if len(read) != 1 else ''})",
                   err=True)
