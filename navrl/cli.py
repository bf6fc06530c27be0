"""The navrl command line: each command parses, loads, calls one library function, presents it.

The only module that imports click (or rich). Errors a user can fix (``NavrlError``) become one
line ``error: <message>`` on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import click

from navrl import tour
from navrl.config import World, load_world
from navrl.errors import NavrlError

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


@click.group(context_settings=CONTEXT)
@click.version_option(package_name="navrl")
def cli() -> None:
    """Neural-network Q-learning for a mobile robot among moving obstacles.

    \b
    Example:
      navrl check worlds/a.yaml
    """


def fail(message: str) -> None:
    """Print one error line to stderr (the format main() uses too)."""
    click.echo(f"error: {message}", err=True)


# --------------------------------------------------------------------------- check
def world_summary(world: World) -> dict[str, Any]:
    """What `check` reports about a valid world, as plain data."""
    obstacles = world.obstacles
    rnd = world.dynamic.random
    missions = []
    for m in world.missions:
        length = tour.tour_length(world, m.name)
        cap = world.episode.step_cap or math.ceil(
            world.episode.step_cap_factor * length / world.robot.step_length)
        missions.append({"name": m.name, "waypoints": len(m.waypoints),
                         "optimal_length_m": round(length, 6), "step_cap": cap})
    boundary = 4 if world.arena.boundary_walls else 0
    return {
        "file": world.source,
        "valid": True,
        "arena_m": [world.arena.width, world.arena.height],
        "walls": len(world.walls) + boundary,
        "boundary_walls": boundary,
        "static_obstacles": {"cylinders": sum(o.shape == "cylinder" for o in obstacles),
                             "boxes": sum(o.shape == "box" for o in obstacles)},
        "dynamic_obstacles": {"listed": len(world.dynamic.obstacles), "random": rnd.count},
        "missions": missions,
    }


def format_summary(s: dict[str, Any]) -> str:
    w, h = s["arena_m"]
    st, dyn = s["static_obstacles"], s["dynamic_obstacles"]
    lines = [
        f"{s['file']}: ok",
        f"  arena {w:g} x {h:g} m, {s['walls']} walls ({s['boundary_walls']} boundary)",
        f"  static obstacles: {st['cylinders'] + st['boxes']} "
        f"({st['cylinders']} cylinders, {st['boxes']} boxes)",
        f"  dynamic obstacles: {dyn['listed'] + dyn['random']} "
        f"({dyn['listed']} listed, {dyn['random']} random)",
    ]
    for m in s["missions"]:
        lines.append(f"  mission {m['name']}: {m['waypoints']} waypoints, optimal tour "
                     f"{m['optimal_length_m']:.2f} m, step cap {m['step_cap']}")
    return "\n".join(lines)


@cli.command(context_settings=CONTEXT)
@click.argument("worlds", nargs=-1, required=True, type=click.Path())
@click.option("--json", "as_json", is_flag=True, help="One JSON object per file on stdout.")
@click.pass_context
def check(ctx: click.Context, worlds: tuple[str, ...], as_json: bool) -> None:
    """Validate world files and summarise each: obstacles, missions, optimal tour lengths.

    Exits 0 when every file is valid, 2 otherwise (one error line per bad file).

    \b
    Example:
      navrl check worlds/*.yaml
      navrl check --json worlds/a.yaml
    """
    bad = 0
    for path in worlds:
        try:
            summary = world_summary(load_world(path))
        except NavrlError as exc:
            bad += 1
            fail(str(exc))
            if as_json:
                click.echo(json.dumps({"file": path, "valid": False, "error": str(exc)}))
            continue
        click.echo(json.dumps(summary) if as_json else format_summary(summary))
    if bad:
        ctx.exit(2)


# --------------------------------------------------------------------------- entry point
def main(argv: list[str] | None = None) -> None:
    """Console entry point: run the click group, turning NavrlError into one line and exit 2."""
    try:
        cli.main(args=argv, prog_name="navrl")
    except NavrlError as exc:
        fail(str(exc))
        sys.exit(2)


if __name__ == "__main__":
    main()
