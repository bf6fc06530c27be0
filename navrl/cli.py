"""The navrl command line: each command parses, loads, calls one library function, presents it.

The only module that imports click (or rich). Errors a user can fix (``NavrlError``) become one
line ``error: <message>`` on stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import os
import signal

# Ctrl-C while the modules below load (NumPy, click, rich: ~0.3 s) would print Python's
# traceback; nothing has been written yet, so leave quietly. Restored once they are loaded.
signal.signal(signal.SIGINT, lambda signum, frame: os._exit(130))

# The networks here are tiny: BLAS threads only contend (a busy 2-core machine made 2-thread
# OpenBLAS 30x slower in benchmarks/learner_speed.py). Set before NumPy is first imported.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import json  # noqa: E402
import sys  # noqa: E402
from typing import Any  # noqa: E402

import click  # noqa: E402

from navrl.errors import NavrlError  # noqa: E402
from navrl.world import tour  # noqa: E402
from navrl.world.loader import load_world  # noqa: E402
from navrl.world.schema import World  # noqa: E402

signal.signal(signal.SIGINT, signal.default_int_handler)

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


def example(*lines: str) -> str:
    """A help epilog, so that --help ends with how to use the command."""
    return "\b\nExample:\n" + "\n".join(f"  {line}" for line in lines)


@click.group(context_settings=CONTEXT, epilog=example("navrl check worlds/a.yaml"))
@click.version_option(package_name="navrl")
def cli() -> None:
    """Neural-network Q-learning for a mobile robot among moving obstacles."""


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
        cap = tour.step_cap(world, m.name)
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


@cli.command(context_settings=CONTEXT,
             epilog=example("navrl check worlds/*.yaml", "navrl check --json worlds/a.yaml"))
@click.argument("worlds", nargs=-1, required=True, type=click.Path())
@click.option("--json", "as_json", is_flag=True, help="One JSON object per file on stdout.")
@click.pass_context
def check(ctx: click.Context, worlds: tuple[str, ...], as_json: bool) -> None:
    """Validate world files and summarise each: obstacles, missions, optimal tour lengths.

    Exits 0 when every file is valid, 2 otherwise (one error line per bad file).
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


# --------------------------------------------------------------------------- train
def resolve_world(path: str, sets: tuple[str, ...] = (), profile: str | None = None,
                  **train: Any) -> World:
    """World file < preset (--profile, only when given) < --set < explicit train flags, all
    validated alike."""
    from navrl.world.loader import apply_overrides
    from navrl.world.profiles import apply_preset

    world = load_world(path)
    extra = list(sets) + [f"train.{k}={v}" for k, v in train.items() if v is not None]
    return apply_overrides(world, extra) if profile is None else \
        apply_preset(world, profile, extra)


def _profile_option(what: str):
    from navrl.world.profiles import PRESETS

    return click.option("--profile", type=click.Choice(list(PRESETS)), help=what + " " + "; ".join(
        f"{k}: {v[0]}" for k, v in PRESETS.items()) + ".")


class _StopFlag:
    """Set by SIGINT / SIGTERM; the training loop finishes its step, checkpoints and returns."""

    def __init__(self) -> None:
        self.signal: str | None = None

    def __call__(self) -> bool:
        return self.signal is not None

    def install(self) -> None:
        import signal

        def handler(signum, frame):  # noqa: ARG001
            if self.signal is not None:  # a second Ctrl-C: stop now
                raise KeyboardInterrupt
            self.signal = signal.Signals(signum).name

        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGTERM, handler)


def _progress_line(p) -> str:
    last = p.last
    return (f"episode {p.episodes_done}/{p.episodes_total} [{last['mission']}] "
            f"{last['outcome']:<9} reward {last['total_reward']:8.2f}  "
            f"waypoints {last['waypoints_reached']}/{last['waypoints_total']}  "
            f"success(last {min(p.window, p.episodes_done)}) {100 * p.success_rate:5.1f}%  "
            f"explore {p.explore:.3f}  loss {last['mean_loss']:.4f}  "
            f"{p.steps_per_s:,.0f} steps/s  ETA {p.eta_s:5.0f}s")


@cli.command(context_settings=CONTEXT, epilog=example(
    "navrl train worlds/a.yaml",
    "navrl train worlds/tiny.yaml --episodes 200 --seed 3 --out runs/tiny",
    "navrl train worlds/a.yaml --profile shaped",
    "navrl train worlds/a.yaml --profile dqn --worlds 8 --set agent.hidden=64",
    "navrl train worlds/a.yaml --out runs/a --resume"))
@click.argument("world_file", metavar="WORLD", type=click.Path())
@click.option("--episodes", type=int, help="Training episodes (default: the world's train.episodes).")
@click.option("--seed", type=int, help="Run seed (default: the world's train.seed).")
@click.option("--out", "out_dir", type=click.Path(), help="Run folder (default: runs/<world>, "
              "numbered -2, -3 ... when it exists).")
@_profile_option("Preset applied over the world file (default: none, the file as written).")
@click.option("--worlds", type=int, help="Worlds stepped at once, all feeding one network.")
@click.option("--resume", is_flag=True, help="Continue the run in --out from its checkpoint.")
@click.option("--force", is_flag=True, help="Overwrite an existing run folder.")
@click.option("--init", "init_weights", type=click.Path(), help="Start from these weights.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any config field, e.g. --set agent.hidden=64 (repeatable).")
@click.option("--checkpoint-every", type=int, help="Episodes between checkpoints.")
@click.option("--quiet", "-q", is_flag=True, help="No progress display, no chart.")
def train(world_file: str, episodes: int | None, seed: int | None, out_dir: str | None,
          profile: str | None, worlds: int | None, resume: bool, force: bool,
          init_weights: str | None, sets: tuple[str, ...], checkpoint_every: int | None,
          quiet: bool) -> None:
    """Train the Q-network on WORLD and write a run folder.

    The folder gets weights.npz, episodes.csv (one row per episode, every reward term),
    config.yaml (the resolved settings), summary.json and checkpoint.npz. Ctrl-C or SIGTERM
    saves a checkpoint; --resume continues it to the same result as an uninterrupted run.
    On worlds/a.yaml the defaults are the paper's protocol: 400 episodes, mission A then B.
    """
    from pathlib import Path

    from navrl.memory import tune_malloc
    from navrl.run.train import Trainer, next_free_dir

    tune_malloc()
    world = resolve_world(world_file, sets, episodes=episodes, seed=seed, profile=profile,
                          worlds=worlds, checkpoint_every=checkpoint_every)
    if out_dir is None:
        base = Path("runs") / Path(world_file).stem
        out = base if resume else next_free_dir(base)
    else:
        out = Path(out_dir)
    stop = _StopFlag()
    stop.install()
    live = not quiet and sys.stderr.isatty()
    err = _console(stderr=True)

    if live:
        from rich.live import Live
        from rich.text import Text

        display = Live(Text("starting ..."), console=err, refresh_per_second=8, transient=True)

        def callback(p) -> None:
            display.update(Text(_progress_line(p)))
    else:
        display = None
        every = max(1, world.train.episodes // 40)

        def callback(p) -> None:
            if not quiet and (p.episodes_done % every == 0 or p.episodes_done == p.episodes_total):
                click.echo(_progress_line(p), err=True)

    trainer = Trainer(world, out, resume=resume, force=force,
                      init_weights=Path(init_weights) if init_weights else None,
                      callback=callback, should_stop=stop)
    if display is not None:
        with display:
            result = trainer.run()
    else:
        result = trainer.run()
    if result.interrupted:
        click.echo(f"interrupted by {stop.signal} after {len(result.rows)} episodes: checkpoint "
                   f"saved in {out}", err=True)
        click.echo(f"resume with: navrl train {world_file} --out {out} --resume", err=True)
        sys.exit(130)
    _train_report(result, world, quiet)


def _console(stderr: bool = False):
    from rich.console import Console

    return Console(stderr=stderr, highlight=False)


def _train_report(result, world: World, quiet: bool) -> None:
    from navrl.run.chart import reward_chart
    from navrl.run.train import summarize

    s = summarize(result.rows)
    rows = sorted(result.rows, key=lambda r: r["episode"])
    if not quiet:
        rewards = [r["total_reward"] for r in rows]
        click.echo(reward_chart(rewards, title="total reward"))
        segments = []
        for m, slope in s.get("trend_slope_by_mission", {}).items():
            ep = [r["episode"] for r in rows if r["mission"] == m]
            segments.append(f"episodes {ep[0]}-{ep[-1]} (mission {m}): slope {slope:+.4f}")
        click.echo(f"trend slope, episodes 1-{len(rows)}: {s['trend_slope']:+.4f} per episode"
                   + ("; " + "; ".join(segments) if segments else ""))
        from rich.table import Table

        table = Table(title=f"navrl train {world.source}", show_header=False)
        table.add_column("measure")
        table.add_column("value", justify="right")
        for name, value in (
                ("episodes", str(s["episodes"])),
                ("success / collision / timeout",
                 f"{100 * s['success_rate']:.1f}% / {100 * s['collision_rate']:.1f}% / "
                 f"{100 * s['timeout_rate']:.1f}%"),
                ("mean total reward", f"{s['mean_total_reward']:.2f}"),
                ("mean waypoints reached", f"{s['mean_waypoints_reached']:.2f}"),
                ("env steps", f"{result.env_steps * world.train.worlds:,}"),
                ("wall time", f"{result.elapsed_s:.1f} s")):
            table.add_row(name, value)
        _console().print(table)
    click.echo(f"wrote {result.out_dir}/weights.npz, episodes.csv, summary.json")


# --------------------------------------------------------------------------- eval
def _eval_progress(policy: str):
    """A progress callback for evaluate: a live line on a terminal, nothing otherwise."""
    if not sys.stderr.isatty():
        return None, None
    from rich.live import Live
    from rich.text import Text

    display = Live(Text(f"{policy}: starting ..."), console=_console(stderr=True),
                   refresh_per_second=8, transient=True)

    def callback(done: int, total: int) -> None:
        display.update(Text(f"{policy}: {done}/{total} cases"))

    return display, callback


def _pct_ci(s: dict, name: str) -> str:
    lo, hi = s[f"{name}_ci95"]
    return f"{100 * s[f'{name}_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"


def _opt(value, fmt: str) -> str:
    return "-" if value is None else format(value, fmt)


def _eval_table(summaries: list[dict], title: str):
    from rich.table import Table

    table = Table(title=title, show_header=True)
    for col in ("policy", "success [95% CI]", "collision [95% CI]", "timeout", "SPL",
                "path/opt", "steps (succ.)", "waypoints", "min clear", "near-miss",
                "mean reward", "failed cases"):
        table.add_column(col, justify="left" if col in ("policy", "failed cases") else "right")
    for s in summaries:
        failed = s["failed_cases"]
        shown = " ".join(str(c) for c in failed[:4]) + (" ..." if len(failed) > 4 else "")
        table.add_row(s["policy"], _pct_ci(s, "success"), _pct_ci(s, "collision"),
                      f"{100 * s['timeout_rate']:.1f}%", f"{s['spl']:.3f}",
                      _opt(s["path_over_optimal"], ".3f"), _opt(s["mean_steps_success"], ".1f"),
                      f"{s['mean_waypoints_reached']:.2f}/{s['mean_waypoints_total']:.0f}",
                      f"{s['min_clearance']:.2f} m", f"{100 * s['near_miss_rate']:.1f}%",
                      f"{s['mean_total_reward']:.2f}",
                      f"{len(failed)}" + (f": {shown}" if failed else ""))
    return table


@cli.command("eval", context_settings=CONTEXT, epilog=example(
    "navrl eval worlds/a.yaml --weights runs/a/weights.npz --policy learned "
    "--policy potential-field --episodes 200 --csv eval.csv"))
@click.argument("world_file", metavar="WORLD", type=click.Path())
@click.option("--weights", type=click.Path(), help="Weights file for the learned policy.")
@click.option("--policy", "policies", multiple=True, metavar="NAME",
              help="learned, random, goal or potential-field (repeatable: one table row each, "
                   "same cases). Default: learned with --weights, else the three baselines.")
@click.option("--episodes", type=click.IntRange(1, 10_000_000), default=100, show_default=True,
              help="Cases 0..N-1.")
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True,
              help="Case i depends on (seed, i) alone.")
@click.option("--mission", help="Mission for every case (default: the world's train.schedule).")
@click.option("--worlds", type=click.IntRange(1, 65536), default=1000, show_default=True,
              help="Worlds stepped at once.")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per policy on stdout.")
@click.option("--csv", "csv_path", type=click.Path(), help="Write one row per episode here.")
@_profile_option("The preset the weights were trained with.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any config field (repeatable), as for train.")
def eval_command(world_file: str, weights: str | None, policies: tuple[str, ...], episodes: int,
                 seed: int, mission: str | None, worlds: int, as_json: bool,
                 csv_path: str | None, profile: str | None, sets: tuple[str, ...]) -> None:
    """Evaluate policies on the same N cases of WORLD: success, collision and timeout rates
    with 95 % Wilson intervals, SPL, path over the optimal tour, clearance, near misses,
    reward and the failed case ids (replay one with `navrl render --case N`)."""
    from navrl.agent.policies import BASELINES, make_policy
    from navrl.atomic import atomic_write_text
    from navrl.run.evaluate import check_mission, csv_text, evaluate, summarize_eval

    world = resolve_world(world_file, sets, profile)
    check_mission(world, mission)
    names = list(policies) or (["learned"] if weights else list(BASELINES))
    chosen = [make_policy(name, world, weights) for name in names]  # every check first
    results, summaries = [], []
    for name, policy in zip(names, chosen):
        display, callback = _eval_progress(name)
        if display is not None:
            with display:
                res = evaluate(world, policy, episodes, seed, worlds, mission, callback)
        else:
            res = evaluate(world, policy, episodes, seed, worlds, mission)
        res.policy = name
        results.append(res)
        summaries.append(summarize_eval(res))
    if as_json:
        for s in summaries:
            click.echo(json.dumps(s, allow_nan=False))
    else:
        from rich.console import Console

        title = (f"navrl eval {world_file}: {episodes} cases, seed {seed}, mission "
                 f"{mission or 'per train.schedule'}")
        # piped: wide enough that no column is cut (a terminal uses its own width)
        wide = None if sys.stdout.isatty() else 180
        Console(highlight=False, width=wide).print(_eval_table(summaries, title))
    if csv_path:
        atomic_write_text(csv_path, csv_text(results))
        click.echo(f"wrote {csv_path} ({episodes * len(results)} rows)", err=True)


# --------------------------------------------------------------------------- render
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


@cli.command("render", context_settings=CONTEXT, epilog=example(
    "navrl render worlds/a.yaml --policy potential-field --case 17 --every 10 --live"))
@click.argument("world_file", metavar="WORLD", type=click.Path())
@click.option("--weights", type=click.Path(), help="Weights file (policy learned).")
@click.option("--policy", metavar="NAME", help="learned, random, goal or potential-field "
              "(default: learned with --weights).")
@click.option("--seed", type=click.IntRange(0), default=0, show_default=True)
@click.option("--case", type=click.IntRange(0), default=0, show_default=True,
              help="Replay evaluation case N exactly (same --seed and --mission as eval).")
@click.option("--mission", help="Mission (default: the world's train.schedule).")
@click.option("--steps", type=click.IntRange(1), help="Stop after this many steps.")
@click.option("--every", type=click.IntRange(1), default=1, show_default=True,
              help="Show every K-th step (the start and the end are always shown).")
@click.option("--width", type=click.IntRange(8, 1000), default=60, show_default=True)
@click.option("--height", type=click.IntRange(4, 1000), default=30, show_default=True)
@click.option("--plain", is_flag=True, help="Plain ASCII, no colour (also when piped).")
@click.option("--live", is_flag=True, help="Play the episode in place on the terminal "
              "(piped: frames one after another).")
@click.option("--delay", type=click.FloatRange(0), default=0.05, show_default=True,
              help="--live: seconds between frames.")
@click.option("--out", "out_path", type=click.Path(), help="Write the plain frames to FILE.")
@_profile_option("The preset the weights were trained with.")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override any config field (repeatable), as for train.")
def render_command(world_file: str, weights: str | None, policy: str | None, seed: int,
                   case: int, mission: str | None, steps: int | None, every: int, width: int,
                   height: int, plain: bool, live: bool, delay: float,
                   out_path: str | None, profile: str | None, sets: tuple[str, ...]) -> None:
    """Draw an episode of WORLD as text frames: walls, boxes (X), cylinders (O), the robot (@)
    and its heading, the seven sensor readings (.), waypoints (1-9, a-z; current *) and the
    trail (,). The last frame says how the episode ended."""
    import time

    from navrl.agent.policies import make_policy
    from navrl.atomic import atomic_write_text
    from navrl.run.evaluate import check_mission
    from navrl.run.render import replay

    if policy is None:
        if weights is None:
            raise click.UsageError("give --weights PATH or --policy NAME")
        policy = "learned"
    world = resolve_world(world_file, sets, profile)
    check_mission(world, mission)
    frames = replay(world, make_policy(policy, world, weights), seed, case, steps, every,
                    mission, width, height)
    if out_path:
        texts = [f.text() for f in frames]
        atomic_write_text(out_path, "\n\n".join(texts) + "\n")
        click.echo(f"wrote {out_path} ({len(texts)} frames)", err=True)
        return
    tty = sys.stdout.isatty()
    colour = tty and not plain
    if live and tty:
        from rich.live import Live

        console = _console()
        with Live(console=console, auto_refresh=False) as display:
            for f in frames:
                display.update(_styled(f) if colour else f.text(), refresh=True)
                if not f.final:
                    time.sleep(delay)
        return
    console = _console() if colour else None
    for f in frames:
        if console is not None:
            console.print(_styled(f))
        else:
            click.echo(f.text())
        if not f.final:
            click.echo("")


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
