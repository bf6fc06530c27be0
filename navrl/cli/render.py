"""`navrl render`: an episode as text frames, a picture or an animation."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from navrl.cli.app import CONTEXT, WEIGHTS_NAMES, WORLD_NAMES, cli, example
from navrl.cli.common import (
    INDEX,
    FiniteRange,
    console,
    not_empty,
    policy_world,
    profile_option,
    weights_file,
)
from navrl.errors import NavrlError


def _styled(frame):
    from rich.text import Text

    from navrl.run.render import STYLES

    text = Text()
    for i, line in enumerate(frame.header):
        text.append(line + "\n", style="bold" if i == 0 or frame.final else "")
    for j, row in enumerate(frame.rows):
        start = 0
        while start < len(row):  # one span per run of equally styled characters
            style = STYLES.get(row[start], "")
            end = start + 1
            while end < len(row) and STYLES.get(row[end], "") == style:
                end += 1
            text.append(row[start:end], style=style)
            start = end
        if j < len(frame.rows) - 1:
            text.append("\n")
    return text


PICTURE_SUFFIXES = (".png", ".gif")


@cli.command("render", context_settings=CONTEXT, epilog=example(
    "navrl render a --weights a-shaped --seed 2026 --mission A --case 3 "
    "--every 50",
    "navrl render a --policy potential-field --case 17 --every 10 --live",
    "navrl render a --weights a-shaped --case 3 --out case3.png",
    "navrl render a --policy potential-field --case 3 --every 20 --out case3.gif",
    "navrl render tiny --policy goal --out frames.txt",
    "navrl render crowdnav --policy orca --case 0 --every 20"))
@click.argument("world_file", metavar="WORLD", type=click.Path(),
                shell_complete=WORLD_NAMES)
@click.option("--weights", metavar="WEIGHTS", shell_complete=WEIGHTS_NAMES,
              callback=not_empty, help="Weights (policy learned): a file or a "
              "bundled name.")
@click.option("--policy", metavar="NAME", help="learned, random, goal, potential-field, dwa, "
              "potential-field+shield or potential-field+guide "
              "(default: learned with --weights).")
@click.option("--seed", type=INDEX, default=0, show_default=True)
@click.option("--case", type=INDEX, default=0, show_default=True,
              help="Replay evaluation case N exactly (same --seed and --mission as eval).")
@click.option("--mission", help="Mission (default: the world's train.schedule).")
@click.option("--steps", type=click.IntRange(1), help="Stop after this many steps.")
@click.option("--every", type=click.IntRange(1), default=1, show_default=True,
              help="Show every K-th step (the start and the end are always shown); a GIF gets "
                   "one frame per shown step.")
@click.option("--width", type=click.IntRange(8, 1000), default=60, show_default=True)
@click.option("--height", type=click.IntRange(4, 1000), default=30, show_default=True)
@click.option("--plain", is_flag=True, help="Plain ASCII, no colour (also when piped).")
@click.option("--live", is_flag=True, help="Play the episode in place on the terminal "
              "(piped: frames one after another).")
@click.option("--delay", type=FiniteRange(0, 60), default=0.05, show_default=True,
              help="--live: seconds between frames.")
@click.option("--out", "out_path", type=click.Path(), callback=not_empty,
              help="Write to FILE: FILE.png the episode as one picture, FILE.gif an animation "
              "of the shown steps (both need navrl[plot]), any other name (- for standard "
              "output) the plain text frames.")
@click.option("--fps", type=FiniteRange(0.1, 100), default=10.0, show_default=True,
              help="--out FILE.gif: frames per second.")
@profile_option("A preset over the world file (weights bring their own settings).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any config field (repeatable), as for train.")
def render_command(world_file: str, weights: str | None, policy: str | None, seed: int,
                   case: int, mission: str | None, steps: int | None, every: int, width: int,
                   height: int, plain: bool, live: bool, delay: float, out_path: str | None,
                   fps: float, profile: str | None, sets: tuple[str, ...]) -> None:
    """Draw an episode of WORLD as text frames: walls, boxes (X), cylinders (O), the robot (@)
    and its heading, the seven sensor readings (.), waypoints (1-9, a-z; current *) and the
    trail (,); pedestrians as letters (A, B, ...) and their goals in lowercase, named by a
    legend line. The last frame says how the episode ended. With --out FILE.png or FILE.gif, a
    picture instead: obstacles with their tracks, pedestrians in colours of their own with
    their goals and tracks, the robot's path coloured by state class, numbered waypoints and
    the collision marked."""

    from navrl.agent.registry import make_policy
    from navrl.atomic import check_writable, is_stdout, open_output
    from navrl.run.cases import check_mission
    from navrl.run.render import replay

    if policy is None:
        if weights is None:
            raise click.UsageError("give --weights PATH or --policy NAME")
        policy = "learned"
    elif weights is not None and policy != "learned":
        raise NavrlError(f"--weights: only the learned policy uses weights, not --policy "
                         f"{policy} (drop --weights, or use --policy learned)")
    weights = str(weights_file(weights)) if weights else None
    world = policy_world(world_file, sets, profile, weights, [policy])
    check_mission(world, mission)
    chosen = make_policy(policy, world, weights)
    if out_path:
        check_writable(out_path)  # a missing folder or a folder in the way: before the episode
    if out_path and Path(out_path).suffix.lower() in PICTURE_SUFFIXES:
        from navrl.run import picture
        from navrl.run.plot import matplotlib_figure

        matplotlib_figure()  # a missing extra says so before the episode runs
        title = f"navrl render {world_file}: {policy}, seed {seed}, case {case}"
        episode = picture.record(world, chosen, seed, case, steps, every, mission, title)
        n = picture.save(episode, out_path, fps)
        if not is_stdout(out_path):
            click.echo(f"wrote {out_path} ({n} frame{'s' if n != 1 else ''}, "
                       f"{episode.steps} steps)", err=True)
        return
    frames = replay(world, chosen, seed, case, steps, every, mission, width, height)
    if out_path:  # one frame at a time into a temporary file, renamed at the end
        n = 0
        with open_output(out_path) as fh:
            for f in frames:
                fh.write((b"\n\n" if n else b"") + f.text().encode("utf-8"))
                n += 1
            fh.write(b"\n")
        if not is_stdout(out_path):
            click.echo(f"wrote {out_path} ({n} frames)", err=True)
        return
    tty = sys.stdout.isatty()
    colour = tty and not plain
    if live and tty:
        from rich.live import Live

        with Live(console=console(), auto_refresh=False) as display:
            for f in frames:
                display.update(_styled(f) if colour else f.text(), refresh=True)
                if not f.final:
                    time.sleep(delay)
        return
    out = console() if colour else None
    for f in frames:
        if out is not None:
            out.print(_styled(f))
        else:
            click.echo(f.text())
        if not f.final:
            click.echo("")
