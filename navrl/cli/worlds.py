"""`navrl check` and `navrl worlds`: validate world files, list the bundled worlds and weights."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import click

from navrl.cli.app import CONTEXT, WORLD_NAMES, cli, example, fail
from navrl.errors import NavrlError, one_line
from navrl.world import bundled
from navrl.world.loader import load_world


def format_summary(s: dict[str, Any]) -> str:
    w, h = s["arena_m"]
    st, dyn = s["static_obstacles"], s["dynamic_obstacles"]
    lines = [
        f"{one_line(s['file'])}: ok",  # a name's newlines or escapes, quoted
        f"  arena {w:g} x {h:g} m, {s['walls']} walls ({s['boundary_walls']} boundary)",
        f"  static obstacles: {st['cylinders'] + st['boxes']} "
        f"({st['cylinders']} cylinders, {st['boxes']} boxes)",
        f"  dynamic obstacles: {dyn['listed'] + dyn['random']} "
        f"({dyn['listed']} listed, {dyn['random']} random)",
    ]
    if s["batched_only_motions"]:
        lacking = ", ".join(s["batched_only_motions"])
        lines.append(f"  engine: one world runs on the batched engine (no one-world form for "
                     f"motion {lacking})")
    for m in s["missions"]:
        lines.append(f"  mission {m['name']}: {m['waypoints']} waypoints, optimal tour "
                     f"{m['optimal_length_m']:.2f} m, step cap {m['step_cap']}")
    return "\n".join(lines)


@cli.command(context_settings=CONTEXT,
             epilog=example("navrl check a b tiny", "navrl check --json a"))
@click.argument("worlds", nargs=-1, required=True, type=click.Path(),
                shell_complete=WORLD_NAMES)
@click.option("--json", "as_json", is_flag=True, help="One JSON object per file on stdout.")
@click.pass_context
def check(ctx: click.Context, worlds: tuple[str, ...], as_json: bool) -> None:
    """Validate world files and summarise each: obstacles, missions, optimal tour lengths.

    Exits 0 when every file is valid, 2 otherwise (one error line per bad file).
    """
    from navrl.run.catalog import world_summary

    bad = 0
    for path in worlds:
        try:
            summary = world_summary(load_world(bundled.world_path(path)))
        except NavrlError as exc:
            bad += 1
            fail(str(exc))
            if as_json:
                click.echo(json.dumps({"file": path, "valid": False, "error": str(exc)}))
            continue
        click.echo(json.dumps(summary) if as_json else format_summary(summary))
    if bad:
        ctx.exit(2)


def format_catalog(c: dict[str, Any]) -> str:
    """`navrl worlds` as text: a line per bundled world and per bundled weights file."""
    lines = [f"bundled worlds ({c['folder']}):"]
    width = max([len(w["name"]) for w in c["worlds"]] + [len(w["name"]) for w in c["weights"]]
                + [4])
    for w in c["worlds"]:
        st, dyn = w["static_obstacles"], w["dynamic_obstacles"]
        tours = ", ".join(f"{m['name']} ({m['waypoints']} waypoint"
                          f"{'s' if m['waypoints'] != 1 else ''}, {m['optimal_length_m']:.1f} m)"
                          for m in w["missions"])
        aw, ah = w["arena_m"]
        lines.append(f"  {w['name']:<{width}}  {aw:g} x {ah:g} m, {w['walls']} walls, "
                     f"{st['cylinders'] + st['boxes']} static + "
                     f"{dyn['listed'] + dyn['random']} moving obstacles; missions: {tours}")
    lines.append(f"bundled weights ({Path(c['folder']) / 'weights'}):")
    if not c["weights"]:
        lines.append("  none")
    for w in c["weights"]:
        if "error" in w:
            lines.append(f"  {w['name']:<{width}}  unreadable: {w['error']}")
            continue
        profile = f", --profile {w['profile']}" if w["profile"] else ""
        lines.append(f"  {w['name']:<{width}}  trained on {w['trained_on']} (seed {w['seed']}"
                     f"{profile}): encoding {w['encoding']}, hidden {w['hidden']} "
                     f"{w['activation']}")
    readable = [w for w in c["weights"] if "error" not in w]
    example = next((w for w in readable if w["name"] == "navigator"), readable[0]) \
        if readable else None
    if example:
        lines.append(f"use a name for WORLD or --weights, e.g. navrl eval "
                     f"{example['trained_on']} --weights {example['name']} (weights bring "
                     f"the settings they were trained with)")
    return "\n".join(lines)


@cli.command(context_settings=CONTEXT, epilog=example("navrl worlds", "navrl worlds --json"))
@click.option("--json", "as_json", is_flag=True, help="One JSON object: folder, worlds, weights.")
def worlds(as_json: bool) -> None:
    """List the bundled worlds (size, obstacles, missions and optimal tour lengths) and the
    bundled weights (what their metadata says: the preset and world they were trained with,
    state encoding, hidden size). Their names work wherever WORLD or --weights is asked for."""
    from navrl.run.catalog import catalog

    c = catalog()
    click.echo(json.dumps(c, allow_nan=False) if as_json else format_catalog(c))
