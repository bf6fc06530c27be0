"""`navrl eval`: policies on the same cases, one table row each, JSON and CSV."""

from __future__ import annotations

import json
import sys
import time
from contextlib import ExitStack, nullcontext

import click

from navrl.cli.app import CONTEXT, WEIGHTS_NAMES, WORLD_NAMES, cli, example
from navrl.cli.common import (
    INDEX,
    console,
    not_empty,
    policy_world,
    print_table,
    profile_option,
    weights_file,
)
from navrl.errors import NavrlError


def _eval_progress(policy: str):
    """A progress callback for evaluate: a live line on a terminal, nothing otherwise."""
    if not sys.stderr.isatty():
        return None, None
    from rich.live import Live
    from rich.text import Text

    # refreshed from the callback, not by rich's thread: evaluation workers are forked, and a
    # fork must not copy a lock that thread holds
    display = Live(Text(f"{policy}: starting ..."), console=console(stderr=True),
                   auto_refresh=False, transient=True)
    shown = [0.0]

    def callback(done: int, total: int) -> None:
        now = time.monotonic()
        if now - shown[0] >= 1 / 8 or done == total:
            display.update(Text(f"{policy}: {done}/{total} cases"), refresh=True)
            shown[0] = now

    return display, callback


def _pct_ci(s: dict, name: str) -> str:
    lo, hi = s[f"{name}_ci95"]
    return f"{100 * s[f'{name}_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"


def _opt(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def _eval_table(summaries: list[dict], title: str):
    """One row per policy; CrowdNav's measures (docs/crowds.md) as three more columns where
    the world measures them (``episode.collision: swept``)."""
    from rich.table import Table

    crowd = any(s["discomfort_frequency"] is not None for s in summaries)
    table = Table(title=title, show_header=True)
    for col in ("policy", "success [95% CI]", "collision [95% CI]", "timeout", "SPL",
                "path/opt", "steps (succ.)", "waypoints", "min clear", "near-miss",
                "mean reward") + (("time (succ.)", "discomfort", "crowd return") if crowd
                                  else ()) + ("failed cases",):
        table.add_column(col, justify="left" if col in ("policy", "failed cases") else "right")
    for s in summaries:
        failed = s["failed_cases"]
        count = s["collision_count"] + s["timeout_count"]
        shown = " ".join(str(c) for c in failed[:4]) + (" ..." if count > 4 else "")
        crowd_cells = (_opt(s["mean_time_success"], ".2f") + " s",
                       _opt(s["discomfort_frequency"], ".3f"),
                       _opt(s["crowd_return"], ".4f")) if crowd else ()
        table.add_row(s["policy"], _pct_ci(s, "success"), _pct_ci(s, "collision"),
                      f"{100 * s['timeout_rate']:.1f}%", _opt(s["spl"], ".3f"),
                      _opt(s["path_over_optimal"], ".3f"), _opt(s["mean_steps_success"], ".1f"),
                      f"{s['mean_waypoints_reached']:.2f}/{s['mean_waypoints_total']:.0f}",
                      _opt(s["min_clearance"], ".2f") + " m",
                      f"{100 * s['near_miss_rate']:.1f}%", _opt(s["mean_total_reward"], ".2f"),
                      *crowd_cells, f"{count}" + (f": {shown}" if failed else ""))
    return table


def _processes(asked: int | None, world, worlds: int, episodes: int) -> int:
    """--processes, with the memory check of --worlds: as asked (fork needed beyond 1), by
    default 2 on two or more cores; either way only where every process's worlds fit in
    memory at once (by default, else 1; as asked, else one line)."""
    from navrl.engine.footprint import check_worlds_fit
    from navrl.engine.shards import can_fork, usable_cores
    from navrl.run.caseslabs import slab_bounds

    if asked is not None and asked > 1 and not can_fork():
        raise click.BadParameter("cases run in several processes need the fork start method "
                                 "(Linux, macOS); use 1", param_hint="--processes")
    n = asked if asked is not None else (2 if usable_cores() >= 2 and can_fork() else 1)
    slabs = slab_bounds(episodes, n)
    n = min(n, len(slabs))  # fewer cases than two slabs' worth run in this process
    if n > 1:
        at_once = n * min(worlds, max(hi - lo for lo, hi in slabs))
        try:
            check_worlds_fit(world, at_once, "--worlds")
            return n
        except NavrlError:
            if asked is not None:
                raise NavrlError(f"--processes {asked}: {at_once} worlds at once (up to --worlds "
                                 f"{worlds} in each process) would not fit in the available "
                                 "memory; use --processes 1 or fewer --worlds") from None
    check_worlds_fit(world, min(worlds, episodes), "--worlds")  # in this process alone
    return 1


@cli.command("eval", context_settings=CONTEXT, epilog=example(
    "navrl eval a --weights a-shaped --policy learned "
    "--policy potential-field --episodes 200 --csv eval.csv",
    "navrl eval a --weights a-paper --episodes 200 --json",
    "navrl eval a --episodes 100 --mission B"))
@click.argument("world_file", metavar="WORLD", type=click.Path(),
                shell_complete=WORLD_NAMES)
@click.option("--weights", metavar="WEIGHTS", shell_complete=WEIGHTS_NAMES,
              callback=not_empty, help="Weights for the learned policy: a file "
              "(runs/a/weights.npz) or a bundled name (a-shaped).")
@click.option("--policy", "policies", multiple=True, metavar="NAME",
              help="learned, random, goal, potential-field, dwa, potential-field+shield, "
                   "potential-field+guide or orca "
                   "(repeatable: one table row each, "
                   "same cases). Default: learned with --weights, else the baselines (a "
                   "diff-drive robot's: random, goal, potential-field, dwa; a holonomic "
                   "robot's: dwa, orca).")
@click.option("--episodes", type=click.IntRange(1, 10_000_000), default=100, show_default=True,
              help="Cases 0..N-1.")
@click.option("--seed", type=INDEX, default=0, show_default=True,
              help="Case i depends on (seed, i) alone.")
@click.option("--mission", help="Mission for every case (default: the world's train.schedule).")
@click.option("--worlds", type=click.IntRange(1, 65536), default=1000, show_default=True,
              help="Worlds stepped at once.")
@click.option("--processes", type=click.IntRange(1, 64), metavar="N",
              help="Processes the cases run in: this one and N - 1 forked workers, each "
              "stepping up to --worlds worlds of its slabs of consecutive cases (the same "
              "cases and results for any N; default: 2 when this process may use two or more "
              "cores and both processes' worlds fit in memory, else 1; fewer than 100 cases "
              "run in one).")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per policy on stdout.")
@click.option("--csv", "csv_path", type=click.Path(), callback=not_empty,
              help="Write one row per episode here (- for standard output; the table then "
              "goes to standard error).")
@profile_option("A preset over the world file (weights bring their own settings).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any config field (repeatable), as for train.")
def eval_command(world_file: str, weights: str | None, policies: tuple[str, ...], episodes: int,
                 seed: int, mission: str | None, worlds: int, processes: int | None,
                 as_json: bool,
                 csv_path: str | None, profile: str | None, sets: tuple[str, ...]) -> None:
    """Evaluate policies on the same N cases of WORLD: success, collision and timeout rates
    with 95 % Wilson intervals, SPL, path over the optimal tour, clearance, near misses,
    reward and the failed case ids (replay one with `navrl render --case N`)."""
    from navrl.agent.registry import baselines, make_policy
    from navrl.atomic import check_writable, is_stdout, open_output
    from navrl.run.cases import check_mission
    from navrl.run.evaluate import CsvStream, evaluate_summary

    if weights and policies and "learned" not in policies:
        raise NavrlError(f"--weights: only the learned policy uses weights, and --policy "
                         f"{', '.join(policies)} does not include it (drop --weights, or add "
                         f"--policy learned)")
    weights = str(weights_file(weights)) if weights else None
    names = list(policies) or (["learned"] if weights else list(baselines()))
    world = policy_world(world_file, sets, profile, weights, names)
    if not policies and not weights:  # the baselines of the world's robot
        names = list(baselines(world.robot.kinematics))
    check_mission(world, mission)
    chosen = [make_policy(name, world, weights) for name in names]  # every check first
    csv_to_stdout = csv_path is not None and is_stdout(csv_path)
    if csv_to_stdout and as_json:
        raise click.UsageError("--csv to standard output and --json would share it: give "
                               "--csv a file")
    if csv_path:
        check_writable(csv_path)
    processes = _processes(processes, world, worlds, episodes)
    summaries = []
    with ExitStack() as files:  # the CSV streams out (a file: to a temporary one, renamed)
        stream = CsvStream(files.enter_context(open_output(csv_path))) if csv_path else None
        for name, policy in zip(names, chosen):
            display, callback = _eval_progress(name)
            with display if display is not None else nullcontext():
                summaries.append(evaluate_summary(world, policy, name, episodes, seed, worlds,
                                                  mission, stream, callback, processes))
    if as_json:
        for s in summaries:
            click.echo(json.dumps(s, allow_nan=False))
    else:
        title = (f"navrl eval {world_file}: {episodes} cases, seed {seed}, mission "
                 f"{mission or 'per train.schedule'}")
        print_table(_eval_table(summaries, title), stderr=csv_to_stdout)
    if csv_path and not csv_to_stdout:
        click.echo(f"wrote {csv_path} ({episodes * len(names)} rows)", err=True)
